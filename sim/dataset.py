"""Writing demonstration datasets: atomic episodes, resuming, workers.

The layout (format ``tlfd-dataset``) is the contract with ``learning``, declared in
:mod:`formats.dataset`.

Each episode is written into a hidden temporary folder and renamed into place when complete,
so an interrupted run leaves no half episode and a rerun generates only what is missing.
Episode ``i`` draws all its randomness from ``SeedSequence(seed).spawn(episodes)[i]``, so the
dataset is the same whatever the number of worker processes.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from formats.atomic import write_json_atomic
from formats.dataset import DatasetHeader, Segment, episode_dir
from formats.errors import UserError

__all__ = ["DatasetHeader", "Segment", "EpisodeFn", "episode_dir", "episode_seeds", "generate", "write_json_atomic"]

def episode_seeds(seed: int, episodes: int) -> list[np.random.SeedSequence]:
    return np.random.SeedSequence(seed).spawn(episodes)


# An episode function writes one episode's files into the folder it is given and returns the
# episode's meta record; it must draw every random number from the SeedSequence it is given.
EpisodeFn = Callable[[int, np.random.SeedSequence, Path], dict[str, Any]]


def _run_one(fn: EpisodeFn, root: Path, index: int, seed_seq: np.random.SeedSequence) -> dict[str, Any]:
    final = episode_dir(root, index)
    tmp = final.with_name(f".{final.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    meta = fn(index, seed_seq, tmp)
    write_json_atomic(tmp / "meta.json", meta)
    os.replace(tmp, final)
    return meta


def generate(header: DatasetHeader, out: str | Path, episode_fn: EpisodeFn, workers: int = 1,
             progress: bool = True) -> list[dict[str, Any]]:
    """Write the dataset at ``out``, generating only the episodes that are not there yet.

    An existing ``dataset.json`` must agree with ``header`` (same task, seed, image size...);
    otherwise this raises UserError rather than mix two datasets in one folder.
    """
    root = Path(out)
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    (root / "episodes").mkdir(parents=True, exist_ok=True)
    header_json = json.loads(json.dumps(header.to_json()))  # as it reads back: tuples become lists
    existing = root / "dataset.json"
    if existing.exists():
        old = json.loads(existing.read_text())
        keys = [k for k in header_json if k not in ("episodes", "generator")]
        diff = [k for k in keys if old.get(k) != header_json[k]]
        if diff:
            raise UserError(f"{existing} was made with other settings ({', '.join(diff)} differ); "
                             "choose another --out or remove it")
        header_json["episodes"] = max(header.episodes, int(old.get("episodes", 0)))
    write_json_atomic(existing, header_json)
    # A temporary folder left by an interrupted run is never a finished episode.
    for stale in (root / "episodes").glob(".*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)

    seeds = episode_seeds(header.seed, header.episodes)
    todo = [i for i in range(header.episodes) if not (episode_dir(root, i) / "meta.json").exists()]
    metas: dict[int, dict[str, Any]] = {}
    bar = tqdm(total=header.episodes, initial=header.episodes - len(todo), unit="episode",
               desc=f"generate {header.task}", disable=not progress)
    frames = 0

    def finished(index: int, meta: dict[str, Any]) -> None:
        nonlocal frames
        metas[index] = meta
        frames += int(meta.get("frames", 0))
        bar.set_postfix(frames=frames)
        bar.update()

    try:
        if workers == 1:
            for i in todo:
                finished(i, _run_one(episode_fn, root, i, seeds[i]))
        else:
            # spawn, not fork: a forked child would share the parent's OpenGL context.
            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(_run_one, episode_fn, root, i, seeds[i]): i for i in todo}
                for future in as_completed(futures):
                    finished(futures[future], future.result())
    finally:
        bar.close()
    for i in range(header.episodes):
        if i not in metas:
            metas[i] = json.loads((episode_dir(root, i) / "meta.json").read_text())
    return [metas[i] for i in range(header.episodes)]
