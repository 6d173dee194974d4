"""Tea's own pictures for ``docs/perturb`` (:mod:`sim.perturb_pictures`): the axes a still of the
first instant cannot show."""

from __future__ import annotations

import mujoco
import numpy as np

from sim.perturb import parse_spec, sample
from sim.rendering import SceneRenderer
from sim.tasks.tea.perturbations import OCCLUDER_BODY, occluder_position
from sim.tasks.tea.world import TeaWorld


def occluder_picture(seed: int, size: tuple[int, int]) -> np.ndarray:
    """The demo camera's frame with the level-3 occluder halfway through its first pass (docs/perturb)."""
    perturbation = sample("tea", parse_spec("tea", "occluder=3"), np.random.SeedSequence(seed))
    values = perturbation.values["occluder"]
    world = TeaWorld(np.random.default_rng(seed), np.random.default_rng(seed), perturbation=perturbation)
    body = world.model.body_mocapid[world.model.body(OCCLUDER_BODY).id]
    world.data.mocap_pos[body] = occluder_position(values, values["first_s"] + 0.5 * values["duration_s"])
    mujoco.mj_forward(world.model, world.data)
    with SceneRenderer(world.model, *size, "full") as renderer:
        return renderer.rgb(world.data, "demo")


PICTURES = {"occluder": occluder_picture}
