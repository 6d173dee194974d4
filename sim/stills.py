"""Still images of the scenes (``tlfd render``, the README's pictures, the demo)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from sim.perturb import NO_PERTURBATION_SPEC, PerturbSpec, sample
from sim.rendering import SceneRenderer, check_camera, check_size, write_png
from sim.scenes import Scene, load_scene, scene_info


def render_still(scene_name: str, out: str | Path, camera: str | None = None, width: int = 640,
                 height: int = 480, seed: int | None = None, preset: str = "full",
                 perturb: PerturbSpec = NO_PERTURBATION_SPEC) -> Path:
    """Render the scene at ``home`` from ``camera`` into a PNG at ``out``.

    ``perturb`` changes the world as it would an episode of seed ``seed`` (0 without one): its
    spec, model and frame axes; the axes that act over time (a task's own, an occluder passing)
    show in episodes, not in a still of the first instant."""
    info = scene_info(scene_name)
    camera = camera or info.default_camera
    if perturb.active:
        perturbation = sample(scene_name, perturb, np.random.SeedSequence(0 if seed is None else seed))
        spec = info.build_spec(None if seed is None else np.random.default_rng(seed))
        perturbation.edit_spec(spec)
        model = spec.compile()
        perturbation.edit_model(model)
        scene = Scene(info, spec, model, mujoco.MjData(model))
        scene.reset()
    else:
        scene = load_scene(scene_name, seed=seed)
    check_camera(scene.model, camera)
    check_size(scene.model, width, height)
    with SceneRenderer(scene.model, width, height, preset) as renderer:
        image = renderer.rgb(scene.data, camera)
        return write_png(perturbation.frame(image, 0) if perturb.active else image, out)
