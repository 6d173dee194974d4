"""The greeting scene: a NAO-like robot on a low table greets a child seated in front of it.

``sim/assets/greeting/scene.xml`` is the room (floor, walls, the robot's table, lights, the side
camera) and includes the robot, ``sim/assets/nao/nao.xml``; ``sim/assets/participant/participant.xml``
is the child on a chair. This module loads the scene, applies the layout to its named elements
and attaches the participant, recoloured and scaled, at the frame ``participant_seat``
(:func:`build_greeting_spec`). The robot's names are kept as NAO spells them (``HeadYaw``,
``LShoulderPitch``, camera ``head_camera``); the participant's get the prefix ``participant_``.

Every random choice is made in :func:`sample_layout`, from the one ``numpy.random.Generator``
handed to :func:`build_greeting_spec`; ``rng=None`` gives the nominal layout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco

ASSETS = Path(__file__).resolve().parents[2] / "assets"
NAO_XML = ASSETS / "nao" / "nao.xml"
PARTICIPANT_XML = ASSETS / "participant" / "participant.xml"
SCENE_XML = ASSETS / "greeting" / "scene.xml"

HEAD_CAMERA = "head_camera"
SIDE_CAMERA = "side"
DEPTH_CAMERA = "depth"  # to the left of the robot, where the DRQN study's depth camera stood
CAMERAS = (HEAD_CAMERA, SIDE_CAMERA, DEPTH_CAMERA)
CEILING_LIGHT = "ceiling_light"
PARTICIPANT_SEAT_FRAME = "participant_seat"

PARTICIPANT_PREFIX = "participant_"
ROBOT_BASE_BODY = "torso"
ROBOT_HEAD_BODY = "Head"
PARTICIPANT_BASE_BODY = PARTICIPANT_PREFIX + "pelvis"
PARTICIPANT_HEAD_BODY = PARTICIPANT_PREFIX + "head"
PARTICIPANT_FACE_GEOM = PARTICIPANT_PREFIX + "face"
HEAD_BOX_MARGIN = 1.6  # the head box spans this many face half-heights around the face's centre
PARTICIPANT_RIGHT_HAND_BODY = PARTICIPANT_PREFIX + "right_hand"
PARTICIPANT_LEFT_HAND_BODY = PARTICIPANT_PREFIX + "left_hand"

_ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist")
ROBOT_ACTUATORS = (
    "HeadYaw", "HeadPitch",
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw", "LHand",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
)
# RHipYawPitch has no actuator: an equality makes it follow LHipYawPitch, as NAO's one motor does.
ROBOT_JOINTS = ROBOT_ACTUATORS[:20] + ("RHipYawPitch",) + ROBOT_ACTUATORS[20:]
PARTICIPANT_JOINTS = tuple(
    PARTICIPANT_PREFIX + name
    for name in ("neck_yaw", "neck_pitch")
    + tuple(f"{side}_{joint}" for side in ("left", "right") for joint in _ARM_JOINTS)
)
PARTICIPANT_ACTUATORS = PARTICIPANT_JOINTS  # one position servo per joint, named as its joint

# The participant's right arm raised for a wave: upper arm out to the side, forearm up.
WAVE_POSE: dict[str, float] = {
    PARTICIPANT_PREFIX + "right_shoulder_pitch": 0.3,
    PARTICIPANT_PREFIX + "right_shoulder_roll": 1.45,
    PARTICIPANT_PREFIX + "right_shoulder_yaw": -1.3,
    PARTICIPANT_PREFIX + "right_elbow": 1.5,
    PARTICIPANT_PREFIX + "right_wrist": 0.0,
}

# Dimensions of the MJCF, for code that reasons about the room (tests check they match the files).
NOMINAL_HEIGHT_M = 1.25  # the height participant.xml is drawn at
TABLE_HEIGHT_M = 0.36  # puts NAO's top camera (0.52 m above its soles) level with a seated child's eyes
ROBOT_SOLE_GAP_M = 0.001  # nao.xml's soles float at least this far above the table top (2.1 mm at home)
ROOM_HALF_SIZE_M = 3.0
BACK_WALL_X_M = 2.1  # the wall behind the participant, in the head camera's view


@dataclass(frozen=True)
class ParticipantAppearance:
    """How the participant looks: RGBA colours in [0, 1] and standing height in metres.

    The height scales every length of participant.xml (chair included) by
    ``height_m / NOMINAL_HEIGHT_M``; masses follow from the geoms' density.
    """

    skin_rgba: tuple[float, float, float, float] = (0.87, 0.68, 0.55, 1.0)
    hair_rgba: tuple[float, float, float, float] = (0.3, 0.18, 0.09, 1.0)
    shirt_rgba: tuple[float, float, float, float] = (0.85, 0.25, 0.22, 1.0)
    height_m: float = NOMINAL_HEIGHT_M

    def __post_init__(self) -> None:
        for name in ("skin_rgba", "hair_rgba", "shirt_rgba"):
            rgba = getattr(self, name)
            if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
                raise ValueError(f"ParticipantAppearance.{name} must be 4 numbers in [0, 1], got {rgba}")
        if not 0.8 <= self.height_m <= 2.0:
            raise ValueError(f"ParticipantAppearance.height_m must be in [0.8, 2.0] m, got {self.height_m}")


@dataclass(frozen=True)
class GreetingLayout:
    """Where things are and how they are lit; what :func:`sample_layout` randomises."""

    participant_distance_m: float = 1.0  # robot torso to the participant's seat centre, along x
    participant_lateral_m: float = 0.0  # the seat's offset along y (the robot's left is +y)
    participant_yaw_rad: float = 0.0  # the chair's turn away from facing the robot squarely
    light_diffuse: float = 0.7  # the ceiling light's diffuse intensity (each RGB channel)
    light_ambient: float = 0.15
    light_offset_m: tuple[float, float] = (0.0, 0.0)  # the ceiling light's shift in x and y
    appearance: ParticipantAppearance = field(default_factory=ParticipantAppearance)


# Palettes the sampler draws from, before a small jitter: light to dark skin, common hair colours.
SKIN_PALETTE = (
    (0.96, 0.80, 0.69), (0.90, 0.72, 0.58), (0.80, 0.60, 0.45),
    (0.65, 0.46, 0.32), (0.48, 0.32, 0.21), (0.33, 0.22, 0.15),
)
HAIR_PALETTE = (
    (0.08, 0.06, 0.05), (0.30, 0.18, 0.09), (0.55, 0.38, 0.20),
    (0.85, 0.70, 0.40), (0.60, 0.25, 0.10),
)
HEIGHT_RANGE_M = (1.10, 1.40)  # children of about 6 to 10 years
DISTANCE_RANGE_M = (0.85, 1.15)
LATERAL_RANGE_M = (-0.1, 0.1)
YAW_RANGE_RAD = (-0.15, 0.15)
LIGHT_DIFFUSE_RANGE = (0.5, 0.9)
LIGHT_AMBIENT_RANGE = (0.08, 0.25)
LIGHT_OFFSET_RANGE_M = (-0.4, 0.4)


def sample_appearance(rng: np.random.Generator) -> ParticipantAppearance:
    """Draw a participant's look: palette skin and hair with a jitter of 0.03, any shirt colour."""

    def jittered(palette: tuple[tuple[float, float, float], ...]) -> tuple[float, float, float, float]:
        base = np.asarray(palette[rng.integers(len(palette))])
        rgb = np.clip(base + rng.uniform(-0.03, 0.03, size=3), 0.0, 1.0)
        return (*(float(c) for c in rgb), 1.0)

    skin = jittered(SKIN_PALETTE)
    hair = jittered(HAIR_PALETTE)
    shirt = (*(float(c) for c in rng.uniform(0.1, 0.95, size=3)), 1.0)
    return ParticipantAppearance(skin, hair, shirt, float(rng.uniform(*HEIGHT_RANGE_M)))


