"""Gymnasium environments over the rollouts' simulation, one per task: ``Greeting-v0``, ``TeaMaking-v0``.

A step is one perception window, as in the closed loop: the action (``wait``, or a high-level robot
action: an intervention action or a sub-task) starts now if the robot is idle (``info["action_ignored"]``
says when it was busy), then the world is simulated and filmed to the end of the next window. The
observation is that window: ``frames`` (the last ``window_frames`` camera frames), ``audio`` (the
greeting's microphone over them) and ``time``. ``info["is_success"]`` says, on every step and
reset, whether the episode has ended successfully (the protocol followed; the tea made in an
allowed order); the reward is 1 on that step. ``import execution.envs`` registers every task's id.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

WAIT = "wait"


class PerceptionEnv(gym.Env, ABC):
    """What both environments share: windows as observations, actions started between windows."""

    metadata = {"render_modes": ["rgb_array"]}
    actions: tuple[str, ...] = ()
    max_duration_s = 0.0

    def __init__(self, render_mode: str | None, width: int, height: int, fps: int, window_frames: int,
                 stride_frames: int, audio_samples: int | None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": fps}
        self.width, self.height = width, height
        self.window_frames, self.stride_frames = window_frames, stride_frames
        self.action_space = spaces.Discrete(len(self.actions))
        observation = {
            "frames": spaces.Box(0, 255, (window_frames, height, width, 3), np.uint8),
            "time": spaces.Box(0.0, self.max_duration_s + 60.0, (1,), np.float32),
        }
        if audio_samples is not None:
            observation["audio"] = spaces.Box(-1.0, 1.0, (audio_samples,), np.float32)
        self.observation_space = spaces.Dict(observation)
        self.session = None

    @abstractmethod
    def _new_session(self, seed_seq: np.random.SeedSequence, options: dict[str, Any]):
        """A fresh session of the task (its randomness from ``seed_seq``)."""

    @abstractmethod
    def _success(self) -> bool:
        """Whether the session has ended successfully."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.close()
        self.session = self._new_session(np.random.SeedSequence(int(self.np_random.integers(2**63))), options or {})
        return self._observe(self.session.next_window()), self._info(False)

    def step(self, action):
        if self.session is None:
            raise RuntimeError("call reset() before step()")
        label = self.actions[int(action)]
        session = self.session
        ignored = label != WAIT and (session.robot_busy or session.ended_at is not None or self._stopped())
        if label != WAIT and not ignored:
            session.start_action(label)
        window = session.next_window()
        session.pop_ended_actions()
        terminated = session.ended_at is not None or self._stopped()
        success = terminated and self._success()
        truncated = not terminated and session.timed_out
        return self._observe(window), float(success), terminated, truncated, self._info(success, ignored)

    def _stopped(self) -> bool:
        """Whether the episode stopped before its end (a failed skill)."""
        return False

    def _observe(self, window) -> dict[str, np.ndarray]:
        observation = {"frames": window.frames.copy(), "time": np.array([window.end_s], np.float32)}
        if "audio" in self.observation_space.spaces:
            observation["audio"] = np.clip(window.audio, -1.0, 1.0).astype(np.float32)
        return observation

    def _info(self, success: bool, ignored: bool = False) -> dict[str, Any]:
        return {"is_success": bool(success), "action_ignored": ignored, "t": float(self.session.world.t)}

    def render(self):
        if self.render_mode == "rgb_array" and self.session is not None:
            return self.session.last_frame.copy()
        return None

    def close(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None


