"""The closed loop's real-time factor next to the raw physics + render rate of the same scene.

Real-time factor: simulated seconds per wall-clock second, over whole rollouts (world set-up,
physics, the executor's gestures or mink tracking, rendering at the perception rate, observer,
ITBN-RM). The raw rate is the bare simulator doing what the loop's world does each frame period:
step the physics through 1/fps s and render one frame at the same size and preset, nothing else.
Their ratio is the share of the raw budget the loop keeps.

    python benchmarks/loop_rate.py greeting --model /work/data/models/greeting [--episodes 8]
    python benchmarks/loop_rate.py tea --model MODEL_DIR [--episodes 1] [--no-render]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from execution.rollout import rollout
from execution.tasks import get_runtime, runtimes
from formats.errors import ModelError
from learning.policies.factory import make_policy
from sim.rendering import SceneRenderer
from sim.scenes import load_scene, scene_info


def raw_realtime_factor(task: str, width: int, height: int, render: bool, seconds: float = 3.0) -> tuple[float, float]:
    """Simulated seconds per wall second (and per CPU second) of bare physics plus one render per frame period."""
    scene = load_scene(task)
    model, data = scene.model, scene.data
    data.ctrl[:] = model.key("home").ctrl
    fps = get_runtime(task).perception_fps
    steps = int(round(1.0 / (fps * model.opt.timestep)))
    camera = scene_info(task).default_camera
    renderer = SceneRenderer(model, width, height, "fast") if render else None
    try:
        frames, start, cpu = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - start < seconds:
            for _ in range(steps):
                mujoco.mj_step(model, data)
            if renderer is not None:
                renderer.rgb(data, camera)
            frames += 1
        return frames / fps / (time.perf_counter() - start), frames / fps / (time.process_time() - cpu)
    finally:
        if renderer is not None:
            renderer.close()


def loop_realtime_factor(task: str, model_dir: Path, episodes: int, width: int, height: int, render: bool,
                         workers: int) -> tuple[float, float, float]:
    """(real-time factor of all workers together, per CPU s of this process, pc_success) of ``episodes``
    oracle rollouts."""
    with tempfile.TemporaryDirectory() as out:
        began, cpu = time.perf_counter(), time.process_time()
        info = rollout(task, model_dir, episodes, out, workers=workers, width=width, height=height, render=render,
                       progress=False)
        elapsed, cpu = time.perf_counter() - began, time.process_time() - cpu
    simulated = sum(e["duration_s"] for e in info["per_episode"])
    return simulated / elapsed, simulated / cpu, info["aggregated"]["pc_success"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=sorted(runtimes()))
    parser.add_argument("--model", type=Path, required=True, help="a model trained for the task")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--no-render", dest="render", action="store_false")
    args = parser.parse_args()
    try:
        make_policy(args.model)  # a bad --model fails here, in one line, before any timing
    except ModelError as error:
        raise SystemExit(f"loop_rate: {error}") from None
    runtime = get_runtime(args.task)
    width = args.width or runtime.rollout_size[0]
    height = args.height or runtime.rollout_size[1]
    # The raw rate is measured before and after the rollouts and averaged (the machine's load drifts).
    raw_before, cpu_before = raw_realtime_factor(args.task, width, height, args.render)
    loop, loop_cpu, pc_success = loop_realtime_factor(args.task, args.model, args.episodes, width, height,
                                                      args.render, args.workers)
    raw_after, cpu_after = raw_realtime_factor(args.task, width, height, args.render)
    raw, raw_cpu = (raw_before + raw_after) / 2, (cpu_before + cpu_after) / 2
    look = f"{width}x{height} at {runtime.perception_fps} fps" if args.render else "no rendering"
    print(f"{args.task} ({look}, {args.episodes} episodes, {args.workers} worker(s), pc_success {pc_success:.0f}):")
    print(f"  closed loop:           {loop:6.2f} simulated s per wall s (all workers together)")
    raw_name = "raw physics + render:" if args.render else "raw physics:"
    print(f"  {raw_name:<22} {raw:6.2f} simulated s per wall s (one process)")
    print(f"  the loop keeps {100 * loop / raw / args.workers:.0f}% of the raw rate per worker")
    if args.workers == 1:  # everything ran in this process: its CPU time is the load-proof measure
        print(f"  per CPU second of this process: {loop_cpu:.2f} simulated s against {raw_cpu:.2f} raw: "
              f"cpu ratio {loop_cpu / raw_cpu:.2f}")


if __name__ == "__main__":
    main()
