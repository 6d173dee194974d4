"""The contract of a task's execution side: what the CLI, rollouts, recorders and environments call."""

from __future__ import annotations

import argparse
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learning.policies.pretrained import Policy
from execution.runtime import EpisodeHook, ObserverSpec


def generate_summary(out: Path, metas: list[dict[str, Any]]) -> tuple[str, int]:
    """How many demonstrations succeeded, and exit status 1 when some failed."""
    failed = [i for i, m in enumerate(metas) if not m.get("success", True)]
    line = f"{out}: {len(metas)} demonstrations, {len(metas) - len(failed)} successful" + \
        (f"; failed: {failed}" if failed else "")
    return line, 0 if not failed else 1


class TaskRuntime(ABC):
    """A task in the closed loop (see :mod:`execution.tasks`).

    Subclasses set the class attributes and implement :meth:`run_episode`; the other methods have
    defaults that a task overrides where it has more to say (a Table I, a 3D view, an environment).
    """

    name: str  # the task's name in sim.tasks
    perception_fps: float  # the rate the loop films at
    rollout_size: tuple[int, int] = (64, 64)  # default camera size of rollouts
    rollout_help: str = ""
    rollout_description: str = ""

    # -- tlfd generate ---------------------------------------------------------------------------
    def add_generate_arguments(self, parser: argparse.ArgumentParser) -> None:
        """The task's own options of ``tlfd generate TASK`` (besides --episodes, --out, --seed, ...)."""

    def generate_options(self, args: argparse.Namespace) -> dict[str, Any]:
        """Keyword arguments of the task's generator from its own options."""
        return {}

    def default_generate_options(self, episodes: int) -> dict[str, Any]:
        """The task's own generator options for ``episodes`` demonstrations when a user gives none
        (benchmarks, quick runs)."""
        return {}

    def generate_summary(self, out: Path, metas: list[dict[str, Any]]) -> tuple[str, int]:
        """The line ``tlfd generate`` prints and its exit status (non-zero when demonstrations failed)."""
        return generate_summary(out, metas)

    # -- tlfd rollout ----------------------------------------------------------------------------
    @abstractmethod
    def run_episode(self, policy: Policy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int, height: int, preset: str, render: bool,
                    hooks: Sequence[EpisodeHook] = (), time_limit_s: float | None = None) -> dict[str, Any]:
        """One rollout under ``policy``; ``time_limit_s`` replaces the task's own time limit (a task
        that keeps its own may leave the parameter out: ``--time-limit`` is then refused). Returns its
        ``per_episode`` record (see :func:`execution.runtime.episode_record`)."""

    def recorder(self, path: Path, recording_id: str, index: int) -> EpisodeHook:
        """The hook that logs one rollout episode to a rerun part file."""
        from execution.blueprints import RolloutRecorder
        from sim.tasks import get_task

        return RolloutRecorder(path, recording_id, index, get_task(self.name).default_camera)

    def extra_views(self, root: str) -> list[Any]:
        """Rerun views a rollout tab adds under the camera (``root``: the episode's entity path)."""
        return []

    def episode_title(self, record: dict[str, Any]) -> str:
        """A rollout tab's title."""
        return f"{record['episode_ix']} {'✓' if record['success'] else '✗'}"

    def summarise(self, per_episode: list[dict[str, Any]]) -> dict[str, Any]:
        """The task's own keys of eval_info.json (the greeting's Table I)."""
        return {}

    def report(self, info: dict[str, Any], report: Callable[[str], None]) -> None:
        """Print the task's own results after a rollout."""

    # -- environments ----------------------------------------------------------------------------
    env_id: str | None = None  # the gymnasium id, registered by ``import execution.envs``
    env_entry_point: str | None = None
    env_max_episode_steps: int | None = None

    # -- tlfd demo -------------------------------------------------------------------------------
    def demo(self, out: Path, seed: int, workers: int, rollouts: int,
             report: Callable[[str], None]) -> dict[str, Any]:
        """The task's part of ``tlfd demo``: generate, train, evaluate, roll out; returns its figures."""
        return {}
