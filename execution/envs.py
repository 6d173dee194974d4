"""Gymnasium environments over the rollouts' simulation: ``Greeting-v0`` and ``TeaMaking-v0``.

A step is one perception window, as in the closed loop: the action (``wait``, or a high-level robot
action: an intervention action or a sub-task) starts now if the robot is idle (``info["action_ignored"]``
says when it was busy), then the world is simulated and filmed to the end of the next window. The
observation is that window: ``frames`` (the last ``window_frames`` camera frames), ``audio`` (the
greeting's microphone over them) and ``time``. ``info["is_success"]`` says, on every step and
reset, whether the episode has ended successfully (the protocol followed; the tea made in an
allowed order); the reward is 1 on that step. ``import execution.envs`` registers both ids.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from learning.configuration_itbn import ItbnConfig
from sim.tasks.greeting import ROBOT_ACTIONS
from sim.tasks.tea_task import SUBTASKS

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


class GreetingEnv(PerceptionEnv):
    """The greeting intervention with a new simulated participant each episode.

    ``reset(options={"response": ("gaze", "speech")})`` picks the participant's Table I row;
    otherwise it is drawn. ``info["actions"]`` lists the robot's actions so far.
    """

    actions = (WAIT,) + ROBOT_ACTIONS
    max_duration_s = 45.0

    def __init__(self, render_mode: str | None = None, width: int = 64, height: int = 48, max_prompts: int = 1,
                 config: ItbnConfig | None = None, preset: str = "fast"):
        from execution.greeting_loop import PERCEPTION_FPS
        from sim.tasks.greeting_audio import SAMPLE_RATE

        config = config or ItbnConfig()
        self.max_prompts, self.preset = max_prompts, preset
        super().__init__(render_mode, width, height, PERCEPTION_FPS, config.window_frames, config.stride_frames,
                         int(round(config.window_frames / PERCEPTION_FPS * SAMPLE_RATE)))

    def _new_session(self, seed_seq: np.random.SeedSequence, options: dict[str, Any]):
        from execution.greeting_loop import TABLE_I_RESPONSES, GreetingScenario, GreetingSession

        identity, behaviour, layout = (np.random.default_rng(s) for s in seed_seq.spawn(3))
        if "response" in options:
            response = tuple(options["response"])
            if response not in TABLE_I_RESPONSES:
                raise ValueError(f"options['response'] must be one of {TABLE_I_RESPONSES}, got {response}")
            row = TABLE_I_RESPONSES.index(response)
        else:
            row = int(identity.integers(len(TABLE_I_RESPONSES)))
        scenario = GreetingScenario.draw(row, identity, self.max_prompts)
        return GreetingSession(scenario, behaviour, layout, self.window_frames, self.stride_frames, self.width,
                               self.height, self.preset, True, self.max_duration_s)

    def _success(self) -> bool:
        return not self.session.outcome()

    def _info(self, success: bool, ignored: bool = False) -> dict[str, Any]:
        actions = [a.label for a in self.session.world.actions]
        return {**super()._info(success, ignored), "actions": actions}


class TeaMakingEnv(PerceptionEnv):
    """Tea making from a random placement of the objects; an action starts a sub-task's skill.

    ``info["task_state"]`` is the simulator's task state; a failed skill ends the episode.
    """

    actions = (WAIT,) + SUBTASKS
    max_duration_s = 300.0

    def __init__(self, render_mode: str | None = None, width: int = 64, height: int = 64,
                 config: ItbnConfig | None = None, preset: str = "fast"):
        from execution.tea_loop import PERCEPTION_FPS

        config = config or ItbnConfig()
        self.preset = preset
        super().__init__(render_mode, width, height, PERCEPTION_FPS, config.window_frames, config.stride_frames, None)

    def _new_session(self, seed_seq: np.random.SeedSequence, options: dict[str, Any]):
        from execution.tea_loop import TeaSession

        layout, world = (np.random.default_rng(s) for s in seed_seq.spawn(2))
        return TeaSession(layout, world, self.window_frames, self.stride_frames, self.width, self.height,
                          self.preset, True, self.max_duration_s)

    def _stopped(self) -> bool:
        return self.session.failed_skill is not None

    def _success(self) -> bool:
        return not self.session.outcome()

    def _info(self, success: bool, ignored: bool = False) -> dict[str, Any]:
        return {**super()._info(success, ignored), "task_state": self.session.world.task_state(),
                "actions": [r.label for r in self.session.results]}


def register_envs() -> None:
    """Register ``Greeting-v0`` and ``TeaMaking-v0`` with gymnasium (once)."""
    for env_id, entry_point, steps in (
        # A step is a window of 7 frames: 100 windows cover the greeting's 45 s, 450 the tea's 300 s.
        ("Greeting-v0", "execution.envs:GreetingEnv", 100),
        ("TeaMaking-v0", "execution.envs:TeaMakingEnv", 450),
    ):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


register_envs()
