"""dm_env environments over the rollouts' simulation, one per task: ``load("greeting")``, ``load("tea")``.

For the DeepMind side of the ecosystem (acme agents, dm_env wrappers): each is a
:class:`dm_env.Environment` around the task's gymnasium environment
(:class:`~execution.perception_env.PerceptionEnv`), so both interfaces share one step logic: a step
is one perception window, the action (``wait`` or a high-level robot action) starts between
windows, and the observation is the window's ``frames``, ``time`` and (greeting) ``audio``. The
reward is 1 on the step where the episode ends successfully. A terminated episode ends with
discount 0, one that ran out of time with discount 1 (a truncation).
"""

from __future__ import annotations

import importlib
from typing import Any

import dm_env
import numpy as np
from dm_env import specs
from gymnasium import spaces

from execution.perception_env import PerceptionEnv

__all__ = ["PerceptionEnvironment", "load"]


def _spec(name: str, space: spaces.Box) -> specs.BoundedArray:
    return specs.BoundedArray(space.shape, space.dtype, space.low, space.high, name=name)


class PerceptionEnvironment(dm_env.Environment):
    """A task's :class:`PerceptionEnv` as a ``dm_env.Environment`` (see the module docstring).

    ``seed`` seeds the first episode; the ones after it draw from the same generator, so a seed
    gives the same sequence of episodes.
    """

    def __init__(self, env: PerceptionEnv, seed: int | None = None):
        self._env = env
        self._seed = seed
        self._reset_next_step = True
        self._observation_spec = {name: _spec(name, space) for name, space in env.observation_space.spaces.items()}
        self._action_spec = specs.DiscreteArray(len(env.actions), dtype=np.int64, name="action")

    @property
    def actions(self) -> tuple[str, ...]:
        """The action labels, by index: ``wait`` first, then the task's robot actions."""
        return self._env.actions

    @property
    def gym_env(self) -> PerceptionEnv:
        """The gymnasium environment underneath (its ``session`` is the simulation)."""
        return self._env

    def reset(self) -> dm_env.TimeStep:
        observation, _ = self._env.reset(seed=self._seed)
        self._seed = None  # later episodes continue the first one's generator
        self._reset_next_step = False
        return dm_env.restart(observation)

    def step(self, action: Any) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        observation, reward, terminated, truncated, _ = self._env.step(int(action))
        if terminated:
            self._reset_next_step = True
            return dm_env.termination(reward, observation)
        if truncated:
            self._reset_next_step = True
            return dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def observation_spec(self) -> dict[str, specs.BoundedArray]:
        return self._observation_spec

    def action_spec(self) -> specs.DiscreteArray:
        return self._action_spec

    def close(self) -> None:
        self._env.close()


def load(task: str, seed: int | None = None, **kwargs: Any) -> PerceptionEnvironment:
    """The dm_env environment of ``task`` (a name of :mod:`execution.tasks`); ``kwargs`` go to the
    task's gymnasium environment (``width``, ``height``, ``render_mode``, ...)."""
    from execution.tasks import get_runtime

    runtime = get_runtime(task)
    if runtime.env_entry_point is None:
        raise ValueError(f"the {task} task has no environment")
    module, name = runtime.env_entry_point.split(":")
    return PerceptionEnvironment(getattr(importlib.import_module(module), name)(**kwargs), seed)
