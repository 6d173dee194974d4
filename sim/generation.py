"""Writing demonstration datasets: atomic episodes, resuming, executors.

The layout (format ``tlfd-dataset``) is the contract with ``learning``, declared in
:mod:`formats.dataset`.

Each episode is written into a hidden temporary folder and renamed into place when complete,
so an interrupted run leaves no half episode and a rerun generates only what is missing.
Episode ``i`` draws all its randomness from ``SeedSequence(seed).spawn(episodes)[i]``, so the
dataset is the same whatever runs the episodes (:mod:`parallel.executors`: local processes or Ray)
and on how many workers.

A run survives being killed (:mod:`parallel.locking`): it holds ``OUT/.lock`` while it writes, so a
second run into the same folder is refused; its workers die with it; the next run removes the
temporaries a dead one left.

One folder holds one dataset: ``dataset.json`` is written before the first episode, and a rerun
into the folder must ask for the same dataset, every field of ``dataset.json`` alike (the
number of episodes too: a task may plan its episodes from their count, as the greeting's study
balances each participant's sessions). A rerun with the same arguments completes an interrupted
run; any other is refused with the fields that differ, rather than make a dataset that no
single run would have made.

A demonstration that fails is written like any other, with ``meta.success`` false: the dataset
holds every episode that was asked for. When the run ends, ``dataset.json`` lists the failed ones
(``failed_episodes``, only when some failed). A header with ``successful`` N asks instead for N
successful demonstrations: the run makes episodes 0, 1, ... of the seed in rounds, each round as
many more as are still missing, until N have succeeded (at most
:data:`formats.dataset.ATTEMPTS_PER_SUCCESSFUL` times N), and ``episodes`` in ``dataset.json``
grows with the rounds. Episode ``i``'s seed does not depend on how many there are, so the dataset
is as deterministic as one of a fixed size: the first episodes of the seed that hold N successes.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
from tqdm import tqdm

from formats.atomic import write_json_atomic
from formats.dataset import (ATTEMPTS_PER_SUCCESSFUL, DatasetHeader, Problems, Segment, check_segments, episode_dir,
                             read_json)
from formats.errors import DatasetError, UserError
from formats.media import check_media
from formats.jsonfile import read_json_object
from parallel.executors import Executor, resolve_executor
from parallel.locking import output_lock, remove_temporaries

__all__ = ["DatasetHeader", "Segment", "EpisodeFn", "episode_dir", "episode_seeds", "generate", "write_json_atomic"]

def episode_seeds(seed: int, episodes: int) -> list[np.random.SeedSequence]:
    return np.random.SeedSequence(seed).spawn(episodes)


# An episode function writes one episode's files into the folder it is given and returns the
# episode's meta record; it must draw every random number from the SeedSequence it is given.
EpisodeFn = Callable[[int, np.random.SeedSequence, Path], dict[str, Any]]


def _run_one(fn: EpisodeFn, root: Path, index: int, seed_seq: np.random.SeedSequence,
             header: dict[str, Any]) -> dict[str, Any]:
    final = episode_dir(root, index)
    if not final.parent.is_dir():
        raise UserError(f"{final.parent}: not found where episode {index} runs (host {os.uname().nodename}); "
                        "the output folder must be on a filesystem every node of the cluster sees, at the same path")
    tmp = final.with_name(f".{final.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    meta = fn(index, seed_seq, tmp)
    _check_written(tmp, header, meta, index)
    write_json_atomic(tmp / "meta.json", meta)
    _move_into_place(tmp, final, header)
    return meta


def _check_written(folder: Path, header: dict[str, Any], meta: dict[str, Any], index: int) -> None:
    """Refuse to keep an episode whose segments the validator would refuse: a task's writer that
    breaks the format is a bug, found where it happens rather than by the reader."""
    problems = Problems()
    try:
        check_segments(read_json(folder / "segments.json"), header, meta, folder / "segments.json", problems)
    except DatasetError as error:  # not the user's input: the task's own output
        problems.add(str(error))
    if problems:
        raise RuntimeError(f"episode {index} as its task wrote it breaks the dataset format: {problems.found[0]}")


def _problems(folder: Path, header: dict[str, Any]) -> list[str]:
    """What is wrong with the episode in ``folder`` (nothing: it is whole): its ``meta.json``, and
    media files that agree with it (a video cut short by a full disk or a copy is found here)."""
    if not (folder / "meta.json").exists():
        return [f"{folder / 'meta.json'}: missing"]
    problems: list[str] = []
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except json.JSONDecodeError:
        problems.append(f"{folder / 'meta.json'}: not valid JSON")
    else:
        check_media(folder, header, meta, problems.append)
    return problems


def _finished(root: Path, index: int, header: dict[str, Any]) -> bool:
    """Whether episode ``index`` is there and whole. A broken episode is removed, to be made again:
    the seed makes it the same."""
    folder = episode_dir(root, index)
    if not (folder / "meta.json").exists():
        return False
    problems = _problems(folder, header)
    if problems:
        print(f"{folder}: broken ({problems[0]}); making it again", file=sys.stderr)
        shutil.rmtree(folder)
        return False
    return True


def _move_into_place(tmp: Path, final: Path, header: dict[str, Any]) -> None:
    """Rename the finished episode folder ``tmp`` to ``final``, keeping a whole twin found there.

    A twin is the same episode finished by another process (a worker of a killed run, in the
    moment before it died): the same seed gives the same bytes, so either copy will do. A twin
    that is not whole (no ``meta.json``, written last, or media cut short) is no episode.
    """
    try:
        os.replace(tmp, final)
    except OSError as exc:
        if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
            raise
        if not _problems(final, header):
            shutil.rmtree(tmp)
        else:
            shutil.rmtree(final)
            os.replace(tmp, final)


def _claim(root: Path, header: DatasetHeader) -> dict[str, Any]:
    """Write ``dataset.json``, or check that the one there asks for the same dataset; returns it.

    The keys that record how a run went (``failed_episodes``; ``episodes`` when ``successful`` is
    asked, which grows with the run) are not compared."""
    wanted = json.loads(json.dumps(header.to_json()))  # as it reads back: tuples become lists
    path = root / "dataset.json"
    if not path.exists():
        write_json_atomic(path, wanted)
        return wanted
    there = read_json_object(path)
    outcome = {"failed_episodes"}
    if header.successful is not None and isinstance(there.get("episodes"), int) \
            and header.episodes <= there["episodes"] <= ATTEMPTS_PER_SUCCESSFUL * header.successful:
        outcome.add("episodes")
    keys = [k for k in list(wanted) + [k for k in there if k not in wanted] if k not in outcome]
    diff = [f"{k} {_brief(there.get(k))} (asked {_brief(wanted.get(k))})" for k in keys if there.get(k) != wanted.get(k)]
    if diff:
        raise UserError(f"{path} was made with other settings: {'; '.join(diff)}; rerun with those settings "
                        "to complete it, or choose another --out")
    return there


def _brief(value: Any, limit: int = 40) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def generate(header: DatasetHeader, out: str | Path, episode_fn: EpisodeFn, workers: int = 1,
             progress: bool = True, executor: Executor | None = None) -> list[dict[str, Any]]:
    """Write the dataset at ``out``, generating only the episodes that are not there yet; returns
    every episode's meta record, failed demonstrations included.

    The episodes run on ``executor`` (default: ``workers`` local processes). An existing
    ``dataset.json`` must be the one ``header`` would write (see the module docstring); otherwise
    this raises UserError rather than mix two datasets in one folder. Another run writing into
    ``out`` is a UserError too. With ``header.successful``, episodes are added until that many
    succeeded, or :data:`formats.dataset.ATTEMPTS_PER_SUCCESSFUL` times as many were made.
    """
    root = Path(out)
    executor = resolve_executor(executor, workers)
    with output_lock(root):
        (root / "episodes").mkdir(exist_ok=True)
        remove_temporaries(root, root / "episodes", root / ".rerun")  # .rerun: recording parts (tea's --rerun)
        recorded = _claim(root, header)

        described = header.to_json()
        count = header.episodes
        metas: dict[int, dict[str, Any]] = {}
        bar = tqdm(total=count, unit="episode", desc=f"generate {header.task}", disable=not progress)
        frames = 0

        def finished(index: int, meta: dict[str, Any]) -> None:
            nonlocal frames
            metas[index] = meta
            frames += int(meta.get("frames", 0))
            bar.set_postfix(frames=frames)
            bar.update()

        try:
            while True:
                seeds = episode_seeds(header.seed, count)
                new = [i for i in range(count) if i not in metas]
                todo = [i for i in new if not _finished(root, i, described)]
                bar.total = count
                bar.update(len(new) - len(todo))
                executor.run_each(_run_one, {i: (episode_fn, root, i, seeds[i], described) for i in todo}, finished)
                for i in new:
                    if i not in metas:
                        metas[i] = json.loads((episode_dir(root, i) / "meta.json").read_text())
                missing = _missing(header, metas.values())
                if not missing or count >= ATTEMPTS_PER_SUCCESSFUL * header.successful:
                    break
                count = min(count + missing, ATTEMPTS_PER_SUCCESSFUL * header.successful)
                if count > recorded["episodes"]:
                    recorded = {**recorded, "episodes": count}
                    write_json_atomic(root / "dataset.json", recorded)
        finally:
            bar.close()
        failed = [i for i in range(count) if metas[i].get("success", True) is False]
        outcome = {"episodes": count, **({"failed_episodes": failed} if failed else {})}
        final = json.loads(json.dumps({**described, **outcome}))  # as it reads back, to compare
        if final != recorded:
            write_json_atomic(root / "dataset.json", final)
    return [metas[i] for i in range(count)]


def _missing(header: DatasetHeader, metas: Iterable[dict[str, Any]]) -> int:
    """How many more successful demonstrations ``header`` asks for (0 without ``successful``)."""
    if header.successful is None:
        return 0
    return max(0, header.successful - sum(meta.get("success", True) is not False for meta in metas))
