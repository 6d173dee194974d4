"""Where a tea rollout's wall time goes: inside MuJoCo's ``mj_step``, or outside it, by part.

Everything is timed together in one process, so the ratios (seconds outside per second inside)
do not drift with the machine's speed the way two rates measured one after the other do. The
time of each part is measured by wrapping the function that does it (measuring shims for this
script alone; nothing else changes), over ``--episodes`` oracle rollouts without rendering:

- physics: the ``mj_step`` that ``sim.tasks.tea.world`` calls;
- IK solve: ``DualArmTracker.track``, one QP of mink's per 20 ms interval (built by mink,
  solved by DAQP);
- skill targets: ``TeaWorld._skill_targets``, the tool poses along the keyframes' screw paths;
- reach checks: ``TeaWorld._reach_failure``, the dry runs when a skill starts;
- following check: ``TeaWorld._check_following``;
- effects: ``TeaEffects.update``;
- the rest: the ticks' bookkeeping (servo commands, the tool trace), the observer, the policy,
  the records and the world's set-up.

The raw limit is measured in the same run (bare tea physics, before and after the rollouts, as
``loop_rate.py`` does), so the script also prints the share of raw physics the loop keeps and
what it would keep if a part cost nothing: the floor each part sets on the loop's speed.

``--ticks-per-solve N`` runs the IK once every N control ticks (250/N Hz) instead of
``TeaWorld.TICKS_PER_SOLVE`` (5: 50 Hz): an experiment of this script alone, which changes
the rollouts' answers and whose tracking accuracy it does not check.

    python benchmarks/loop_split.py --model MODEL_DIR [--episodes 1] [--seed 0] [--ticks-per-solve N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import types
from collections import defaultdict
from pathlib import Path

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

import sim.tasks.tea.world as tea_world
from execution.rollout import rollout
from formats.errors import ModelError
from learning.policies.factory import make_policy
from loop_rate import raw_realtime_factor
from sim.tasks.tea.effects import TeaEffects
from sim.tasks.tea.tracker import DualArmTracker

# (label, class, method): the parts, in the order printed. None of them calls another.
PARTS = (
    ("IK solve", DualArmTracker, "track"),
    ("skill targets", tea_world.TeaWorld, "_skill_targets"),
    ("reach checks", tea_world.TeaWorld, "_reach_failure"),
    ("following check", tea_world.TeaWorld, "_check_following"),
    ("effects", TeaEffects, "update"),
)


def _timed(function, seconds: defaultdict, label: str):
    def wrapper(*args, **kwargs):
        began = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[label] += time.perf_counter() - began
    return wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="a tea model")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ticks-per-solve", type=int, default=None,
                        help="run the IK once every N ticks (an experiment: changes the answers)")
    args = parser.parse_args()
    if args.episodes < 1:
        raise SystemExit(f"loop_split: --episodes {args.episodes} must be at least 1")
    if args.ticks_per_solve is not None and not 1 <= args.ticks_per_solve <= 50:
        raise SystemExit(f"loop_split: --ticks-per-solve {args.ticks_per_solve} outside 1 .. 50")
    try:
        make_policy(args.model)  # a bad --model fails here, in one line, before any timing
    except ModelError as error:
        raise SystemExit(f"loop_split: {error}") from None
    if args.ticks_per_solve is not None:
        tea_world.TeaWorld.TICKS_PER_SOLVE = args.ticks_per_solve
    seconds: defaultdict[str, float] = defaultdict(float)
    step = mujoco.mj_step

    def timed_step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        began = time.perf_counter()
        step(model, data, nstep)
        seconds["physics"] += time.perf_counter() - began

    shim = types.SimpleNamespace(**{name: getattr(mujoco, name) for name in dir(mujoco) if not name.startswith("__")})
    shim.mj_step = timed_step
    tea_world.mujoco = shim
    for label, owner, name in PARTS:
        setattr(owner, name, _timed(getattr(owner, name), seconds, label))
    raw_before = raw_realtime_factor("tea", 64, 64, False)[0]
    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        info = rollout("tea", args.model, args.episodes, out, seed=args.seed, render=False, progress=False)
        wall = time.perf_counter() - began
    raw = (raw_before + raw_realtime_factor("tea", 64, 64, False)[0]) / 2
    simulated = sum(e["duration_s"] for e in info["per_episode"])
    inside = seconds["physics"]
    outside = wall - inside
    raw_wall = simulated / raw  # what bare physics takes for the same simulated time
    rest = outside - sum(seconds[label] for label, _, _ in PARTS)
    hz = tea_world.TeaWorld.CONTROL_HZ / tea_world.TeaWorld.TICKS_PER_SOLVE
    print(f"tea loop ({args.episodes} oracle episode(s), no rendering, IK at {hz:g} Hz, "
          f"pc_success {info['aggregated']['pc_success']:.0f}): {simulated:.1f} simulated s in {wall:.2f} wall s")
    print(f"  raw physics (bare scene, same run): {raw:.2f} simulated s per wall s; the loop keeps "
          f"{raw_wall / wall:.2f} of it")
    print(f"  inside mj_step: {inside:.2f} s ({raw_wall / inside:.2f} of raw: the loop's own physics); "
          f"outside: {outside:.2f} s; outside per second inside: {outside / inside:.2f}")
    print(f"  {'part':<17} {'wall s':>7} {'per s inside':>13} {'share of raw kept without it':>29}")
    for label, value in [*((label, seconds[label]) for label, _, _ in PARTS), ("the rest", rest)]:
        print(f"  {label:<17} {value:7.2f} {value / inside:13.3f} {raw_wall / (wall - value):29.2f}")
    print(f"  share of raw kept with nothing outside mj_step: {raw_wall / inside:.2f}")


if __name__ == "__main__":
    main()
