"""The tea-making scene: the YuMi-style robot standing on the tea table, as MJCF plus a seeded layout.

The world is described in ``sim/assets/tea/scene.xml`` (table, oven, tea things, floor, lights,
cameras), which attaches the robot of ``sim/assets/yumi/yumi.xml`` at the table's ``robot_mount``.
:func:`build_tea_spec` loads it, makes the robot's home key the scene's :data:`HOME_KEY`, adds the
grasp welds and, given a generator, randomises the layout in one place (:class:`TeaRandomization`
documents the ranges).

Robot names carry the prefix :data:`ROBOT_PREFIX` (``yumi/left_joint_1``, ``yumi/left_tool``, ...);
names from the table file are kept as they are (``cup``, ``oven_knob``, ``demo``, ...).

Grasps are weld equalities, one per gripper and graspable body (:data:`GRASPABLE`), all off in the
model: :func:`attach_grasp` switches one on where the object is at that instant (the fingers
have closed on it), :func:`release_grasp` switches it off. While the weld holds, the held body's
contacts with the fingers are off (the weld is the grip, the way a firm human grip does not
slip) and every other contact of it stays: every collision geom but the fingers' carries a
second contact bit, :data:`HELD_CONTACT_BIT`, and a held body keeps that bit alone. The
fingers' contacts with a welded body would only fight the weld: with both hands holding (in
pouring water) they would double the constraint rows and make each physics step much costlier
than with the hands empty (``benchmarks/profile_tea.py`` profiles the steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets"
ROBOT_XML = ASSETS_DIR / "yumi" / "yumi.xml"
SCENE_XML = ASSETS_DIR / "tea" / "scene.xml"
TABLE_XML = SCENE_XML  # the table's geoms (``table_top``, ...) are the scene file's

ROBOT_PREFIX = "yumi/"
LEFT_TOOL_SITE = f"{ROBOT_PREFIX}left_tool"
RIGHT_TOOL_SITE = f"{ROBOT_PREFIX}right_tool"
LEFT_ARM_JOINTS = tuple(f"{ROBOT_PREFIX}left_joint_{i}" for i in range(1, 8))
RIGHT_ARM_JOINTS = tuple(f"{ROBOT_PREFIX}right_joint_{i}" for i in range(1, 8))
LEFT_GRIPPER_ACTUATOR = f"{ROBOT_PREFIX}left_gripper"
RIGHT_GRIPPER_ACTUATOR = f"{ROBOT_PREFIX}right_gripper"

TEA_OBJECTS = ("pitcher", "cup", "sugar_bowl", "spoon", "milk_jug", "teabag")
ARMS = ("left", "right")
GRASPABLE = ("pitcher", "cup", "spoon", "milk_jug", "teabag", "oven_knob")
FREE_CONTACT_BIT = 1  # the contact bit of every collision geom (MuJoCo's default contype and conaffinity)
HELD_CONTACT_BIT = 2  # also on every collision geom but the fingers': what a held body still touches
GRIPPER_OPEN = 0.035
GRIPPER_CLOSED = 0.0
CAMERAS = ("demo", "overhead")
HOME_KEY = "home"

TABLE_HEIGHT = 0.75
OVEN_KNOB_JOINT = "oven_knob"
OVEN_INDICATOR_GEOM = "oven_indicator"
OVEN_PLATE_RING_GEOM = "oven_plate_ring"
CUP_LIQUID_GEOM = "cup_liquid"
CUP_SUGAR_GEOM = "cup_sugar"
SPOON_SUGAR_GEOM = "spoon_sugar"
POUR_STREAM_GEOM = "pour_stream"
# Inside the cup, in its frame: radius of the inner wall and height of the rim, metres.
CUP_INNER_RADIUS = 0.040
CUP_RIM_HEIGHT = 0.077
# The cup's inner bottom above its origin and the most liquid it holds, in metres.
CUP_INNER_BOTTOM = 0.004
CUP_MAX_LIQUID_HEIGHT = 0.068
_LIQUID_MIN_HALF_HEIGHT = 0.0005

_INDICATOR_OFF_RGBA = np.array([0.3, 0.06, 0.05, 1.0])
_INDICATOR_ON_RGBA = np.array([1.0, 0.25, 0.05, 1.0])


@dataclass(frozen=True)
class TeaRandomization:
    """Half-widths of the uniform ranges that :func:`build_tea_spec` draws the layout from."""

    object_xy: float = 0.03
    """Shift of each free object along world x and y, metres."""
    object_yaw: float = 0.3
    """Rotation of each free object about world z, radians."""
    light_direction: float = 0.15
    """Change of the key light's direction, x and y components (the direction is renormalised)."""
    light_intensity: float = 0.2
    """Relative change of the key light's diffuse colour (0.2: from 0.8x to 1.2x)."""
    camera_position: float = 0.004
    """Shift of each camera along world x, y and z, metres."""
    scoop_clearance: tuple[float, float] = (0.19, 0.07)
    """A layout is drawn again while the milk jug stands in the sugar scoop's sweep: less than
    this far behind the sugar bowl along x (towards the robot) and this close to it along y,
    metres. Scooping moves the spoon's handle and the fingers back over that strip; a teacher
    would not have put the jug there (in 100 rollouts before the rule, 2 jugs were knocked over)."""
    max_layout_draws: int = 1000


