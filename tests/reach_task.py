"""A tiny third task for the seams' test: a one-arm reach with two sub-tasks, defined outside the packages.

Everything a task needs lives in this one file, registered at run time: the MJCF, the scene
builder, a demonstrator that films each episode, the task definition for ``sim.tasks``, and the
execution side (a session the closed loop drives, a runtime for ``execution.tasks``). It is the
"Adding a task" list of the README, made small.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from formats.atomic import write_json_atomic
from formats.dataset import DatasetHeader, Segment
from parallel.executors import Executor
from learning.perception.window import PerceptionWindow
from learning.policies.pretrained import Policy
from execution.observers import GroundTruth, TruthEvent
from execution.runtime import EpisodeHook, FrameWindows, ObserverSpec, episode_record, run_episode
from execution.tasks.base import TaskRuntime
from sim.generation import generate
from sim.tasks import TaskDefinition

NAME = "reach"
SUBTASKS = ("reach_left", "reach_right")
TARGETS = {"reach_left": 1.3, "reach_right": -1.3}  # shoulder angles (rad) that put the tip on each target
FPS = 10
REACH_XML = """
<mujoco model="reach">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <visual><global offwidth="128" offheight="128"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="1 1 0.1" rgba="0.8 0.8 0.8 1"/>
    <camera name="top" pos="0 0 1.2"/>
    <site name="left" pos="0.0802 0.2891 0.1" size="0.03" rgba="1 0 0 1"/>
    <site name="right" pos="0.0802 -0.2891 0.1" size="0.03" rgba="0 0 1 1"/>
    <body name="link" pos="0 0 0.1">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-2 2" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.2" rgba="0.2 0.2 0.2 1"/>
      <site name="tip" pos="0.3 0 0"/>
    </body>
  </worldbody>
  <actuator><position name="shoulder" joint="shoulder" kp="2" ctrlrange="-2 2"/></actuator>
  <keyframe><key name="home" qpos="0" ctrl="0"/></keyframe>
