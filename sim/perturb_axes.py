"""Axes that every task shares, built for a task's own names: lighting, camera, surfaces, sensor.

A task's ``perturbations`` module calls these with its lights, cameras and surfaces
(:mod:`sim.tasks.tea.perturbations`, :mod:`sim.tasks.greeting.perturbations`) and adds axes of its
own beside them. Level 1 follows robosuite's ``DomainRandomizationWrapper`` defaults where it has
one (camera position 1 cm, rotation 0.087 rad, fovy 5 degrees; light direction 0.35, colour 0.1).

The sensor axes are written here with OpenCV (Gaussian noise, Gaussian blur, JPEG round trip):
each frame's noise is drawn from the episode's noise seed and the frame's index, so a frame is the
same whichever process renders it. They run on every frame, so they are written for speed (the
perturbation issue's rule: generation keeps 0.9 of its frame rate): the noise is drawn by inverse
transform from 16-bit uniform draws through a table of the normal quantiles, already in whole
8-bit levels (an integer image plus noise rounds as the image plus the rounded noise), and the
channel swaps of the JPEG round trip are OpenCV's.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import mujoco
import numpy as np

from sim.perturb import Axis, Range, Values


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    return quat


def lighting(lights: tuple[str, ...], room_centre: tuple[float, float, float]) -> Axis:
    """The lights' intensity, direction and colour temperature, and extra lights (before compiling)."""

    def apply(spec: mujoco.MjSpec, values: Values) -> None:
        warm = values["temperature"]  # -1 cool (bluish) .. +1 warm (orange), a white balance's shift
        tint = np.array([1.0 + 0.25 * warm, 1.0, 1.0 - 0.25 * warm])
        for name in lights:
            light = spec.light(name)
            light.diffuse = np.clip(np.asarray(light.diffuse) * values["intensity"] * tint, 0.0, 1.0)
            direction = np.asarray(light.dir, dtype=float)
            direction[:2] += (values["direction_x"], values["direction_y"])
            light.dir = direction / np.linalg.norm(direction)
        for k in range(values["extra_lights"]):
            # Extra lamps on a ring above the scene, spread by the light's index (no shadows: the
            # renderer casts them from few lights).
            angle = 2 * np.pi * (k + 0.5 * values["direction_x"]) / max(values["extra_lights"], 1)
            centre = np.asarray(room_centre)
            extra = spec.worldbody.add_light(name=f"perturb_light_{k}", castshadow=False)
            extra.pos = centre + np.array([1.5 * np.cos(angle), 1.5 * np.sin(angle), 1.2])
            extra.dir = (centre - extra.pos) / np.linalg.norm(centre - extra.pos)
            extra.diffuse = np.clip(0.35 * values["intensity"] * tint, 0.0, 1.0)
            extra.specular = [0.1, 0.1, 0.1]

    return Axis("lighting", "vision", "spec", "the lights' intensity, direction and colour temperature; extra lights",
                {"intensity": Range(1.0, ((0.8, 1.2), (0.55, 1.45), (0.3, 1.7)), "x"),
                 "direction_x": Range(0.0, ((-0.35, 0.35), (-0.7, 0.7), (-1.0, 1.0))),
                 "direction_y": Range(0.0, ((-0.35, 0.35), (-0.7, 0.7), (-1.0, 1.0))),
                 "temperature": Range(0.0, ((-0.2, 0.2), (-0.5, 0.5), (-1.0, 1.0)), "warm+ cool-"),
                 "extra_lights": Range(0, ((0, 1), (0, 2), (1, 3)), integer=True)},
                apply)


def camera(cameras: tuple[str, ...]) -> Axis:
    """The cameras' position (sideways, up and down, and towards what they look at: never back
    into the head or wall they are mounted on), rotation about their own x and y axes, and field
    of view."""

    def apply(spec: mujoco.MjSpec, values: Values) -> None:
        for name in cameras:
            cam = spec.camera(name)
            # The camera's xyaxes (or quat) compile to its orientation; a turn is composed on the quat.
            if cam.alt.type == mujoco.mjtOrientation.mjORIENTATION_XYAXES:
                x, y = np.asarray(cam.alt.xyaxes[:3], dtype=float), np.asarray(cam.alt.xyaxes[3:], dtype=float)
                x /= np.linalg.norm(x)
                y -= x * (x @ y)
                y /= np.linalg.norm(y)
                quat = np.empty(4)
                mujoco.mju_mat2Quat(quat, np.column_stack([x, y, np.cross(x, y)]).ravel())
                cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
            else:
                quat = np.asarray(cam.quat, dtype=float)
            frame = np.empty(9)
            mujoco.mju_quat2Mat(frame, quat)
            # A camera looks along its -z: the shift along z is forward only.
            local = np.array([values["x_m"], values["y_m"], -abs(values["z_m"])])
            cam.pos = np.asarray(cam.pos) + frame.reshape(3, 3) @ local
            turned = np.empty(4)
            mujoco.mju_mulQuat(turned, quat, _turn(np.array([1.0, 0.0, 0.0]), values["pitch_rad"]))
            mujoco.mju_mulQuat(turned, turned.copy(), _turn(np.array([0.0, 1.0, 0.0]), values["yaw_rad"]))
            cam.quat = turned
            cam.fovy = float(cam.fovy) + values["fovy_deg"]

    position = ((-0.01, 0.01), (-0.03, 0.03), (-0.06, 0.06))
    turn = ((-0.087, 0.087), (-0.15, 0.15), (-0.25, 0.25))
    return Axis("camera", "vision", "spec", "the cameras' position (in their own frame; forward only along the view), "
                "pitch, yaw and field of view",
                {"x_m": Range(0.0, position, "m"), "y_m": Range(0.0, position, "m"), "z_m": Range(0.0, position, "m"),
                 "pitch_rad": Range(0.0, turn, "rad"), "yaw_rad": Range(0.0, turn, "rad"),
                 "fovy_deg": Range(0.0, ((-5.0, 5.0), (-8.0, 8.0), (-12.0, 12.0)), "deg")},
                apply)


