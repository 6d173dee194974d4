"""Generation with ``--perturb`` next to generation without it, on the same episodes, side by side.

Both datasets are made in this run, one after the other in the same process, from the same seed
(so the same sessions or demonstrations), and the raw physics + render rate of the scene is
measured in the same run as the limit. The figure the perturbation issue asks for is the ratio
of the perturbed rate to the plain one (goal: at least 0.9 at ``all=2``). Beside the wall-clock
rate it prints the rate per CPU second of this process (every thread of it: the renderer's, the
video encoder's), which another user's load on the machine disturbs far less.

    python benchmarks/perturb_rate.py greeting [--perturb all=2] [--episodes 4] [--width 160] [--height 120]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

from generate_rate import raw_frame_rate
from sim.perturb import parse_spec
from sim.tasks import get_task


def rate(task: str, episodes: int, width: int, height: int, seed: int, perturb) -> tuple[float, int, float]:
    """(frames per wall second, frames, frames per CPU second of this process) of one dataset."""
    from execution.tasks import runtimes

    runtime = runtimes().get(task)
    options = runtime.default_generate_options(episodes) if runtime is not None else {}
    if perturb.active:
        options["perturb"] = perturb
    with tempfile.TemporaryDirectory() as out:
        start, cpu = time.perf_counter(), time.process_time()
        metas = get_task(task).generate(out, episodes, seed=seed, width=width, height=height, workers=1,
                                        progress=False, **options)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    frames = sum(m["frames"] for m in metas)
    return frames / elapsed, frames, frames / cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=("tea", "greeting"))
    parser.add_argument("--perturb", default="all=2")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=2, help="alternate plain and perturbed runs this many times")
    args = parser.parse_args()

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    task = get_task(args.task)
    raw, _ = raw_frame_rate(args.task, task.fps, args.width, args.height)
    spec = parse_spec(args.task, args.perturb)
    plain, perturbed = [], []
    for _ in range(args.repeats):  # alternated, so that a slower minute of the machine hits both
        plain.append(rate(args.task, args.episodes, args.width, args.height, args.seed, parse_spec(args.task, "")))
        perturbed.append(rate(args.task, args.episodes, args.width, args.height, args.seed, spec))
    best_plain, best_perturbed = max(r[0] for r in plain), max(r[0] for r in perturbed)
    cpu_plain, cpu_perturbed = max(r[2] for r in plain), max(r[2] for r in perturbed)
    print(f"{args.task}, {args.episodes} episodes at {args.width}x{args.height}, one worker, best of {args.repeats}:")
    print(f"  raw physics + render limit: {raw:.1f} frames/s")
    print(f"  without --perturb: {best_plain:.1f} frames/s ({plain[0][1]} frames; {best_plain / raw:.2f} of raw)")
    print(f"  --perturb {spec.text}: {best_perturbed:.1f} frames/s ({perturbed[0][1]} frames; "
          f"{best_perturbed / raw:.2f} of raw)")
    print(f"  ratio perturbed / plain: {best_perturbed / best_plain:.2f} (goal >= 0.9)")
    print(f"  per CPU second: {cpu_plain:.1f} without, {cpu_perturbed:.1f} with; ratio {cpu_perturbed / cpu_plain:.2f}")
    print(f"  each run's wall-clock ratio: {', '.join(f'{b[0] / a[0]:.2f}' for a, b in zip(plain, perturbed))}")
    print(f"  load average (1, 5, 15 min) at the end: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
