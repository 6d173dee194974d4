"""Generation throughput with the local process pool and with Ray, on this machine, in one run.

The same dataset is generated into fresh folders with the same number of workers by the local
pool, by a freshly started Ray (``cold``: what one ``tlfd generate --executor ray`` costs: Ray's
start, timed apart, then new workers), and by that Ray again (``warm``: its workers, already
started, serve a later call of the same process, as the sweeps' will). The three take turns
``--repeats`` times, so that whatever else loads the machine falls on all alike; each keeps its
fastest run. Printed: episodes per minute; Ray's overhead per episode, the wall time per episode
beyond the local pool's (worker start, shipping each job and its result); the ratio of Ray's time
to the pool's; and whether the datasets are the same, byte for byte.

    python benchmarks/executor_rate.py greeting [--episodes 8] [--workers 2] [--repeats 2] [--width 640] [--height 480]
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
from parallel.executors import Executor, LocalExecutor, RayExecutor
from parallel.executors.ray_executor import import_ray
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
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    task = get_task(args.task)
    width, height = args.width or task.size[0], args.height or task.size[1]
    local, ray = LocalExecutor(args.workers), RayExecutor(workers=args.workers)
    times: dict[str, list[float]] = {"local": [], "start": [], "cold": [], "warm": []}
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            times["local"].append(generation_time(args.task, Path(scratch) / f"local{repeat}", args.episodes,
                                                  width, height, local))
            import_ray().shutdown()
            began = time.perf_counter()
            ray.connect()
            times["start"].append(time.perf_counter() - began)
            for kind in ("cold", "warm"):
                times[kind].append(generation_time(args.task, Path(scratch) / f"{kind}{repeat}", args.episodes,
                                                   width, height, ray))
        same = all(same_dataset(Path(scratch) / "local0", Path(scratch) / f"{kind}0") for kind in ("cold", "warm"))
    best = {kind: min(values) for kind, values in times.items()}
    print(f"{args.task}: {args.episodes} episodes at {width}x{height}, {args.workers} workers, {os.cpu_count()} cores; "
          f"fastest of {args.repeats} runs: " + "; ".join(f"{kind} {', '.join(f'{t:.1f}' for t in values)} s"
                                                          for kind, values in times.items()))
    for kind, label in (("local", "local pool"), ("cold", "ray, cold"), ("warm", "ray, warm")):
        line = (f"  {label + ':':11} {args.episodes / best[kind] * 60:6.1f} episodes/min "
                f"({best[kind] / args.episodes:.2f} s per episode)")
        if kind != "local":
            line += (f"; overhead {(best[kind] - best['local']) / args.episodes:+.2f} s per episode, "
                     f"ratio ray/local {best[kind] / best['local']:.2f}")
        print(line + (f"; after {best['start']:.1f} s to start Ray" if kind == "cold" else ""))
    print(f"  same bytes: {'yes' if same else 'NO'}")

if __name__ == "__main__":
    main()
