"""The LeRobot export beside its raw limits, and what per-frame states cost a generation run.

1. ``generate``: a tea dataset is made in this process (one worker), with the time spent recording
   and writing the robot's states (``sim.states.StateRecorder``) summed over the run: its share of
   the generation time is the figure (goal: at most 5 % at 10 fps).
2. ``export``: ``export_lerobot`` of that dataset, against two raw limits measured in the same run:
   - *all*: every file of the export at its path, each a plain write of the same bytes: a copy of
     each episode's video (``shutil.copyfile``, as the export's), one parquet write (pyarrow's
     defaults, as the export's) of the same frame table, its states read from the same
     ``states.npz`` files, and the export's other parquet tables and JSON texts written as they
     are (read from a first export);
   - *frames*: only the videos and the frame table, into one folder (the limit of the first
     version, which left the metadata files out).
   The figure is limit time / export time (goal: at least 0.8). The three are run ``--repeats``
   times, alternating, and the best of each kept; both wall and CPU time are printed (on a loaded
   machine the wall time holds the waits for a core, the process's CPU time does not).

    python benchmarks/lerobot_export_rate.py [--episodes 4] [--width 112] [--height 112] [--subtasks 7]
    python benchmarks/lerobot_export_rate.py --data DIR    # an existing tea dataset: step 2 only
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def generate_with_state_timing(out: Path, episodes: int, width: int, height: int, subtasks: int) -> tuple[float, float, int]:
    """(generation seconds, seconds in the state recorder, frames) of one tea dataset."""
    from sim import states
    from sim.tasks.tea.dataset import generate_tea

    spent = [0.0]
    record, write = states.StateRecorder.record, states.StateRecorder.write

    def timed(method):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - start
        return wrapper

    states.StateRecorder.record, states.StateRecorder.write = timed(record), timed(write)
    try:
        start = time.perf_counter()
        metas = generate_tea(out, episodes, seed=5, width=width, height=height, subtasks=subtasks, workers=1,
                             progress=False)
        elapsed = time.perf_counter() - start
    finally:
        states.StateRecorder.record, states.StateRecorder.write = record, write
    return elapsed, spent[0], sum(m["frames"] for m in metas)


def export_bytes(lerobot: Path) -> tuple[np.ndarray, dict[Path, Any], dict[Path, str]]:
    """What a first export wrote besides its videos and frame table, for the limits to write again
    as they are: the frame table's ``subtask_index``, and by path the other parquet tables and the
    JSON texts."""
    import pyarrow.parquet as pq

    tables = {path.relative_to(lerobot): pq.read_table(path) for path in sorted(lerobot.glob("meta/**/*.parquet"))}
    texts = {path.relative_to(lerobot): path.read_text() for path in sorted(lerobot.glob("meta/*.json"))}
    frames = pq.read_table(lerobot / "data" / "chunk-000" / "file-000.parquet")
    return frames.column("subtask_index").to_numpy(), tables, texts


def raw_limit(data: Path, out: Path, subtask_index: np.ndarray, tables: dict[Path, Any] | None = None,
              texts: dict[Path, str] | None = None) -> None:
    """Copy each episode's video and write the frame table (the export's columns, the states read
    from the same ``states.npz`` files) to one parquet file, into ``out``; with ``tables`` and
    ``texts``, into the export's paths, and write those too: every file of the export, each a
    plain write."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    layout = tables is not None
    videos = out / "videos" / "observation.images.demo" / "chunk-000" if layout else out
    frames_path = out / "data" / "chunk-000" / "file-000.parquet" if layout else out / "file-000.parquet"
    videos.mkdir(parents=True)
    parts: dict[str, list[np.ndarray]] = {}
    total = 0
    for number, folder in enumerate(sorted((data / "episodes").iterdir())):
        shutil.copyfile(folder / "video.mp4", videos / f"file-{number:03d}.mp4")
        with np.load(folder / "states.npz") as archive:
            frames = len(archive["joint_position"])
            for key in ("joint_position", "joint_velocity", "action", "end_effector_pose"):
                parts.setdefault(key, []).append(archive[key].reshape(frames, -1))
        for key, values in (("timestamp", np.arange(frames, dtype=np.float32) / 10),
                            ("frame_index", np.arange(frames)), ("episode_index", np.full(frames, number)),
                            ("index", np.arange(total, total + frames)), ("task_index", np.zeros(frames, np.int64))):
            parts.setdefault(key, []).append(values)
        total += frames
    table = {"subtask_index": pa.array(subtask_index)}
    for key, values in parts.items():
        values = np.concatenate(values)
        table[key] = pa.array(values) if values.ndim == 1 else \
            pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
    frames_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(table), frames_path)
    for path, metadata in (tables or {}).items():
        (out / path).parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(metadata, out / path)
    for path, text in (texts or {}).items():
        (out / path).write_text(text)


def timed(function, *args) -> tuple[float, float]:
    """(wall, CPU) seconds of ``function(*args)``; the CPU time is the process's, user and system
    (the writes' included)."""
    wall, cpu = time.perf_counter(), time.process_time()
    function(*args)
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--width", type=int, default=112)
    parser.add_argument("--height", type=int, default=112)
    parser.add_argument("--subtasks", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--data", type=Path, default=None, help="an existing tea dataset to export (no generation)")
    args = parser.parse_args()
    from formats.lerobot import export_lerobot

    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        data = args.data or work / "tea"
        if args.data is None:
            elapsed, in_states, frames = generate_with_state_timing(data, args.episodes, args.width, args.height,
                                                                   args.subtasks)
            print(f"generate tea: {args.episodes} episodes, {frames} frames at 10 fps, {args.width}x{args.height}, "
                  f"{elapsed:.1f} s; per-frame states {in_states * 1e3:.1f} ms = {100 * in_states / elapsed:.2f} % "
                  f"of it ({in_states / frames * 1e6:.0f} us a frame)")
        export_lerobot(data, work / "first")  # imports and caches warm, and the bytes the limits write
        subtask_index, tables, texts = export_bytes(work / "first")
        runs: dict[str, list[tuple[float, float]]] = {"all": [], "frames": [], "export": []}
        for k in range(args.repeats):  # the three alternating
            runs["all"].append(timed(raw_limit, data, work / f"all-{k}", subtask_index, tables, texts))
            runs["frames"].append(timed(raw_limit, data, work / f"frames-{k}", subtask_index))
            runs["export"].append(timed(export_lerobot, data, work / f"lerobot-{k}"))
            for name in ("all", "frames", "lerobot"):
                shutil.rmtree(work / f"{name}-{k}")
        video_mb = sum(p.stat().st_size for p in (data / "episodes").glob("*/video.mp4")) / 1e6
        labels = {"all": f"limit all (every file of the export: {video_mb:.1f} MB of video copied, the frame table, "
                         "the other tables and the JSON written)",
                  "frames": "limit frames (the videos copied and the frame table written, no metadata)",
                  "export": "export_lerobot"}
        for name, times in runs.items():
            wall, cpu = np.asarray(times).T * 1e3
            print(f"{labels[name]}: wall best {wall.min():.1f} ms, median {np.median(wall):.1f} ms; "
                  f"CPU best {cpu.min():.1f} ms, median {np.median(cpu):.1f} ms; of {args.repeats}")
        best = {name: np.min(times, 0) for name, times in runs.items()}
        for name in ("all", "frames"):
            wall, cpu = best[name] / best["export"]
            print(f"export speed / limit {name}: {wall:.2f} wall, {cpu:.2f} CPU (best of each; goal >= 0.8)")


if __name__ == "__main__":
    main()
