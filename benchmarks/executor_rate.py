"""Generation throughput with the local process pool and with Ray, on this machine, in one run.

The same dataset is generated twice into fresh folders, once by each executor with the same number
of workers: episodes per minute of each, Ray's one-off start (``ray.init``, once a run) apart, and
Ray's overhead per episode: the wall time per episode beyond the local pool's (worker start,
shipping each job and its result). The ratio is Ray's time over the pool's; the two datasets are
checked to be the same.

    python benchmarks/executor_rate.py greeting [--episodes 8] [--workers 2] [--width 640] [--height 480]
"""

from __future__ import annotations

import argparse
import filecmp
import os
import tempfile
import time
from pathlib import Path

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)

from execution.tasks import runtimes
from formats.executors import Executor, LocalExecutor, RayExecutor
from sim.tasks import get_task, tasks


def generation_time(task: str, out: Path, episodes: int, width: int, height: int, executor: Executor) -> float:
    """Wall seconds to generate ``episodes`` episodes of ``task`` into ``out`` on ``executor``."""
    runtime = runtimes().get(task)
    options = runtime.default_generate_options(episodes) if runtime is not None else {}
    start = time.perf_counter()
    get_task(task).generate(out, episodes, width=width, height=height, progress=False, executor=executor, **options)
    return time.perf_counter() - start


def same_dataset(a: Path, b: Path) -> bool:
    """Whether every file but the lock is the same, byte for byte."""
    names = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file() and p.name != ".lock")
    theirs = sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file() and p.name != ".lock")
    _, mismatch, errors = filecmp.cmpfiles(a, b, names, shallow=False)
    return names == theirs and not mismatch and not errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=sorted(tasks()))
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    args = parser.parse_args()
    task = get_task(args.task)
    width, height = args.width or task.size[0], args.height or task.size[1]
    ray = RayExecutor(workers=args.workers)
    with tempfile.TemporaryDirectory() as scratch:
        local_s = generation_time(args.task, Path(scratch) / "local", args.episodes, width, height,
                                  LocalExecutor(args.workers))
        began = time.perf_counter()
        ray.connect()
        start_s = time.perf_counter() - began
        ray_s = generation_time(args.task, Path(scratch) / "ray", args.episodes, width, height, ray)
        same = same_dataset(Path(scratch) / "local", Path(scratch) / "ray")
    print(f"{args.task}: {args.episodes} episodes at {width}x{height}, {args.workers} workers, {os.cpu_count()} cores")
    print(f"  local pool: {args.episodes / local_s * 60:6.1f} episodes/min ({local_s / args.episodes:.2f} s per episode)")
    print(f"  ray:        {args.episodes / ray_s * 60:6.1f} episodes/min ({ray_s / args.episodes:.2f} s per episode), "
          f"after {start_s:.1f} s to start Ray (once a run)")
    print(f"  Ray's overhead: {(ray_s - local_s) / args.episodes:+.2f} s per episode; ratio ray/local {ray_s / local_s:.2f}; "
          f"same bytes: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
