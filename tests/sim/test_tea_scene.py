"""The YuMi-style robot and the tea scene: they compile, stand still at home, every object is in
the demo camera's view and both grippers reach above every object."""

import numpy as np
import pytest

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mink
import mujoco

from sim.rendering import SceneRenderer, body_pixel_count
from sim.tasks.tea.scene import (
    CAMERAS,
    CUP_LIQUID_GEOM,
    HOME_KEY,
    LEFT_ARM_JOINTS,
    LEFT_TOOL_SITE,
    OVEN_INDICATOR_GEOM,
    RIGHT_ARM_JOINTS,
    RIGHT_TOOL_SITE,
    ROBOT_XML,
    TABLE_HEIGHT,
    TEA_OBJECTS,
    build_tea_spec,
    set_cup_liquid_level,
    set_oven_indicator,
    tea_home,
)

HOLD_STEPS = 1000  # 2 s at the 2 ms timestep
# Gripper pointing down: the tool site's z axis along world -z, fingers closing along world y.
GRIPPER_DOWN = mink.SO3(np.array([0.0, 1.0, 0.0, 0.0]))
HOVER_HEIGHT = 0.09
LAYOUT_SEEDS = [None, 7]  # the nominal layout and one randomised layout


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return build_tea_spec().compile()


@pytest.fixture(scope="module", params=LAYOUT_SEEDS, ids=lambda seed: f"seed={seed}")
def layout(request) -> mujoco.MjModel:
    seed = request.param
    return build_tea_spec(None if seed is None else np.random.default_rng(seed)).compile()


def hold_home(model: mujoco.MjModel) -> tuple[mujoco.MjData, np.ndarray]:
    """Simulate from home with ctrl held at home; return the data and qpos at the start."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    start = data.qpos.copy()
    for _ in range(HOLD_STEPS):
        mujoco.mj_step(model, data)
    return data, start


def assert_no_warnings(data: mujoco.MjData) -> None:
    counts = {mujoco.mjtWarning(i).name: data.warning[i].number for i in range(len(data.warning))}
    assert not any(counts.values()), counts


def arm_qpos_addresses(model: mujoco.MjModel, joints: tuple[str, ...]) -> np.ndarray:
    return np.array([model.jnt_qposadr[model.joint(name).id] for name in joints])


def test_robot_alone_holds_home():
    model = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    key = model.key("home")
    assert key.ctrl.shape == (model.nu,)
    for i in range(model.nu):  # each position actuator's home ctrl is its joint's home angle
        assert key.ctrl[i] == pytest.approx(key.qpos[model.jnt_qposadr[model.actuator_trnid[i, 0]]])
    data, start = hold_home(model)
    assert np.all(np.isfinite(data.qpos))
    assert_no_warnings(data)
    joints = [f"{side}_joint_{i}" for side in ("left", "right") for i in range(1, 8)]
    addresses = arm_qpos_addresses(model, tuple(joints))
    np.testing.assert_allclose(data.qpos[addresses], start[addresses], atol=0.01)


def test_scene_has_the_contract_names(scene):
    for camera in CAMERAS:
        assert scene.camera(camera).id >= 0
    for name in (LEFT_TOOL_SITE, RIGHT_TOOL_SITE):
        assert scene.site(name).id >= 0
    for name in (*TEA_OBJECTS, "oven"):
        assert scene.body(name).id >= 0
    for name in TEA_OBJECTS:
        assert scene.jnt_type[scene.body_jntadr[scene.body(name).id]] == mujoco.mjtJoint.mjJNT_FREE
    assert scene.joint("oven_knob").type == mujoco.mjtJoint.mjJNT_HINGE
    assert scene.key(HOME_KEY).ctrl.shape == (scene.nu,)
    assert scene.vis.global_.offwidth == 1280 and scene.vis.global_.offheight == 960


def test_scene_holds_home(layout):
    scene = layout
    data, start = hold_home(scene)
    assert np.all(np.isfinite(data.qpos))
    assert_no_warnings(data)
    for name in TEA_OBJECTS:
        address = scene.jnt_qposadr[scene.body_jntadr[scene.body(name).id]]
        moved = np.linalg.norm(data.qpos[address : address + 3] - start[address : address + 3])
        assert moved < 0.002, f"{name} moved {moved * 1000:.1f} mm"
        assert start[address + 2] == pytest.approx(TABLE_HEIGHT)
    addresses = arm_qpos_addresses(scene, LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS)
    np.testing.assert_allclose(data.qpos[addresses], start[addresses], atol=0.01)


def test_randomized_layout_is_seeded_and_within_ranges(scene):
    first = build_tea_spec(np.random.default_rng(7)).compile()
    again = build_tea_spec(np.random.default_rng(7)).compile()
    other = build_tea_spec(np.random.default_rng(8)).compile()
    np.testing.assert_array_equal(first.key(HOME_KEY).qpos, again.key(HOME_KEY).qpos)
    np.testing.assert_array_equal(first.cam_pos, again.cam_pos)
    assert not np.array_equal(first.key(HOME_KEY).qpos, other.key(HOME_KEY).qpos)
    for name in TEA_OBJECTS:
        shift = first.body(name).pos - scene.body(name).pos
        assert np.all(np.abs(shift[:2]) <= 0.03 + 1e-9) and shift[2] == 0.0
    assert np.all(np.abs(first.cam_pos - scene.cam_pos) <= 0.004 + 1e-9)


def test_oven_indicator_and_cup_liquid(scene):
    model = build_tea_spec().compile()
    indicator = model.geom(OVEN_INDICATOR_GEOM).id
    off = model.geom_rgba[indicator].copy()
    set_oven_indicator(model, True)
    assert not np.allclose(model.geom_rgba[indicator], off)
    set_oven_indicator(model, False)
    np.testing.assert_allclose(model.geom_rgba[indicator], off)
    liquid = model.geom(CUP_LIQUID_GEOM).id
    empty = model.geom_pos[liquid, 2] + model.geom_size[liquid, 1]
    set_cup_liquid_level(model, 0.05)
    assert model.geom_size[liquid, 1] == pytest.approx(0.025)
    assert model.geom_pos[liquid, 2] + model.geom_size[liquid, 1] == pytest.approx(empty + 0.0505)
    set_cup_liquid_level(model, 0.0)
    assert model.geom_pos[liquid, 2] + model.geom_size[liquid, 1] == pytest.approx(empty)


def test_every_object_is_visible_in_the_demo_camera(scene):
    data = mujoco.MjData(scene)
    tea_home(scene, data)
    with SceneRenderer(scene, 224, 224, preset="fast") as renderer:
        segmentation = renderer.segmentation(data, "demo")
    pixels = {name: body_pixel_count(scene, segmentation, name) for name in (*TEA_OBJECTS, "oven")}
    assert min(pixels.values()) >= 250, pixels


def object_top(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> float:
    """Height of the highest point of the body's geoms (their bounding boxes)."""
    geoms = np.flatnonzero(model.geom_bodyid == model.body(body).id)
    return max(data.geom_xpos[g, 2] + model.geom_aabb[g, 5] for g in geoms)


