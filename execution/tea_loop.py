"""Tea rollouts: the policy learned from the tea demonstrations makes tea from a random placement.

The ITBN learned from the demonstrations' sub-task intervals chooses the next sub-task from those
done (their intervals, as the executor reported them); the executor performs it with the
demonstrations' own :class:`~sim.tasks.tea_world.TeaWorld` skills (keyframe trajectories tracked by
mink) at the keyframes' speed, while the loop goes on filming at 10 fps and observing.

A rollout succeeds when the task state read from the simulator shows every sub-task's effect
reached, in an order the task allows (:func:`sim.tasks.tea_task.is_allowed`); a skill that fails
ends the rollout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from learning.itbn_policy import ItbnPolicy
from execution.observers import Window
from execution.runtime import EpisodeHook, FrameWindows, episode_record, run_episode
from sim.rendering import SceneRenderer
from sim.tasks.tea_dataset import CAMERA
from sim.tasks.tea_task import allowed_orders, is_allowed
from sim.tasks.tea_world import SkillResult, SkillStyle, TeaWorld

PERCEPTION_FPS = 10  # the tea demonstrations' camera rate (the MSS paper's 10 fps)
# Every allowed order ends with these: the task is over once one of them has been performed.
TERMINAL_SUBTASKS = frozenset(order[-1] for order in allowed_orders())


class TeaSession:
    """One tea episode as the closed loop sees it: the world filmed in windows, the skill executor."""

    def __init__(self, layout_rng: np.random.Generator, rng: np.random.Generator, window_frames: int,
                 stride_frames: int, width: int = 64, height: int = 64, preset: str = "fast", render: bool = True,
                 max_duration_s: float = 300.0, tail_s: float = 0.5, camera: str = CAMERA):
        self.fps = PERCEPTION_FPS
        self.world = TeaWorld(layout_rng, rng)
        self.initial_object_poses = self.world.object_poses()
        self.renderer = SceneRenderer(self.world.model, width, height, preset) if render else None
        self.camera = camera
        self.windows = FrameWindows(PERCEPTION_FPS, window_frames, stride_frames)
        self.max_duration_s, self.tail_s = max_duration_s, tail_s
        self.frame_sinks: list[Callable[[float, np.ndarray | None], None]] = []
        self.last_frame: np.ndarray | None = None
        self.results: list[SkillResult] = []
        self._running: str | None = None
        self._running_since = 0.0
        self._ended: list[float] = []

    # -- the loop's side -------------------------------------------------------------------------
    @property
    def failed_skill(self) -> SkillResult | None:
        """The skill that failed (the episode stops there), if one did."""
        return next((r for r in self.results if not r.success), None)

    @property
    def timed_out(self) -> bool:
        return self.ended_at is None and self.world.t >= self.max_duration_s

    @property
    def ended_at(self) -> float | None:
        last = self.results[-1] if self.results else None
        return last.end_s if last is not None and last.label in TERMINAL_SUBTASKS else None

    @property
    def done(self) -> bool:
        ended = self.ended_at
        return self.failed_skill is not None or self.timed_out or (ended is not None and self.world.t >= ended + self.tail_s - 1e-9)

    @property
    def robot_busy(self) -> bool:
        return self._running is not None

    def next_window(self) -> Window:
        windows = self.windows
        while True:
            t = windows.next_frame_time()
            self._run_until(t)
            frame = self.renderer.rgb(self.world.data, self.camera) if self.renderer is not None else None
            for sink in self.frame_sinks:
                sink(t, frame)
            self.last_frame = frame
            windows.add(frame)
            if windows.window_ends_before_next_frame():
                break
        self._run_until(windows.next_frame_time())
        return windows.window(truth=self.truth())

    def pop_ended_actions(self) -> list[float]:
        ended, self._ended = self._ended, []
        return ended

    def start_action(self, label: str, style: SkillStyle = SkillStyle()) -> None:
        self.world.start_skill(label, style)
        self._running, self._running_since = label, self.world.t
        self._collect()  # a failed precondition ends the skill at once

    def truth(self) -> tuple[tuple[str, float, float], ...]:
        """The robot's skills up to now (one still running ends now)."""
        events = [("robot", r.start_s, r.end_s) for r in self.results]
        if self._running is not None:
            events.append(("robot", self._running_since, self.world.t))
        return tuple(events)

    def _run_until(self, t: float) -> None:
        # Control ticks are 4 ms and frames 100 ms: every frame time is a tick (up to rounding).
        while self.world.t < t - 1e-6:
            self.world.step()
            self._collect()

    def _collect(self) -> None:
        if self._running is not None and not self.world.skill_running:
            result = self.world.skill_result()
            self.results.append(result)
            self._ended.append(result.end_s)
            self._running = None

    # -- the episode's record --------------------------------------------------------------------
    def effects_order(self) -> list[str]:
        """The sub-tasks whose effects were reached, in the order they were first reached."""
        timeline = self.world.task_timeline()
        return [label for t, label in sorted((t, label) for label, t in timeline.items() if t is not None)]

    def outcome(self) -> str:
        """Why the episode failed; empty when every effect was reached in an allowed order."""
        failed = self.failed_skill
        if failed is not None:
            return f"{failed.label} failed: {failed.reason}"
        if self.timed_out:
            return f"no {' or '.join(sorted(TERMINAL_SUBTASKS))} within {self.max_duration_s:g} s"
        state = self.world.task_state()
        missing = [label for label, done in state.items() if not done]
        if missing:
            return f"effects not reached: {', '.join(missing)}"
        order = self.effects_order()
        if not is_allowed(order):
            return f"effects reached in an order the task does not allow: {' '.join(order)}"
        return ""

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def run_tea_episode(policy: ItbnPolicy, index: int, seed_seq: np.random.SeedSequence, observer: str,
                    confusion: dict[str, dict[str, float]], width: int = 64, height: int = 64,
                    preset: str = "fast", render: bool = True, hooks: Sequence[EpisodeHook] = (),
                    max_duration_s: float = 300.0) -> dict[str, Any]:
    """One tea rollout under ``policy``; returns its ``per_episode`` record.

    ``seed_seq`` gives the placement, the world's and the observer's randomness (three streams).
    """
    layout_seq, world_seq, observer_seq = seed_seq.spawn(3)
    config = policy.config
    session = TeaSession(np.random.default_rng(layout_seq), np.random.default_rng(world_seq), config.window_frames,
                         config.stride_frames, width, height, preset, render, max_duration_s)
    trace, failure = run_episode(session, policy, observer, np.random.default_rng(observer_seq), confusion, hooks)
    world = session.world
    errors = [[r.tracking_error_mean_m, r.tracking_error_max_m] for r in session.results if r.end_s > r.start_s]
    return episode_record(index, seed_seq, failure, trace, world.t, {
        "actions": [r.label for r in session.results],
        "failure": failure or None,
        "effects_order": session.effects_order(),
        "task_state": world.task_state(),
        "effect_times_s": {k: None if v is None else round(v, 6) for k, v in world.task_timeline().items()},
        "action_times_s": [[r.label, round(r.start_s, 6), round(r.end_s, 6)] for r in session.results],
        "object_poses": session.initial_object_poses,
        "tracking_error_m": {"mean": float(np.mean([e[0] for e in errors])) if errors else None,
                             "max": float(np.max([e[1] for e in errors])) if errors else None},
    })
