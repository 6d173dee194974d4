"""The task registry: each task is a package here that defines ``TASK``, a :class:`TaskDefinition`.

As dm_control's suite finds its domains by their ``SUITE`` attribute, :func:`tasks` imports every
sub-package of ``sim.tasks`` and collects its ``TASK``; a task defined elsewhere (a test's, a
user's) joins with :func:`register_task`. A task package holds its scene composition, task
definition, world, demonstrators and dataset generator; its MJCF lives under ``sim/assets/``.
Nothing outside a task's own modules branches on its name.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from formats.errors import UserError


@dataclass(frozen=True)
class TaskDefinition:
    """What the simulator knows of a task: its labels and actors, its scene, its generator.

    ``scene_builder`` and ``generator`` are ``"module:function"`` paths, imported on first use so
    that listing tasks does not load MuJoCo models. ``generator(out, episodes, seed=, executor=,
    fps=, width=, height=, preset=, progress=, **options)`` writes (or completes) a dataset, its
    episodes run on ``executor`` (a ``parallel.executors.Executor``), and returns every episode's
    meta record.
    """

    name: str
    description: str
    labels: tuple[str, ...]
    actors: dict[str, str]
    scene_builder: str  # (rng | None) -> mujoco.MjSpec
    cameras: tuple[str, ...]
    default_camera: str
    generator: str
    fps: int  # the demonstration camera's rate
    size: tuple[int, int]  # the demonstration camera's default width and height
    perturbations: str = ""  # "module:NAME" of the task's tuple of sim.perturb.Axis; "": it declares none

    def build_spec(self, rng: Any = None) -> Any:
        """The task's scene as an ``mujoco.MjSpec`` (randomised by ``rng``, nominal without)."""
        return _resolve(self.scene_builder)(rng)

    def generate(self, out: Any, episodes: int, **options: Any) -> list[dict[str, Any]]:
        """Write (or complete) a dataset of ``episodes`` demonstrations at ``out``."""
        return _resolve(self.generator)(out, episodes, **options)


def _resolve(target: str) -> Callable[..., Any]:
    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


_REGISTRY: dict[str, TaskDefinition] = {}
_DISCOVERED = False


def register_task(task: TaskDefinition) -> TaskDefinition:
    """Add ``task`` to the registry (replacing a task of the same name); returns it."""
    _REGISTRY[task.name] = task
    return task


def unregister_task(name: str) -> None:
    """Remove a task registered with :func:`register_task` (a test's, when the test ends)."""
    _REGISTRY.pop(name, None)


def tasks() -> dict[str, TaskDefinition]:
    """Every registered task by name: the packages of ``sim.tasks``, then the ones registered."""
    global _DISCOVERED
    if not _DISCOVERED:
        for module in pkgutil.iter_modules(__path__):
            if module.ispkg:
                definition = getattr(importlib.import_module(f"{__name__}.{module.name}"), "TASK", None)
                if isinstance(definition, TaskDefinition):
                    _REGISTRY.setdefault(definition.name, definition)
        _DISCOVERED = True
    return dict(_REGISTRY)


def get_task(name: str) -> TaskDefinition:
    """The registered task ``name``, or a UserError naming the known ones."""
    known = tasks()
    if name not in known:
        raise UserError(f"unknown task {name!r}; expected one of {', '.join(sorted(known))}")
    return known[name]