def sample_layout(rng: np.random.Generator) -> GreetingLayout:
    """Draw every randomised quantity of the scene from ``rng`` (the ranges above)."""
    return GreetingLayout(
        participant_distance_m=float(rng.uniform(*DISTANCE_RANGE_M)),
        participant_lateral_m=float(rng.uniform(*LATERAL_RANGE_M)),
        participant_yaw_rad=float(rng.uniform(*YAW_RANGE_RAD)),
        light_diffuse=float(rng.uniform(*LIGHT_DIFFUSE_RANGE)),
        light_ambient=float(rng.uniform(*LIGHT_AMBIENT_RANGE)),
        light_offset_m=tuple(float(v) for v in rng.uniform(*LIGHT_OFFSET_RANGE_M, size=2)),
        appearance=sample_appearance(rng),
    )


def load_nao_spec() -> mujoco.MjSpec:
    """The robot alone, where nao.xml stands it: soles 2 mm above the greeting scene's table top."""
    return mujoco.MjSpec.from_file(str(NAO_XML))


def load_participant_spec(appearance: ParticipantAppearance | None = None) -> mujoco.MjSpec:
    """The participant alone, on its chair at the origin, with ``appearance`` applied."""
    spec = mujoco.MjSpec.from_file(str(PARTICIPANT_XML))
    apply_appearance(spec, appearance or ParticipantAppearance())
    return spec