def scoop_blocked(jug_xy: np.ndarray, bowl_xy: np.ndarray, ranges: TeaRandomization = TeaRandomization()) -> bool:
    """Whether the milk jug at ``jug_xy`` stands in the scoop's sweep of the bowl at ``bowl_xy``."""
    behind, beside = ranges.scoop_clearance
    return bool(bowl_xy[0] - jug_xy[0] < behind and abs(bowl_xy[1] - jug_xy[1]) < beside)


def build_tea_spec(
    rng: np.random.Generator | None = None,
    randomization: TeaRandomization = TeaRandomization(),
) -> mujoco.MjSpec:
    """Compose the tea scene; with ``rng`` the layout is randomised, without it it is nominal.

    The returned spec compiles to a model with the cameras :data:`CAMERAS`, the tool sites
    :data:`LEFT_TOOL_SITE` and :data:`RIGHT_TOOL_SITE` and a keyframe :data:`HOME_KEY`: the robot
    at its home pose, every object resting on the table where this layout put it.
    """
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    # The attached robot's home key: its joints at home; MuJoCo fills in the free objects'
    # qpos from where the layout put them when the spec is compiled.
    spec.key(ROBOT_PREFIX + HOME_KEY).name = HOME_KEY
    _add_grasp_welds(spec)
    _add_held_contact_bit(spec)
    if rng is not None:
        _randomize(spec, rng, randomization)
    spec.compile()  # fixes the home key on this layout
    return spec


def grasp_weld_name(arm: str, body: str) -> str:
    """The weld equality that holds ``body`` in the ``arm`` gripper."""
    return f"grasp_{arm}_{body}"


def gripper_body(arm: str) -> str:
    return f"{ROBOT_PREFIX}{arm}_gripper"


def tool_site(arm: str) -> str:
    return f"{ROBOT_PREFIX}{arm}_tool"


def arm_joints(arm: str) -> tuple[str, ...]:
    return tuple(f"{ROBOT_PREFIX}{arm}_joint_{i}" for i in range(1, 8))


def gripper_actuator(arm: str) -> str:
    return f"{ROBOT_PREFIX}{arm}_gripper"


def finger_pad_geoms(model: mujoco.MjModel, arm: str) -> list[int]:
    """The two finger pads of the ``arm`` gripper (the geoms that touch what it grasps)."""
    return [g for finger in (1, 2)
            for g in np.flatnonzero(model.geom_bodyid == model.body(f"{ROBOT_PREFIX}{arm}_finger_{finger}").id)
            if model.geom_priority[g] == 1]


def _add_grasp_welds(spec: mujoco.MjSpec) -> None:
    # In code rather than in scene.xml: MuJoCo puts a file's own equalities before those of the
    # model it attaches, and the welds come after the robot's finger couplings.
    for arm in ARMS:
        for body in GRASPABLE:
            spec.add_equality(name=grasp_weld_name(arm, body), type=mujoco.mjtEq.mjEQ_WELD,
                              objtype=mujoco.mjtObj.mjOBJ_BODY, name1=gripper_body(arm), name2=body,
                              active=False, solref=[0.01, 1.0])


