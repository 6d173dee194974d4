"""Gymnasium environments over the rollouts' simulation, one per task: ``Greeting-v0``, ``TeaMaking-v0``.

``import execution.envs`` registers every task's environment id (each task's environment class,
a :class:`~execution.perception_env.PerceptionEnv`, lives in its module of :mod:`execution.tasks`).
"""

from __future__ import annotations

import gymnasium as gym

from execution.perception_env import WAIT, PerceptionEnv

__all__ = ["WAIT", "PerceptionEnv", "register_envs"]


def register_envs() -> None:
    """Register every task's environment with gymnasium (once): ``Greeting-v0``, ``TeaMaking-v0``, ..."""
    from execution.tasks import runtimes

    for runtime in runtimes().values():
        if runtime.env_id is not None and runtime.env_id not in gym.registry:
            gym.register(id=runtime.env_id, entry_point=runtime.env_entry_point,
                         max_episode_steps=runtime.env_max_episode_steps)


register_envs()