def apply_appearance(spec: mujoco.MjSpec, appearance: ParticipantAppearance) -> None:
    """Recolour and rescale a participant spec (as loaded from participant.xml) in place.

    Colours replace the materials ``skin``, ``hair`` and ``shirt``. Height is a uniform scale
    about the floor point under the seat: positions and sizes of bodies, geoms, joints, sites and
    cameras are multiplied by ``height_m / NOMINAL_HEIGHT_M``; explicit inertials scale as a solid
    of constant density would (mass by s^3, inertia by s^5). Joint angles are unchanged.
    """
    for material, rgba in (
        ("skin", appearance.skin_rgba),
        ("hair", appearance.hair_rgba),
        ("shirt", appearance.shirt_rgba),
    ):
        spec.material(material).rgba = rgba
    scale = appearance.height_m / NOMINAL_HEIGHT_M
    if scale == 1.0:
        return
    for body in spec.bodies:
        body.pos = body.pos * scale
        if body.explicitinertial:
            body.ipos = body.ipos * scale
            body.mass = body.mass * scale**3
            body.inertia = body.inertia * scale**5
    for geom in spec.geoms:
        geom.pos = geom.pos * scale
        geom.size = geom.size * scale
        if not np.isnan(geom.fromto[0]):
            geom.fromto = geom.fromto * scale
    for element in (*spec.joints, *spec.sites, *spec.cameras):
        element.pos = element.pos * scale


def _apply_layout(spec: mujoco.MjSpec, layout: GreetingLayout) -> None:
    """Set the ceiling light and the participant's seat of a spec loaded from scene.xml."""
    light = spec.light(CEILING_LIGHT)
    dx, dy = layout.light_offset_m
    light.pos = np.asarray(light.pos) + [dx, dy, 0.0]
    light.diffuse = [layout.light_diffuse] * 3
    light.ambient = [layout.light_ambient] * 3
    # The chair faces the robot, then turns by the layout's yaw.
    facing = np.arctan2(-layout.participant_lateral_m, -layout.participant_distance_m)
    seat = spec.frame(PARTICIPANT_SEAT_FRAME)
    seat.pos = [layout.participant_distance_m, layout.participant_lateral_m, 0.0]
    seat.alt.type = mujoco.mjtOrientation.mjORIENTATION_EULER
    seat.alt.euler = [0.0, 0.0, facing + layout.participant_yaw_rad]


def participant_gaze_at_robot(data: mujoco.MjData) -> tuple[float, float]:
    """Neck (yaw, pitch) that point the participant's face at the robot's head camera.

    Uses ``data``'s current kinematics (call ``mj_forward`` first) and aims from between the
    eyes, which is exact while the head is level and within a few degrees otherwise. Angles are
    about the participant's pelvis frame, with the neck's signs (pitch > 0 looks down).
    """
    eyes = sum(data.geom(PARTICIPANT_PREFIX + f"{side}_eye").xpos for side in ("left", "right")) / 2
    pelvis_rotation = data.body(PARTICIPANT_BASE_BODY).xmat.reshape(3, 3)
    relative = pelvis_rotation.T @ (data.cam(HEAD_CAMERA).xpos - eyes)
    yaw = float(np.arctan2(relative[1], relative[0]))
    pitch = float(np.arctan2(-relative[2], np.hypot(relative[0], relative[1])))
    return yaw, pitch