def _add_held_contact_bit(spec: mujoco.MjSpec) -> None:
    fingers = {f"{ROBOT_PREFIX}{arm}_finger_{i}" for arm in ARMS for i in (1, 2)}
    for body in spec.bodies:
        if body.name in fingers:
            continue
        for geom in body.geoms:
            if geom.contype or geom.conaffinity:
                geom.contype |= HELD_CONTACT_BIT
                geom.conaffinity |= HELD_CONTACT_BIT


def _set_free_contacts(model: mujoco.MjModel, body: str, free: bool) -> None:
    """Give ``body``'s collision geoms the free contact bit (``free``) or take it away (held: no fingers)."""
    geoms = np.flatnonzero((model.geom_bodyid == model.body(body).id) & ((model.geom_contype & HELD_CONTACT_BIT) > 0))
    for field in (model.geom_contype, model.geom_conaffinity):
        field[geoms] = HELD_CONTACT_BIT | (FREE_CONTACT_BIT if free else 0)


def attach_grasp(model: mujoco.MjModel, data: mujoco.MjData, arm: str, body: str) -> None:
    """Weld ``body`` to the ``arm`` gripper in their present relative pose; its contacts with the fingers go off."""
    weld = model.equality(grasp_weld_name(arm, body)).id
    hand, held = model.body(gripper_body(arm)).id, model.body(body).id
    hand_quat_inverse, relative_quat = np.empty(4), np.empty(4)
    mujoco.mju_negQuat(hand_quat_inverse, data.xquat[hand])
    mujoco.mju_mulQuat(relative_quat, hand_quat_inverse, data.xquat[held])
    # eq_data of a weld: anchor (3), then body2's pose in body1's frame (position 3, quaternion 4).
    model.eq_data[weld, 0:3] = 0.0
    model.eq_data[weld, 3:6] = data.xmat[hand].reshape(3, 3).T @ (data.xpos[held] - data.xpos[hand])
    model.eq_data[weld, 6:10] = relative_quat
    data.eq_active[weld] = 1
    _set_free_contacts(model, body, free=False)


def release_grasp(model: mujoco.MjModel, data: mujoco.MjData, arm: str) -> None:
    """Switch off every grasp weld of the ``arm`` gripper; what it held touches the fingers again."""
    for body in GRASPABLE:
        weld = model.equality(grasp_weld_name(arm, body)).id
        if data.eq_active[weld]:
            data.eq_active[weld] = 0
            _set_free_contacts(model, body, free=True)


def held_body(model: mujoco.MjModel, data: mujoco.MjData, arm: str) -> str | None:
    """The body the ``arm`` gripper holds by a grasp weld, if any."""
    for body in GRASPABLE:
        if data.eq_active[model.equality(grasp_weld_name(arm, body)).id]:
            return body
    return None


