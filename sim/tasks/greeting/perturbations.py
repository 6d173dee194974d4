"""The greeting room's perturbation axes (:mod:`sim.perturb`): the shared ones on the room's own
lights, cameras and surfaces, and the greeting's own: the participant's clothing, props and body
size, a bystander walking behind them, the room's acoustics (background noise at a signal-to-noise
ratio, reverberation, a second voice), the participant's hands fidgeting, and the participant's
timing (response latency and duration).

The acoustic and timing axes are ``task`` axes: the session's own code reads their values where
each sound and each response is made (:class:`sim.tasks.greeting.audio.RoomAcoustics`,
:class:`sim.tasks.greeting.protocol.ParticipantBehaviour`). The signal-to-noise ratio is the
participant's speech level (its voice's RMS, which :func:`~sim.tasks.greeting.audio.synthesize`
sets exactly) over the added noise's RMS.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.perturb import Axis, Range, Values
from sim.perturb_axes import camera, lighting, pass_elapsed, sensor_axes, surfaces
from sim.tasks.greeting.scene import DEPTH_CAMERA, HEAD_CAMERA, PARTICIPANT_FACE_GEOM, PARTICIPANT_HEAD_BODY

BYSTANDER_BODY = "perturb_bystander"
BYSTANDER_X_M = 1.85  # in front of the back wall (x = 2.1), behind the participant's chair (x = 1)


def _draw_props(bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
    share = float(rng.uniform(*bounds["share"]))
    return {"share": share, "hat": bool(rng.uniform() < share), "glasses": bool(rng.uniform() < share),
            "hat_rgb": [float(v) for v in rng.uniform(0.05, 0.95, size=3)]}


def _add_props(spec: mujoco.MjSpec, values: Values) -> None:
    """A hat on the head and glasses before the eyes, sized on the participant's face (the
    participant is already scaled to their height when the axes act)."""
    face = spec.geom(PARTICIPANT_FACE_GEOM)
    head = spec.body(PARTICIPANT_HEAD_BODY)
    (front, half_width, half_height), centre = np.asarray(face.size), np.asarray(face.pos)
    if values["hat"]:
        head.add_geom(name="perturb_hat", type=mujoco.mjtGeom.mjGEOM_CYLINDER, contype=0, conaffinity=0, group=2,
                      size=[1.1 * half_width, 0.35 * half_height, 0], pos=centre + [0, 0, 0.9 * half_height],
                      rgba=[*values["hat_rgb"], 1.0])
    if values["glasses"]:
        for side in (-1, 1):
            head.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, contype=0, conaffinity=0, group=2,
                          size=[0.004, 0.33 * half_width, 0.14 * half_height],
                          pos=centre + [front + 0.004, side * 0.42 * half_width, 0.18 * half_height],
                          rgba=[0.05, 0.05, 0.06, 1.0])


def _draw_bystander(bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
    return {"passes": int(rng.integers(int(bounds["passes"][0]), int(bounds["passes"][1]) + 1)),
            "first_s": float(rng.uniform(0.5, 4.0)), "every_s": float(rng.uniform(6.0, 10.0)),
            "speed_m_s": float(rng.uniform(*bounds["speed_m_s"])), "direction": int(rng.choice([-1, 1])),
            "rgb": [float(v) for v in rng.uniform(0.1, 0.9, size=3)]}


def _add_bystander(spec: mujoco.MjSpec, values: Values) -> None:
    body = spec.worldbody.add_body(name=BYSTANDER_BODY, mocap=True, pos=bystander_position(values, -1.0))
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.17, 0.45, 0], pos=[0, 0, 0.8], contype=0, conaffinity=0,
                  group=2, rgba=[*values["rgb"], 1.0])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.11, 0, 0], pos=[0, 0, 1.55], contype=0, conaffinity=0,
                  group=2, rgba=[0.8, 0.62, 0.5, 1.0])


def bystander_position(values: Values, t: float) -> list[float]:
    """Where the bystander stands at ``t``: walking along the back wall (y from -2 to 2 m, or back)
    during each pass, out of the room otherwise."""
    elapsed = pass_elapsed(values, t, 4.0 / values["speed_m_s"])
    if elapsed is None:
        return [BYSTANDER_X_M, 5.0, -5.0]
    return [BYSTANDER_X_M, (-2.0 + values["speed_m_s"] * elapsed) * values["direction"], 0.0]


AXES = (
    lighting(("ceiling_light", "fill_light"), (0.5, 0.0, 0.8)),
    camera((HEAD_CAMERA, "side", DEPTH_CAMERA)),
    surfaces("surfaces", ("floor", "wall", "table", "table_leg"), "the floor's, the walls' and the table's colours and textures"),
    *sensor_axes(),
    surfaces("clothing", ("participant_shirt", "participant_trousers", "participant_shoes"),
             "the participant's clothing colours and textures, beyond the study's palette"),
    Axis("props", "vision", "spec", "a hat and glasses on the participant",
         {"share": Range(0.0, ((0.2, 0.3), (0.4, 0.6), (0.8, 1.0)))}, _add_props, _draw_props),
    Axis("body", "vision", "task", "the participant's body size (a scale of their height)",
         {"scale": Range(1.0, ((0.95, 1.05), (0.88, 1.12), (0.8, 1.2)), "x")}),
    Axis("seat", "vision", "task", "the participant's chair: nearer or farther, aside, turned (beyond the layout's own)",
         {"distance_m": Range(0.0, ((-0.05, 0.05), (-0.12, 0.15), (-0.2, 0.3)), "m"),
          "lateral_m": Range(0.0, ((-0.05, 0.05), (-0.12, 0.12), (-0.25, 0.25)), "m"),
          "yaw_rad": Range(0.0, ((-0.1, 0.1), (-0.25, 0.25), (-0.45, 0.45)), "rad")}),
    Axis("bystander", "vision", "spec", "a person walking behind the participant",
         {"passes": Range(0, ((1, 1), (1, 2), (2, 4)), integer=True),
          "speed_m_s": Range(0.0, ((1.2, 1.5), (0.9, 1.3), (0.6, 1.0)), "m/s")},
         _add_bystander, _draw_bystander),
    Axis("audio_noise", "audio", "task", "background noise, as a signal-to-noise ratio to the participant's speech",
         {"snr_db": Range(60.0, ((25.0, 30.0), (12.0, 20.0), (5.0, 10.0)), "dB")}, seed_key="seed"),
    Axis("reverberation", "audio", "task", "the room's reverberation time (RT60) of every sound",
         {"rt60_s": Range(0.0, ((0.1, 0.3), (0.4, 0.8), (0.9, 1.5)), "s")}, seed_key="seed"),
    Axis("second_voice", "audio", "task", "another person talking in the room who is not the participant",
         {"utterances": Range(0, ((0, 1), (1, 3), (3, 6)), integer=True),
          "level_db": Range(0.0, ((-12.0, -8.0), (-8.0, -3.0), (-3.0, 0.0)), "dB to the participant")},
         seed_key="seed"),
    Axis("idle_behaviour", "behaviour", "task", "the participant between responses: looking away more, more idle head "
         "motion, and murmuring (sounds that are no response)",
         {"look_share": Range(1.0, ((0.85, 1.0), (0.6, 0.85), (0.3, 0.6)), "x of their gaze habit"),
          "fidget": Range(1.0, ((1.0, 1.5), (1.5, 2.5), (2.5, 4.0)), "x"),
          "murmurs": Range(0, ((0, 1), (1, 3), (3, 6)), integer=True)},
         seed_key="seed"),
    Axis("fidgeting", "behaviour", "task", "the participant's hands fidgeting at random times: small forearm and "
         "wrist motions that are no gesture and no response (the truth records them as fidgeting)",
         {"rate_per_min": Range(0.0, ((2.0, 4.0), (4.0, 8.0), (8.0, 15.0)), "bouts a minute"),
          "duration_s": Range(0.0, ((0.8, 1.5), (1.0, 2.5), (1.5, 3.5)), "s"),
          "amplitude_rad": Range(0.0, ((0.08, 0.15), (0.15, 0.25), (0.25, 0.4)), "rad")},
         seed_key="seed"),
    Axis("latency", "behaviour", "task", "the participant's response: later, and shorter or longer",
         {"shift_s": Range(0.0, ((0.0, 0.3), (0.3, 0.7), (0.7, 1.2)), "s later"),
          "duration": Range(1.0, ((0.9, 1.1), (0.75, 1.3), (0.6, 1.5)), "x")}),
)