def head_box(model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int) -> tuple[int, int, int, int]:
    """The participant's face and head in ``camera``'s image: the pixel box ``(left, top, right, bottom)``
    (right and bottom exclusive, clipped to the image) of the face's centre, ``HEAD_BOX_MARGIN``
    face half-heights around it, by the pinhole projection of the camera; empty (all 0) when the
    head is behind the camera."""
    face = data.geom(PARTICIPANT_FACE_GEOM)
    half_height = float(model.geom(PARTICIPANT_FACE_GEOM).size[2])
    cam = data.cam(camera)
    relative = cam.xmat.reshape(3, 3).T @ (face.xpos - cam.xpos)
    distance = -relative[2]  # a camera looks along its -z
    if distance <= 1e-6:
        return (0, 0, 0, 0)
    focal = (height / 2) / np.tan(np.radians(model.cam_fovy[model.camera(camera).id]) / 2)
    u, v = width / 2 + focal * relative[0] / distance, height / 2 - focal * relative[1] / distance
    half = focal * HEAD_BOX_MARGIN * half_height / distance
    left, right = int(np.clip(np.floor(u - half), 0, width)), int(np.clip(np.ceil(u + half), 0, width))
    top, bottom = int(np.clip(np.floor(v - half), 0, height)), int(np.clip(np.ceil(v + half), 0, height))
    return (left, top, right, bottom) if right > left and bottom > top else (0, 0, 0, 0)


def apply_pose(model: mujoco.MjModel, data: mujoco.MjData, pose: Mapping[str, float]) -> None:
    """Set the named joints to the given angles and their same-named servos to hold them."""
    for name, angle in pose.items():
        data.qpos[model.joint(name).qposadr[0]] = angle
        data.ctrl[model.actuator(name).id] = angle


def build_greeting_spec(
    rng: np.random.Generator | None = None, appearance: ParticipantAppearance | None = None,
    seat_shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> mujoco.MjSpec:
    """Compose the greeting scene: nominal with ``rng=None``, else drawn by :func:`sample_layout`.

    ``appearance``, when given, replaces the sampled (or nominal) one; the rest of the layout
    drawn from a seed does not depend on it. ``seat_shift`` (distance, lateral, yaw) moves the
    chair from where the layout put it; the participant still looks at the robot at home. The
    spec has a ``home`` keyframe: the robot in NAO's stand posture, the participant at rest and
    looking at the robot's head camera.
    """
    layout = GreetingLayout() if rng is None else sample_layout(rng)
    if appearance is not None:
        layout = replace(layout, appearance=appearance)
    if any(seat_shift):  # the seat perturbation axis: the chair farther, aside and turned beyond the layout's
        layout = replace(layout, participant_distance_m=layout.participant_distance_m + seat_shift[0],
                         participant_lateral_m=layout.participant_lateral_m + seat_shift[1],
                         participant_yaw_rad=layout.participant_yaw_rad + seat_shift[2])

    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    robot_home = spec.key("home")
    robot_qpos, robot_ctrl = np.array(robot_home.qpos), np.array(robot_home.ctrl)
    _apply_layout(spec, layout)

    participant = load_participant_spec(layout.appearance)
    participant_home = participant.key("home")
    participant_qpos, participant_ctrl = np.array(participant_home.qpos), np.array(participant_home.ctrl)
    participant.delete(participant_home)
    spec.attach(participant, prefix=PARTICIPANT_PREFIX, frame=spec.frame(PARTICIPANT_SEAT_FRAME))

    # nao.xml's joints and actuators come first in the compiled model, the participant's after.
    robot_home.qpos = np.concatenate([robot_qpos, participant_qpos])
    robot_home.ctrl = np.concatenate([robot_ctrl, participant_ctrl])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    yaw, pitch = participant_gaze_at_robot(data)
    apply_pose(model, data, {PARTICIPANT_JOINTS[0]: yaw, PARTICIPANT_JOINTS[1]: pitch})
    robot_home.qpos = data.qpos.copy()
    robot_home.ctrl = data.ctrl.copy()
    return spec
