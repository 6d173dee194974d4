"""Scenes by name: each registered task's scene, composed, compiled and reset to ``home``.

A scene's model files live in ``sim/assets/``; the code that composes them (with a seeded
randomisation hook) lives in its task's package under ``sim/tasks/``. ``seed=None`` gives the nominal
layout; a seed gives a randomised one, drawn from one ``numpy.random.Generator``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from formats.errors import UserError
from sim.tasks import TaskDefinition, tasks


class _Scenes(Mapping):
    """The scenes by name: one per registered task (read from the registry on every access)."""

    def __getitem__(self, name: str) -> TaskDefinition:
        found = tasks()
        if name not in found:
            raise KeyError(name)
        return found[name]

    def __iter__(self) -> Iterator[str]:
        return iter(tasks())

    def __len__(self) -> int:
        return len(tasks())


SceneInfo = TaskDefinition  # a scene is described by its task's definition
SCENES: Mapping[str, TaskDefinition] = _Scenes()


def scene_info(name: str) -> TaskDefinition:
    try:
        return SCENES[name]
    except KeyError:
        raise UserError(f"unknown scene {name!r}; expected one of {', '.join(SCENES)}") from None


@dataclass
class Scene:
    """A compiled scene and its state, reset to the ``home`` keyframe."""

    info: SceneInfo
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    data: mujoco.MjData

    def reset(self) -> None:
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        mujoco.mj_forward(self.model, self.data)


def load_scene(name: str, seed: int | None = None) -> Scene:
    """Compose, compile and reset a scene; ``seed`` randomises placement, lighting and looks."""
    info = scene_info(name)
    rng = None if seed is None else np.random.default_rng(seed)
    spec = info.build_spec(rng)
    model = spec.compile()
    scene = Scene(info, spec, model, mujoco.MjData(model))
    scene.reset()
    return scene
