"""Where a tea rollout's wall time goes: inside MuJoCo's ``mj_step``, or outside it (everything else).

Both are timed together in one process, so the ratio (seconds outside per second inside) does
not drift with the machine's speed the way two rates measured one after the other do. The
physics time is measured by wrapping the ``mj_step`` that ``sim.tasks.tea.world`` calls (a
measuring shim for this script alone; nothing else changes), over ``--episodes`` oracle rollouts
without rendering.

    python benchmarks/loop_split.py --model MODEL_DIR [--episodes 1] [--seed 0]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import types
from pathlib import Path

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

import sim.tasks.tea.world as tea_world
from execution.rollout import rollout
from formats.errors import ModelError
from learning.policies.factory import make_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="a tea model")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    try:
        make_policy(args.model)  # a bad --model fails here, in one line, before any timing
    except ModelError as error:
        raise SystemExit(f"loop_split: {error}") from None
    inside = [0.0]
    step = mujoco.mj_step

    def timed_step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        began = time.perf_counter()
        step(model, data, nstep)
        inside[0] += time.perf_counter() - began

    shim = types.SimpleNamespace(**{name: getattr(mujoco, name) for name in dir(mujoco) if not name.startswith("__")})
    shim.mj_step = timed_step
    tea_world.mujoco = shim
    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        info = rollout("tea", args.model, args.episodes, out, seed=args.seed, render=False, progress=False)
        wall = time.perf_counter() - began
    simulated = sum(e["duration_s"] for e in info["per_episode"])
    outside = wall - inside[0]
    print(f"tea loop ({args.episodes} oracle episode(s), no rendering): {simulated:.1f} simulated s "
          f"in {wall:.2f} wall s")
    print(f"  inside mj_step: {inside[0]:.2f} s; outside: {outside:.2f} s; "
          f"outside per second inside: {outside / inside[0]:.2f}")


if __name__ == "__main__":
    main()