def _randomize(spec: mujoco.MjSpec, rng: np.random.Generator, ranges: TeaRandomization) -> None:
    """Draw the object poses, the key light and the camera jitter, in this fixed order.

    The object poses are drawn again, all of them, while the layout breaks a rule of
    :class:`TeaRandomization` (the scoop's clearance).
    """
    nominal = {name: (np.asarray(spec.body(name).pos, dtype=float), np.asarray(spec.body(name).quat, dtype=float))
               for name in TEA_OBJECTS}
    for _ in range(ranges.max_layout_draws):
        drawn = {}
        for name in TEA_OBJECTS:
            shift = rng.uniform(-ranges.object_xy, ranges.object_xy, size=2)
            yaw = rng.uniform(-ranges.object_yaw, ranges.object_yaw)
            drawn[name] = (nominal[name][0] + np.array([shift[0], shift[1], 0.0]), yaw)
        if not scoop_blocked(drawn["milk_jug"][0], drawn["sugar_bowl"][0], ranges):
            break
    else:
        raise ValueError(f"no layout within {ranges.max_layout_draws} draws keeps the scoop's clearance")
    for name, (position, yaw) in drawn.items():
        body = spec.body(name)
        body.pos = position
        turn = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        body.quat = _quat_multiply(turn, nominal[name][1])

    light = spec.light("key_light")
    direction = np.asarray(light.dir, dtype=float)
    direction[:2] += rng.uniform(-ranges.light_direction, ranges.light_direction, size=2)
    light.dir = direction / np.linalg.norm(direction)
    scale = 1.0 + rng.uniform(-ranges.light_intensity, ranges.light_intensity)
    light.diffuse = np.asarray(light.diffuse) * scale

    for name in CAMERAS:
        camera = spec.camera(name)
        jitter = rng.uniform(-ranges.camera_position, ranges.camera_position, size=3)
        camera.pos = np.asarray(camera.pos) + jitter


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    result = np.empty(4)
    mujoco.mju_mulQuat(result, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return result


def tea_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Reset ``data`` to the scene's home keyframe and recompute positions."""
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    mujoco.mj_forward(model, data)


def set_oven_indicator(model: mujoco.MjModel, on: bool) -> None:
    """Light the oven's indicator and make its plate glow (``on``), or turn both dark."""
    indicator = model.geom(OVEN_INDICATOR_GEOM).id
    model.geom_rgba[indicator] = _INDICATOR_ON_RGBA if on else _INDICATOR_OFF_RGBA
    material = "plate_hot" if on else "black_glass"
    model.geom_matid[model.geom(OVEN_PLATE_RING_GEOM).id] = model.material(material).id


def set_cup_liquid_level(model: mujoco.MjModel, height: float, scale: float = 1.0) -> None:
    """Show ``height`` metres of liquid in the cup (0 is empty; clipped to what the cup holds).

    ``height`` is in the nominal cup's metres; a cup ``scale`` times its size (the object-size
    perturbation) shows it ``scale`` times as high. The liquid is drawn where the next
    ``mj_forward`` or ``mj_step`` puts it.
    """
    height = float(np.clip(height, 0.0, CUP_MAX_LIQUID_HEIGHT))
    geom_id = model.geom(CUP_LIQUID_GEOM).id
    # A cylinder cannot have zero height: an empty cup keeps a thin disc sunk into its bottom.
    half_height = max(height / 2, _LIQUID_MIN_HALF_HEIGHT)
    top = CUP_INNER_BOTTOM + height if height > 0 else CUP_INNER_BOTTOM - _LIQUID_MIN_HALF_HEIGHT
    model.geom_size[geom_id, 1] = half_height * scale
    model.geom_pos[geom_id, 2] = (top - half_height) * scale


def set_cup_liquid_rgba(model: mujoco.MjModel, rgba: np.ndarray) -> None:
    """Colour the liquid in the cup (water, tea, milky tea)."""
    model.geom_rgba[model.geom(CUP_LIQUID_GEOM).id] = rgba


def set_sugar_visible(model: mujoco.MjModel, geom: str, visible: bool) -> None:
    """Show or hide a sugar load: :data:`SPOON_SUGAR_GEOM` on the spoon, :data:`CUP_SUGAR_GEOM` in the cup."""
    model.geom_rgba[model.geom(geom).id, 3] = 1.0 if visible else 0.0


def set_cup_sugar_height(model: mujoco.MjModel, height: float, scale: float = 1.0) -> None:
    """Float the cup's sugar on the liquid surface ``height`` (nominal) metres above the inner bottom."""
    model.geom_pos[model.geom(CUP_SUGAR_GEOM).id, 2] = (CUP_INNER_BOTTOM + max(height, 0.0005)) * scale


def set_pour_stream(model: mujoco.MjModel, start: np.ndarray | None, end_height: float,
                    rgba: np.ndarray | None = None, scale: float = 1.0) -> None:
    """Draw a falling stream from ``start`` (in the nominal cup's frame) down to ``end_height``;
    None hides it (a cup ``scale`` times its size: the stream too)."""
    geom = model.geom(POUR_STREAM_GEOM).id
    if start is None or start[2] <= end_height:
        model.geom_rgba[geom, 3] = 0.0
        return
    half_length = (start[2] - end_height) / 2
    model.geom_pos[geom] = [start[0] * scale, start[1] * scale, (end_height + half_length) * scale]
    model.geom_size[geom, 1] = half_length * scale
    model.geom_rgba[geom] = rgba