def _colour_shift(rgb: np.ndarray, values: Values, index: int) -> np.ndarray:
    shift = np.asarray(values["shifts"][index], dtype=float)
    return np.clip(rgb + shift, 0.0, 1.0)


def _draw_shifts(count: int):
    def draw(bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
        low, high = bounds["colour"]
        share = float(rng.uniform(*bounds["texture_share"]))
        return {"colour": float(high), "texture_share": share,
                "shifts": [[float(v) for v in rng.uniform(low, high, size=3)] for _ in range(count)],
                "textured": [bool(rng.uniform() < share) for _ in range(count)]}
    return draw


def surfaces(name: str, materials: tuple[str, ...], varies: str) -> Axis:
    """The colours of ``materials`` (each shifted per channel) and, at a share of them, a checker texture."""

    def apply(spec: mujoco.MjSpec, values: Values) -> None:
        for index, material_name in enumerate(materials):
            material = spec.material(material_name)
            rgba = np.asarray(material.rgba, dtype=float)
            rgba[:3] = _colour_shift(rgba[:3], values, index)
            material.rgba = rgba
            if values["textured"][index]:
                base = np.clip(np.array([0.5, 0.5, 0.5]) + np.asarray(values["shifts"][index]), 0.0, 1.0)
                texture = spec.add_texture(name=f"perturb_{material_name}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=64, height=64,
                                           rgb1=base, rgb2=np.clip(base * 0.6, 0.0, 1.0))
                material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
                material.texrepeat = [6, 6]

    return Axis(name, "vision", "spec", varies,
                {"colour": Range(0.0, ((-0.1, 0.1), (-0.25, 0.25), (-0.45, 0.45)), "rgb"),
                 "texture_share": Range(0.0, ((0.0, 0.0), (0.0, 0.5), (0.5, 1.0)))},
                apply, _draw_shifts(len(materials)))


@lru_cache(maxsize=16)
def _noise_levels(sigma: float) -> np.ndarray:
    """The normal distribution of standard deviation ``sigma`` at 65536 equally likely quantiles,
    rounded to whole levels: a uniform 16-bit draw indexes one Gaussian sample (tails to 4.2 sigma)."""
    from scipy.special import ndtri

    return np.rint(sigma * ndtri((np.arange(65536) + 0.5) / 65536)).astype(np.int16)


def image_noise() -> Axis:
    """Gaussian pixel noise, as a camera's read and shot noise (8-bit levels)."""

    def apply(image: np.ndarray, values: Values, index: int) -> np.ndarray:
        draws = np.random.default_rng([values["noise_seed"], index]).bytes(2 * image.size)
        noise = np.take(_noise_levels(values["sigma"]), np.frombuffer(draws, dtype="<u2")).reshape(image.shape)
        return cv2.add(image, noise, dtype=cv2.CV_8U)  # saturated to 0..255

    return Axis("image_noise", "vision", "frame", "Gaussian pixel noise of the camera",
                {"sigma": Range(0.0, ((1.0, 3.0), (4.0, 8.0), (10.0, 16.0)), "8-bit levels")},
                apply, seed_key="noise_seed")


def blur() -> Axis:
    """Optical blur (a Gaussian of the given standard deviation, as a share of the image width)."""

    def apply(image: np.ndarray, values: Values, index: int) -> np.ndarray:
        sigma = values["sigma_share"] * image.shape[1]
        return cv2.GaussianBlur(image, (0, 0), sigmaX=sigma) if sigma >= 0.1 else image

    return Axis("blur", "vision", "frame", "optical blur (out of focus, motion)",
                {"sigma_share": Range(0.0, ((0.002, 0.004), (0.005, 0.009), (0.01, 0.018)), "of width")},
                apply)


def compression() -> Axis:
    """JPEG compression, as a webcam's stream: each frame goes through an encode and decode."""

    def apply(image: np.ndarray, values: Values, index: int) -> np.ndarray:
        ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, int(values["quality"])])
        return cv2.cvtColor(cv2.imdecode(encoded, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)

    return Axis("compression", "vision", "frame", "JPEG compression of each frame",
                {"quality": Range(100, ((70, 90), (35, 60), (10, 25)), "JPEG quality", integer=True)},
                apply)


def pass_elapsed(values: Values, t: float, duration_s: float) -> float | None:
    """The seconds a passer-by has been in its current pass at ``t``, or None between passes:
    ``values["passes"]`` passes of ``duration_s``, the first at ``first_s``, one every ``every_s``."""
    for k in range(values["passes"]):
        start = values["first_s"] + k * values["every_s"]
        if start <= t < start + duration_s:
            return t - start
    return None


def sensor_axes() -> tuple[Axis, ...]:
    return (image_noise(), blur(), compression())
