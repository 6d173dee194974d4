"""Where a tea demonstration's or rollout's time goes: cProfile of one episode, its top costs.

``generate`` profiles one demonstration of ``tlfd generate tea`` (in this process: no worker,
rendering at the dataset's size, the video written); ``rollout`` one oracle rollout of the closed
loop (``--no-render`` by default: the loop the real-time factor is measured on). Prints the
episode's wall time and the top ``--top`` functions by own time (``tottime``) and by cumulative
time, both in CPU seconds of this process (``time.process_time``: what else loads the machine
stays out).

    python benchmarks/profile_tea.py generate [--subtasks 7] [--width 224] [--height 224] [--top 10]
    python benchmarks/profile_tea.py rollout --model MODEL_DIR [--render] [--top 10]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import numpy as np


def profile_generation(subtasks: int, width: int, height: int) -> cProfile.Profile:
    from sim.generation import episode_seeds
    from sim.tasks.tea.dataset import Demonstrator, TeaConfig, TeaEpisode
    import sim.rendering, sim.tasks.tea.world, sim.video  # noqa: F401, E401  (imported outside the profile)

    people = Demonstrator.sample(4, np.random.default_rng(np.random.SeedSequence([0, 0x7EA])))
    episode = TeaEpisode(tuple(people), TeaConfig(width=width, height=height, subtasks=subtasks), 0)
    with tempfile.TemporaryDirectory() as folder:
        profile = cProfile.Profile(time.process_time)
        profile.runcall(episode, 0, episode_seeds(0, 1)[0], Path(folder))
    return profile


def profile_rollout(model_dir: Path, render: bool) -> cProfile.Profile:
    from execution.rollout import rollout
    from learning.policies.factory import make_policy

    make_policy(model_dir)  # the policy's imports (pgmpy...) happen here, outside the profile
    with tempfile.TemporaryDirectory() as out:
        profile = cProfile.Profile(time.process_time)
        # One worker runs in this process (the local executor's in-process path), so cProfile sees it.
        profile.runcall(rollout, "tea", model_dir, 1, out, render=render, progress=False)
    return profile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("generate", "rollout"))
    parser.add_argument("--model", type=Path, help="a tea model (rollout)")
    parser.add_argument("--subtasks", type=int, default=7)
    parser.add_argument("--width", type=int, default=224)
    parser.add_argument("--height", type=int, default=224)
    parser.add_argument("--render", action="store_true", help="rollout: render the camera at 64x64")
    parser.add_argument("--top", type=int, default=10)
    args = parser.parse_args()
    if args.what == "rollout" and args.model is None:
        parser.error("rollout needs --model")
    began = time.perf_counter()
    if args.what == "generate":
        profile = profile_generation(args.subtasks, args.width, args.height)
    else:
        profile = profile_rollout(args.model, args.render)
    print(f"{args.what}: one episode in {time.perf_counter() - began:.1f} s under cProfile")
    stats = pstats.Stats(profile)
    stats.strip_dirs().sort_stats("tottime").print_stats(args.top)
    stats.sort_stats("cumulative").print_stats(args.top)


if __name__ == "__main__":
    main()