IK_STEP = 0.05  # s; with the speed limit below, at most 0.15 rad a joint per iteration
IK_ITERATIONS = 400


def solve_reach(model: mujoco.MjModel, tool: str, other: str, target: np.ndarray) -> np.ndarray:
    """Move ``tool`` from home to ``target`` pointing down, ``other`` holding its pose.

    Returns the reach task's final error (position, then rotation).
    """
    configuration = mink.Configuration(model)
    configuration.update_from_keyframe(HOME_KEY)
    reach = mink.FrameTask(tool, "site", position_cost=1.0, orientation_cost=1.0)
    reach.set_target(mink.SE3.from_rotation_and_translation(GRIPPER_DOWN, target))
    hold = mink.FrameTask(other, "site", position_cost=1.0, orientation_cost=1.0)
    hold.set_target_from_configuration(configuration)
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target_from_configuration(configuration)
    # A speed limit keeps each step short, so the solver follows a path from home instead of
    # jumping to a far branch of the arm's redundancy and stalling at a joint limit.
    speeds = {name: 3.0 for name in LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS}
    limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, speeds)]
    tasks = [reach, hold, posture]
    for _ in range(IK_ITERATIONS):
        velocity = mink.solve_ik(configuration, tasks, IK_STEP, "daqp", damping=1e-6, limits=limits)
        configuration.integrate_inplace(velocity, IK_STEP)
        error = reach.compute_error(configuration)
        if np.linalg.norm(error[:3]) < 0.001 and np.linalg.norm(error[3:]) < 0.01:
            break
    return reach.compute_error(configuration)


@pytest.mark.parametrize("arm", ["left", "right"])
def test_each_gripper_reaches_above_every_object(layout, arm):
    scene = layout
    tool, other = (LEFT_TOOL_SITE, RIGHT_TOOL_SITE)[:: 1 if arm == "left" else -1]
    data = mujoco.MjData(scene)
    tea_home(scene, data)
    misses = {}
    for name in TEA_OBJECTS:
        target = data.body(name).xpos.copy()
        target[2] = object_top(scene, data, name) + HOVER_HEIGHT
        error = solve_reach(scene, tool, other, target)
        position_error, rotation_error = np.linalg.norm(error[:3]), np.linalg.norm(error[3:])
        if position_error >= 0.005 or rotation_error >= 0.05:
            misses[name] = (round(position_error, 4), round(rotation_error, 3))
    assert not misses, f"{arm} gripper misses (position m, rotation rad): {misses}"
