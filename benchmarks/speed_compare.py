"""Tea's speed figures for two checkouts, run in turns in one run: each a ratio to its raw limit.

For each checkout (``PYTHONPATH`` set to it; this folder's benchmark scripts for both), in turns:

- generation: ``generate_rate.py tea`` (224x224), one episode on one worker: frames/s against raw
  physics+render; then ``--episodes 2`` on one worker and on two: the two workers' speed-up;
- closed loop: ``loop_rate.py tea --no-render``, one oracle episode: share of raw physics; then two
  episodes on one worker and on two: the speed-up;
- recording: a one-episode tea rollout with ``--rerun``, read by ``rerun rrd stats``: its chunks
  against the theoretical lower bound;
- workers: beside the two speed-ups, their raw limit: bare tea physics in two processes at once
  against one alone (two cores may not give twice one's rate).

    python benchmarks/speed_compare.py [--before /tmp/before] --model MODEL_DIR [--after .]
        [--parts generation,loop,recording,workers]

Make the ``before`` checkout with ``git worktree add /tmp/before COMMIT``.

On a shared or virtual machine whose speed drifts (this one's changed by half within an hour),
``--repeat N`` measures every figure N times, the checkouts (and one and two workers) in turns
within each round, and prints each figure's median with its range.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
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


RAW_PHYSICS = """
import sys
sys.path.insert(0, sys.argv[1])
from loop_rate import raw_realtime_factor
print(raw_realtime_factor("tea", 64, 64, False, float(sys.argv[2]))[0])
"""


def raw_scaling(checkout: Path, seconds: float = 8.0) -> float:
    """The raw limit of two workers: bare tea physics in two processes at once against one alone
    (the sum of their simulated s per wall s over one's), measured now."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    command = [sys.executable, "-c", RAW_PHYSICS, str(HERE), str(seconds)]
    one = float(subprocess.run(command, env=env, cwd=checkout, capture_output=True, text=True, check=True).stdout)
    pair = [subprocess.Popen(command, env=env, cwd=checkout, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [process.communicate()[0] for process in pair]
    if any(process.returncode for process in pair):
        raise SystemExit("the raw physics of two processes failed")
    return sum(float(output) for output in outputs) / one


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
    stats = re.sub(r"(?<=\d)[ \u00a0\u2009\u202f](?=\d{3})", "", stats)  # "2 812": a thousands separator
    return (int(number(r"effective:\s+(\d+) chunks", stats)),
            int(number(r"theoretical lower bound:\s+(\d+) chunks", stats)))


def spread(values: list[float], digits: int = 2, suffix: str = "") -> str:
    """The median, and with several values their range."""
    middle = f"{statistics.median(values):.{digits}f}{suffix}"
    if len(values) == 1:
        return middle
    return f"{middle} ({min(values):.{digits}f}-{max(values):.{digits}f}{suffix}, {len(values)} runs)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, help="the checkout to compare with (leave out: the after figures alone)")
    parser.add_argument("--after", type=Path, default=HERE.parent)
    parser.add_argument("--model", type=Path, required=True, help="a tea model (the closed loop's policy)")
    parser.add_argument("--parts", default="generation,loop,recording,workers",
                        help="which figures, comma-separated (default: all)")
    parser.add_argument("--repeat", type=int, default=1, help="rounds of every measurement (default 1)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    parts = set(args.parts.split(","))
    checkouts = {"before": args.before.resolve()} if args.before else {}
    checkouts["after"] = args.after.resolve()
    values: dict[str, dict[str, list[float]]] = {name: {} for name in checkouts}

    def keep(name: str, what: str, value: float) -> None:
        values[name].setdefault(what, []).append(value)

    for _ in range(args.repeat):
        for name, checkout in checkouts.items() if "generation" in parts else ():
            frames, raw, cpu = generation(checkout, 1, 1)
            keep(name, "generation 224x224, share of raw physics+render", frames / raw)
            keep(name, "generation 224x224, the same in CPU time", cpu)
        for name, checkout in checkouts.items() if "loop" in parts else ():
            loop, raw, cpu = closed_loop(checkout, args.model, 1, 1)
            keep(name, "tea loop, no rendering, share of raw physics", loop / raw)
            keep(name, "tea loop, the same in CPU time", cpu)
        for name, checkout in checkouts.items() if "recording" in parts else ():
            chunks, bound = recording(checkout, args.model)
            keep(name, "one-episode rollout .rrd, chunks / lower bound", chunks / bound)
        if "workers" in parts:
            for name, checkout in checkouts.items():
                one, _, _ = generation(checkout, 2, 1)
                two, _, _ = generation(checkout, 2, 2)
                keep(name, "generation, 2 workers / 1 (2 episodes)", two / one)
            for name, checkout in checkouts.items():
                one, _, _ = closed_loop(checkout, args.model, 2, 1)
                two, _, _ = closed_loop(checkout, args.model, 2, 2)
                keep(name, "rollouts, 2 workers / 1 (2 episodes)", two / one)
            raw = raw_scaling(checkouts["after"])
            for name in checkouts:  # the machine's own limit, measured once a round for both
                keep(name, "raw tea physics, 2 processes / 1 (the limit of the rows above)", raw)
    print("| what | " + " | ".join(checkouts) + " |")
    print("|---|" + "---|" * len(checkouts))
    for what in values["after"]:
        suffix = "x" if "/" in what else ""
        print(f"| {what} | " + " | ".join(spread(values[name][what], suffix=suffix) for name in checkouts) + " |")


if __name__ == "__main__":
    main()
