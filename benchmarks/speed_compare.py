"""Tea's speed figures for two checkouts, run in turns in one run: each a ratio to its raw limit.

For each checkout (``PYTHONPATH`` set to it; this folder's benchmark scripts for both), in turns:

- generation: ``generate_rate.py tea`` (224x224), one episode on one worker: frames/s against raw
  physics+render; then ``--episodes 2`` on one worker and on two: the two workers' speed-up;
- closed loop: ``loop_rate.py tea --no-render``, one oracle episode: share of raw physics; then two
  episodes on one worker and on two: the speed-up;
- recording: a one-episode tea rollout with ``--rerun``, read by ``rerun rrd stats``: its chunks
  against the theoretical lower bound.

    python benchmarks/speed_compare.py [--before /tmp/before] --model MODEL_DIR [--after .]
        [--parts generation,loop,recording,workers]

Make the ``before`` checkout with ``git worktree add /tmp/before COMMIT``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

ROLLOUT_WITH_RECORDING = """
import sys
import sim
from execution.rollout import rollout
rollout("tea", sys.argv[1], 1, sys.argv[2], rerun_path=sys.argv[3], progress=False)
"""


def run(checkout: Path, args: list[str]) -> str:
    env = {**os.environ, "PYTHONPATH": str(checkout), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "RERUN_ANALYTICS": "0"}
    began = time.perf_counter()
    result = subprocess.run([sys.executable, *args], env=env, cwd=checkout, capture_output=True, text=True)
    if result.returncode:
        raise SystemExit(f"{checkout}: {' '.join(args)} failed:\n{result.stderr[-3000:]}")
    print(f"    ({checkout.name or checkout}: {' '.join(Path(a).name for a in args[:2])} ... "
          f"{time.perf_counter() - began:.0f} s)", file=sys.stderr)
    return result.stdout


def number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    if match is None:
        raise SystemExit(f"no {pattern!r} in:\n{text}")
    return float(match.group(1))


def generation(checkout: Path, episodes: int, workers: int) -> tuple[float, float, float | None]:
    """(frames/s, raw physics+render frames/s, the same ratio in CPU time of the one process)."""
    out = run(checkout, [str(HERE / "generate_rate.py"), "tea", "--episodes", str(episodes), "--workers", str(workers)])
    print(f"    {checkout.name}, {episodes} episode(s) on {workers} worker(s):"
          f"{''.join(line for line in out.splitlines(keepends=True) if 'tracking error' in line)}", file=sys.stderr)
    return (number(r"episodes/min, ([\d.]+) frames/s", out), number(r"limit \(one process\): ([\d.]+)", out),
            number(r"cpu ratio ([\d.]+)", out) if workers == 1 else None)


def closed_loop(checkout: Path, model: Path, episodes: int, workers: int) -> tuple[float, float, float | None]:
    """(simulated s per wall s, all workers; raw physics, one process; the ratio in CPU time of one process)."""
    out = run(checkout, [str(HERE / "loop_rate.py"), "tea", "--model", str(model), "--episodes", str(episodes),
                         "--workers", str(workers), "--no-render"])
    return (number(r"closed loop:\s+([\d.]+)", out), number(r"raw physics:\s+([\d.]+)", out),
            number(r"cpu ratio ([\d.]+)", out) if workers == 1 else None)


def recording(checkout: Path, model: Path) -> tuple[int, int]:
    """(chunks, theoretical lower bound) of a one-episode tea rollout's .rrd."""
    with tempfile.TemporaryDirectory() as folder:
        rrd = Path(folder) / "tea.rrd"
        run(checkout, ["-c", ROLLOUT_WITH_RECORDING, str(model), str(Path(folder) / "out"), str(rrd)])
        rerun = Path(sys.executable).with_name("rerun")
        stats = subprocess.run([str(rerun), "rrd", "stats", str(rrd)], capture_output=True, text=True,
                               env={**os.environ, "RERUN_ANALYTICS": "0"}).stdout
    return int(number(r"effective:\s+([\d ]+) chunks", stats.replace("\u202f", ""))), \
        int(number(r"theoretical lower bound:\s+([\d ]+) chunks", stats.replace("\u202f", "")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, help="the checkout to compare with (leave out: the after figures alone)")
    parser.add_argument("--after", type=Path, default=HERE.parent)
    parser.add_argument("--model", type=Path, required=True, help="a tea model (the closed loop's policy)")
    parser.add_argument("--parts", default="generation,loop,recording,workers",
                        help="which figures, comma-separated (default: all)")
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    checkouts = {"before": args.before.resolve()} if args.before else {}
    checkouts["after"] = args.after.resolve()
    rows: dict[str, dict[str, str]] = {name: {} for name in checkouts}
    for name, checkout in checkouts.items() if "generation" in parts else ():
        frames, raw, cpu = generation(checkout, 1, 1)
        rows[name]["generation 224x224, frames/s (raw physics+render)"] = f"{frames:.1f} ({raw:.1f}): {frames / raw:.2f}"
        rows[name]["generation 224x224, the same in CPU time"] = f"{cpu:.2f}"
    for name, checkout in checkouts.items() if "loop" in parts else ():
        loop, raw, cpu = closed_loop(checkout, args.model, 1, 1)
        rows[name]["tea loop, no rendering, sim s/s (raw physics)"] = f"{loop:.2f} ({raw:.2f}): {loop / raw:.2f}"
        rows[name]["tea loop, the same in CPU time"] = f"{cpu:.2f}"
    for name, checkout in checkouts.items() if "recording" in parts else ():
        chunks, bound = recording(checkout, args.model)
        rows[name]["one-episode rollout .rrd, chunks (lower bound)"] = f"{chunks} ({bound}): {chunks / bound:.1f}x"
    if "workers" in parts:
        for name, checkout in checkouts.items():
            one, _, _ = generation(checkout, 2, 1)
            two, _, _ = generation(checkout, 2, 2)
            rows[name]["generation, 2 workers / 1 (2 episodes)"] = f"{two:.1f} / {one:.1f} frames/s: {two / one:.2f}x"
        for name, checkout in checkouts.items():
            one, _, _ = closed_loop(checkout, args.model, 2, 1)
            two, _, _ = closed_loop(checkout, args.model, 2, 2)
            rows[name]["rollouts, 2 workers / 1 (2 episodes)"] = f"{two:.2f} / {one:.2f} sim s/s: {two / one:.2f}x"
    print("| what | " + " | ".join(checkouts) + " |")
    print("|---|" + "---|" * len(checkouts))
    for what in rows["after"]:
        print(f"| {what} | " + " | ".join(rows[name][what] for name in checkouts) + " |")


if __name__ == "__main__":
    main()
