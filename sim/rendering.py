"""Offscreen rendering of MuJoCo scenes: RGB, depth and segmentation from named cameras.

MuJoCo's own :class:`mujoco.Renderer` does the drawing; this module adds what every caller
needs around it: the OpenGL platform choice (EGL, then OSMesa) with a one-line error when
neither works, the two looks (``fast`` and ``full``), checks of camera names and image sizes
against the model's offscreen buffer, and segmentation read back per body.
"""

from __future__ import annotations

import ctypes.util
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

from formats.errors import UserError

PRESETS = ("fast", "full")


class RenderingUnavailable(RuntimeError):
    """Neither EGL nor OSMesa could give MuJoCo an offscreen OpenGL context."""


@dataclass(frozen=True)
class RenderPreset:
    """How a frame is drawn.

    ``fast`` turns off shadow maps, reflections and multisampling: on a software OpenGL
    renderer shadows cost many times the rest of a frame (``benchmarks/render_rate.py`` times both presets).
    It also draws spheres, capsules and cylinders with 16 slices and 8 stacks instead of the model's
    (MuJoCo's default 28 and 16). On llvmpipe a frame of these scenes costs per vertex, not per pixel
    (a tea frame took 12.0 ms at 64x64 and 11.5 at 112x112): 16x8 drew a tea frame in 6.9 ms
    instead of 10.3, a greeting frame in 2.4 instead of 5.9, and changed the images by 0.4 and 0.8
    grey levels on average (0.7% and 1.8% of pixels by more than 8), at 112x112 from each scene's
    default camera (measured 2026-12-25).
    """

    name: str
    shadows: bool
    reflections: bool
    multisample: bool
    slices: int | None = None  # curved geoms' tessellation; None keeps the model's
    stacks: int | None = None

    @staticmethod
    def named(name: str) -> "RenderPreset":
        if name == "fast":
            return RenderPreset("fast", shadows=False, reflections=False, multisample=False, slices=16, stacks=8)
        if name == "full":
            return RenderPreset("full", shadows=True, reflections=True, multisample=True)
        raise UserError(f"unknown render preset {name!r}; expected one of {', '.join(PRESETS)}")


def _install_hint() -> str:
    return (
        "install EGL (Debian/Ubuntu: apt-get install libegl1 libgl1 libopengl0) "
        "or OSMesa (apt-get install libosmesa6, then set MUJOCO_GL=osmesa)"
    )


def _check_gl_platform() -> None:
    """MuJoCo fixes its OpenGL platform when first imported; say so if that came before ``sim``."""
    from mujoco.rendering.classic import gl_context

    wanted = os.environ.get("MUJOCO_GL", "")
    chosen = getattr(gl_context, "_MUJOCO_GL", wanted)
    if wanted != chosen:
        raise RenderingUnavailable(
            f"mujoco was imported before MUJOCO_GL={wanted} was set (it chose {chosen or 'glfw'}); "
            "import sim before mujoco, or set MUJOCO_GL in the environment"
        )


def camera_names(model: mujoco.MjModel) -> list[str]:
    return [model.camera(i).name for i in range(model.ncam)]


def check_camera(model: mujoco.MjModel, camera: str) -> int:
    """Return the camera's id, or raise ValueError naming the cameras the model has."""
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        raise UserError(f"unknown camera {camera!r}; this scene has: {', '.join(camera_names(model))}")
    return cam_id


def check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    """Raise ValueError unless ``width x height`` fits the model's offscreen buffer."""
    max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if width < 1 or height < 1:
        raise UserError(f"image size must be positive, got {width}x{height}")
    if width > max_w or height > max_h:
        raise UserError(
            f"image size {width}x{height} exceeds the scene's offscreen buffer {max_w}x{max_h}"
        )


class SceneRenderer:
    """Renders one model at one image size with a chosen preset, from any of its cameras."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, preset: str = "fast"):
        _check_gl_platform()
        check_size(model, width, height)
        self.model = model
        self.width, self.height = width, height
        self.preset = RenderPreset.named(preset)
        quality = model.vis.quality
        saved = quality.offsamples, quality.numslices, quality.numstacks
        if not self.preset.multisample:
            quality.offsamples = 0
        if self.preset.slices is not None:
            quality.numslices, quality.numstacks = self.preset.slices, self.preset.stacks
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # mujoco raises several types when no GL context can be made
            backend = os.environ.get("MUJOCO_GL", "")
            raise RenderingUnavailable(
                f"offscreen rendering failed with MUJOCO_GL={backend} ({exc}); {_install_hint()}"
            ) from exc
        finally:  # the context holds the meshes it built; the model is left as the caller gave it
            quality.offsamples, quality.numslices, quality.numstacks = saved

    def _update(self, data: mujoco.MjData, camera: str) -> None:
        check_camera(self.model, camera)
        self._renderer.update_scene(data, camera=camera)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.preset.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.preset.reflections

    def rgb(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """An ``(H, W, 3)`` uint8 colour image."""
        self._update(data, camera)
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """An ``(H, W)`` float32 image of distances along the camera axis, in metres."""
        self._renderer.enable_depth_rendering()
        try:
            self._update(data, camera)
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def segmentation(self, data: mujoco.MjData, camera: str) -> np.ndarray:
        """An ``(H, W, 2)`` int32 image of (object id, object type); -1 where nothing is drawn."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update(data, camera)
            return self._renderer.render().copy()
        finally:
            self._renderer.disable_segmentation_rendering()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> "SceneRenderer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def subtree_bodies(model: mujoco.MjModel, body: str | int) -> np.ndarray:
    """Ids of a body and all its descendants."""
    root = body if isinstance(body, int) else model.body(body).id
    inside = np.zeros(model.nbody, dtype=bool)
    inside[root] = True
    for b in range(root + 1, model.nbody):  # parents always precede children in MuJoCo
        inside[b] = inside[model.body_parentid[b]]
    return np.flatnonzero(inside)


def body_pixel_count(model: mujoco.MjModel, segmentation: np.ndarray, body: str | int) -> int:
    """Pixels of a segmentation image drawn by geoms of ``body`` or its descendants."""
    ids, types = segmentation[..., 0], segmentation[..., 1]
    is_geom = (types == mujoco.mjtObj.mjOBJ_GEOM) & (ids >= 0)
    geom_body = np.full(ids.shape, -1)
    geom_body[is_geom] = model.geom_bodyid[ids[is_geom]]
    return int(np.isin(geom_body, subtree_bodies(model, body)).sum())


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an image atomically: a temporary name in the same folder, then a rename."""
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    Image.fromarray(image).save(tmp, format="PNG")
    os.replace(tmp, path)
    return path


def gl_libraries_present() -> bool:
    """Whether the system has an EGL or OSMesa library (what `make` checks before installing)."""
    return any(ctypes.util.find_library(name) for name in ("EGL", "OSMesa"))
