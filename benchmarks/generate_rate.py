"""Dataset generation rate next to the raw physics + render rate of the same scene.

The raw limit is what the bare simulator does for one frame of a dataset: step the physics
through one frame period (1/fps s) and render one image at the same size and preset, in a
tight loop with nothing else. The ratio says how much of that budget generation keeps
(the rest is gestures, behaviour, audio, encoding and writing files).

    python benchmarks/generate_rate.py greeting [--episodes 4] [--width 640] [--height 480] [--workers 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from sim.rendering import SceneRenderer
from sim.scenes import load_scene, scene_info
from execution.tasks import runtimes
from sim.tasks import get_task, tasks


def raw_frame_rate(scene_name: str, fps: int, width: int, height: int, seconds: float = 3.0) -> tuple[float, float]:
    """(frames per wall s, frames per CPU s of this process)."""
    scene = load_scene(scene_name)
    model, data = scene.model, scene.data
    data.ctrl[:] = model.key("home").ctrl
    steps = int(round(1.0 / (fps * model.opt.timestep)))
    camera = scene_info(scene_name).default_camera
    with SceneRenderer(model, width, height, "fast") as renderer:
        frames, start, cpu = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - start < seconds:
            for _ in range(steps):
                mujoco.mj_step(model, data)
            renderer.rgb(data, camera)
            frames += 1
        return frames / (time.perf_counter() - start), frames / (time.process_time() - cpu)


def generation_rate(task: str, episodes: int, fps: int, width: int, height: int, workers: int):
    with tempfile.TemporaryDirectory() as out:
        start, cpu = time.perf_counter(), time.process_time()
        runtime = runtimes().get(task)
        options = runtime.default_generate_options(episodes) if runtime is not None else {}
        metas = get_task(task).generate(out, episodes, fps=fps, width=width, height=height, workers=workers,
                                        progress=False, **options)
        elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    frames = sum(m["frames"] for m in metas)
    simulated = sum(m["duration_s"] for m in metas)
    errors = [m["tracking_error_m"] for m in metas if m.get("tracking_error_m", {}).get("mean") is not None]
    if errors:  # a task that tracks targets (tea's mink tracker): its accuracy, beside its speed
        means = ", ".join(f"{e['mean'] * 1e3:.1f}" for e in errors)
        maxima = ", ".join(f"{e['max'] * 1e3:.1f}" for e in errors)
        print(f"  tracking error per episode: mean {means} mm, max {maxima} mm; "
              f"successful {sum(m['success'] for m in metas)}/{len(metas)}")
    return episodes / elapsed * 60, frames / elapsed, simulated / elapsed, frames / cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", choices=sorted(tasks()))
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--fps", type=int, default=None)
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    task = get_task(args.task)
    fps = args.fps or task.fps
    width = args.width or task.size[0]
    height = args.height or task.size[1]
    # The raw limit is measured before and after the generation and averaged: on a machine that
    # others load too, a limit measured at one moment alone can be far from the run's conditions.
    (raw_before, cpu_before) = raw_frame_rate(args.task, fps, width, height)
    per_minute, frames_per_s, realtime, frames_per_cpu_s = generation_rate(args.task, args.episodes, fps, width,
                                                                            height, args.workers)
    (raw_after, cpu_after) = raw_frame_rate(args.task, fps, width, height)
    raw, raw_cpu = (raw_before + raw_after) / 2, (cpu_before + cpu_after) / 2
    print(f"{args.task}: {args.episodes} episodes at {width}x{height}, {fps} fps, {args.workers} worker(s)")
    print(f"  generation: {per_minute:.1f} episodes/min, {frames_per_s:.1f} frames/s, "
          f"{realtime:.2f} simulated s per wall s")
    print(f"  raw physics+render limit (one process): {raw:.1f} frames/s (before {raw_before:.1f}, after {raw_after:.1f})")
    print(f"  ratio: {frames_per_s / raw:.2f}")
    if args.workers == 1:  # everything ran in this process: its CPU time is the load-proof measure
        print(f"  per CPU second of this process: {frames_per_cpu_s:.1f} frames against {raw_cpu:.1f} raw: "
              f"cpu ratio {frames_per_cpu_s / raw_cpu:.2f}")


if __name__ == "__main__":
    main()
