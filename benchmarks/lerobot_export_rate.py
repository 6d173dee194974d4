"""The LeRobot export beside its raw limit, and what per-frame states cost a generation run.

1. ``generate``: a tea dataset is made in this process (one worker), with the time spent recording
   and writing the robot's states (``sim.states.StateRecorder``) summed over the run: its share of
   the generation time is the figure (goal: at most 5 % at 10 fps).
2. ``export``: ``export_lerobot`` of that dataset, against the raw limit measured in the same run:
   a plain copy of the same video bytes and one parquet write of the same frame table (read from
   the same ``states.npz`` files). The figure is limit time / export time (goal: at least 0.8).
   Each is run ``--repeats`` times, alternating, and the best of each kept.

    python benchmarks/lerobot_export_rate.py [--episodes 4] [--width 112] [--height 112] [--subtasks 7]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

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


def raw_limit(data: Path, out: Path) -> float:
    """Seconds to copy the dataset's videos and write its frame table to one parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    start = time.perf_counter()
    out.mkdir(parents=True)
    parts: dict[str, list[np.ndarray]] = {}
    for number, folder in enumerate(sorted((data / "episodes").iterdir())):
        shutil.copyfile(folder / "video.mp4", out / f"{number:06d}.mp4")
        with np.load(folder / "states.npz") as archive:
            frames = len(archive["joint_position"])
            for key in ("joint_position", "joint_velocity", "action", "end_effector_pose"):
                parts.setdefault(key, []).append(archive[key].reshape(frames, -1))
        parts.setdefault("timestamp", []).append(np.arange(frames, dtype=np.float32) / 10)
        for key in ("frame_index", "episode_index", "index", "task_index", "subtask_index"):
            parts.setdefault(key, []).append(np.arange(frames))
    table = {}
    for key, values in parts.items():
        values = np.concatenate(values)
        table[key] = pa.array(values) if values.ndim == 1 else \
            pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
    pq.write_table(pa.table(table), out / "file-000.parquet")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--width", type=int, default=112)
    parser.add_argument("--height", type=int, default=112)
    parser.add_argument("--subtasks", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    from formats.lerobot import export_lerobot

    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        data = work / "tea"
        elapsed, in_states, frames = generate_with_state_timing(data, args.episodes, args.width, args.height,
                                                               args.subtasks)
        print(f"generate tea: {args.episodes} episodes, {frames} frames at 10 fps, {args.width}x{args.height}, "
              f"{elapsed:.1f} s; per-frame states {in_states * 1e3:.1f} ms = {100 * in_states / elapsed:.2f} % "
              f"of it ({in_states / frames * 1e6:.0f} us a frame)")
        limits, exports = [], []
        for k in range(args.repeats):
            limits.append(raw_limit(data, work / f"raw-{k}"))
            start = time.perf_counter()
            export_lerobot(data, work / f"lerobot-{k}")
            exports.append(time.perf_counter() - start)
        video_mb = sum(p.stat().st_size for p in (data / "episodes").glob("*/video.mp4")) / 1e6
        print(f"raw limit (copy {video_mb:.1f} MB of video + one parquet write of the frame table): best "
              f"{min(limits) * 1e3:.0f} ms of {[round(t * 1e3) for t in limits]}")
        print(f"export lerobot: best {min(exports) * 1e3:.0f} ms of {[round(t * 1e3) for t in exports]}")
        print(f"export speed / raw limit: {min(limits) / min(exports):.2f} (goal >= 0.8)")


if __name__ == "__main__":
    main()