</mujoco>
"""


def build_reach_spec(rng: np.random.Generator | None = None) -> mujoco.MjSpec:
    """The reach scene (no randomisation: the arm and its targets are fixed)."""
    return mujoco.MjSpec.from_string(REACH_XML)


class ReachWorld:
    """The arm over time: a skill drives the shoulder to its target and ends once the tip is there."""

    def __init__(self) -> None:
        self.model = build_reach_spec().compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        mujoco.mj_forward(self.model, self.data)
        self.running: str | None = None
        self.since = 0.0
        self.done: list[tuple[str, float, float]] = []

    @property
    def t(self) -> float:
        return float(self.data.time)

    def start(self, label: str) -> None:
        self.running, self.since = label, self.t
        self.data.ctrl[0] = TARGETS[label]

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        if self.running is not None:
            reached = abs(self.data.qpos[0] - TARGETS[self.running]) < 0.03 and abs(self.data.qvel[0]) < 0.2
            if reached:
                self.done.append((self.running, self.since, self.t))
                self.running = None

    def run_until(self, t: float) -> None:
        while self.t < t - 1e-9:
            self.step()


@dataclass(frozen=True)
class ReachEpisode:
    """Films one demonstration: a pause, then each sub-task in order with a pause after it."""

    width: int
    height: int
    fps: int

    def __call__(self, index: int, seed_seq: np.random.SeedSequence, folder: Path) -> dict[str, Any]:
        from sim.rendering import SceneRenderer
        from sim.video import VideoWriter

        rng = np.random.default_rng(seed_seq)
        world = ReachWorld()
        renderer = SceneRenderer(world.model, self.width, self.height, "fast")
        frames = 0
        with VideoWriter(folder / "video.mp4", self.fps, self.width, self.height) as video:
            def film_until(t: float) -> None:
                nonlocal frames
                while frames / self.fps <= t + 1e-9:
                    world.run_until(frames / self.fps)
                    video.write(renderer.rgb(world.data, "top"))
                    frames += 1
            film_until(float(rng.uniform(0.3, 0.8)))
            for label in SUBTASKS:
                world.start(label)
                while world.running is not None:
                    film_until(world.t + 1.0 / self.fps)
                film_until(world.t + float(rng.uniform(0.3, 0.8)))
        renderer.close()
        segments = [Segment.from_times(label, "robot", start, end, self.fps) for label, start, end in world.done]
        write_json_atomic(folder / "segments.json", [s.to_json() for s in segments])
        return {"seed": int(seed_seq.generate_state(1)[0]), "success": len(segments) == len(SUBTASKS),
                "duration_s": round(world.t, 6), "frames": frames, "video": "video.mp4"}


def generate_reach(out: str | Path, episodes: int, seed: int = 0, executor: Executor | None = None, fps: int = FPS,
                   width: int = 64, height: int = 64, preset: str = "fast", progress: bool = True) -> list[dict]:
    header = DatasetHeader(task=NAME, labels=SUBTASKS, actors={s: "robot" for s in SUBTASKS}, fps=fps,
                           width=width, height=height, cameras=("top",), render_preset=preset, seed=seed,
                           episodes=episodes)  # each target once, one at a time
    return generate(header, out, ReachEpisode(width, height, fps), progress=progress, executor=executor)


TASK = TaskDefinition(name=NAME, description="a one-arm reach to two targets", labels=SUBTASKS,
                      actors={s: "robot" for s in SUBTASKS}, scene_builder="reach_task:build_reach_spec",
                      cameras=("top",), default_camera="top", generator="reach_task:generate_reach",
                      fps=FPS, size=(64, 64))


class ReachSession:
    """One reach episode as the closed loop sees it."""

    def __init__(self, window_frames: int, stride_frames: int, width: int, height: int, render: bool,
                 max_duration_s: float = 20.0):
        from sim.rendering import SceneRenderer

        self.fps = FPS
        self.world = ReachWorld()
        self.windows = FrameWindows(FPS, window_frames, stride_frames)
        self.renderer = SceneRenderer(self.world.model, width, height, "fast") if render else None
        self.frame_sinks: list[Callable[[float, np.ndarray | None], None]] = []
        self.last_frame: np.ndarray | None = None
        self.labelled_human_kinds: frozenset[str] = frozenset()
        self.max_duration_s = max_duration_s
        self._reported = 0

    @property
    def ended_at(self) -> float | None:
        return self.world.done[-1][2] if len(self.world.done) == len(SUBTASKS) else None

    @property
    def timed_out(self) -> bool:
        return self.ended_at is None and self.world.t >= self.max_duration_s

    @property
    def done(self) -> bool:
        return self.timed_out or self.ended_at is not None

    @property
    def robot_busy(self) -> bool:
        return self.world.running is not None

    def next_window(self) -> PerceptionWindow:
        while True:
            t = self.windows.next_frame_time()
            self.world.run_until(t)
            frame = self.renderer.rgb(self.world.data, "top") if self.renderer is not None else None
            for sink in self.frame_sinks:
                sink(t, frame)
            self.last_frame = frame
            self.windows.add(frame)
            if self.windows.window_ends_before_next_frame():
                break
        self.world.run_until(self.windows.next_frame_time())
        return self.windows.window()

    def truth(self) -> GroundTruth:
        events = [TruthEvent("robot", label, start, end) for label, start, end in self.world.done]
        if self.world.running is not None:
            events.append(TruthEvent("robot", self.world.running, self.world.since, self.world.t))
        return GroundTruth(self.world.t, tuple(events))

    def pop_ended_actions(self) -> list[float]:
        ended = [end for _, _, end in self.world.done[self._reported:]]
        self._reported = len(self.world.done)
        return ended

    def start_action(self, label: str) -> None:
        self.world.start(label)

    def outcome(self) -> str:
        reached = [label for label, _, _ in self.world.done]
        return "" if sorted(reached) == sorted(SUBTASKS) else f"reached {reached or 'nothing'}"

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


class ReachRuntime(TaskRuntime):
    name = NAME
    perception_fps = FPS
    rollout_help = "reach both targets"

    def run_episode(self, policy: Policy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int, height: int, preset: str, render: bool,
                    hooks: Sequence[EpisodeHook] = ()) -> dict[str, Any]:
        spec = policy.windows
        session = ReachSession(spec.window_frames, spec.stride_frames, width, height, render)
        trace, failure = run_episode(session, policy, observer, np.random.default_rng(seed_seq), hooks)
        return episode_record(index, seed_seq, failure, trace, session.world.t,
                              {"actions": [label for label, _, _ in session.world.done], "failure": failure or None})


RUNTIME = ReachRuntime()
