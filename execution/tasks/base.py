"""The contract of a task's execution side: what the CLI, rollouts, recorders and environments call."""

from __future__ import annotations

import argparse
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learning.policies.pretrained import PretrainedPolicy
from execution.runtime import EpisodeHook, ObserverSpec


def generate_summary(out: Path, metas: list[dict[str, Any]]) -> tuple[str, int]:
    """The line ``tlfd generate`` prints and its exit status: 0 when the dataset asked for was written
    (failed demonstrations included: the line counts them), 1 when ``--successful N`` was asked and
    fewer than N succeeded before the run gave up (``dataset.json`` says what was asked)."""
    from formats.jsonfile import read_json_object

    failed = [i for i, m in enumerate(metas) if not m.get("success", True)]
    succeeded = len(metas) - len(failed)
    line = f"{out}: {len(metas)} demonstrations, {succeeded} successful"
    if failed:
        shown = ", ".join(map(str, failed[:10])) + (", ..." if len(failed) > 10 else "")
        line += f", {len(failed)} failed (episode{'s' if len(failed) > 1 else ''} {shown})"
    asked = read_json_object(Path(out) / "dataset.json").get("successful")
    if isinstance(asked, int) and succeeded < asked:
        return line + f"; fewer than the {asked} successful asked: gave up after {len(metas)} demonstrations", 1
    return line, 0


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
    default_time_limit_s: float = 60.0  # simulated seconds before an unfinished episode ends
    # The faults a rollout can inject, by run_episode keyword: {name: what it does} (a probability each;
    # ``tlfd rollout TASK`` offers each as --NAME).
    rollout_faults: dict[str, str] = {}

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
        """The line ``tlfd generate`` prints and its exit status (see :func:`generate_summary`)."""
        return generate_summary(out, metas)

    # -- tlfd rollout ----------------------------------------------------------------------------
    def add_rollout_arguments(self, parser: argparse.ArgumentParser) -> None:
        """The task's own options of ``tlfd rollout TASK`` that check the model before any episode."""

    def check_rollout(self, args: argparse.Namespace) -> None:
        """Refuse (a UserError) a rollout that the task's own options say the model cannot do."""

    @abstractmethod
    def run_episode(self, policy: PretrainedPolicy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int, height: int, preset: str, render: bool,
                    hooks: Sequence[EpisodeHook] = (), time_limit_s: float | None = None) -> dict[str, Any]:
        """One rollout under ``policy``; ``time_limit_s`` replaces :attr:`default_time_limit_s`, and each
        of :attr:`rollout_faults` comes as a keyword; so does ``perturbation`` (a
        :class:`sim.perturb.Perturbation`) when ``tlfd rollout --perturb`` turns axes on, for a task
        that declares them. Returns its ``per_episode`` record (see
        :func:`execution.runtime.episode_record`)."""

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
    def demo(self, out: Path, seed: int, workers: int, rollouts: int, report: Callable[[str], None],
             sees: bool = True) -> dict[str, Any]:
        """The task's part of ``tlfd demo``: generate, train, evaluate, roll out; returns its figures.
        ``sees``: the policy perceives from the rendered camera (with the oracle beside it as the
        yardstick); otherwise the quick path, the oracle only."""
        return {}
