"""The MJCF under sim/assets, file by file, as MuJoCo Menagerie checks its models.

Each robot file loads alone and each scene file loads alone; from its home keyframe each holds
still for a second; the files follow the project style guide's "MuJoCo Menagerie" conventions:
``<compiler angle="radian" autolimits="true"/>``, geoms in the default classes ``visual``
(group 2, no contact) or ``collision`` (group 3), a ``home`` keyframe whose ``ctrl`` holds the
actuated joints where ``qpos`` puts them, position actuators with a force range, and offscreen
buffer sizes in the scene files' ``<visual><global>``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import sim  # selects MUJOCO_GL before mujoco is imported
import mujoco

from sim.tasks.greeting import scene as greeting
from sim.tasks.tea import scene as tea

ASSETS = Path(sim.__file__).resolve().parent / "assets"

# Robot file -> the home key's name in the robot's own file.
ROBOTS = {
    "yumi/yumi.xml": "home",
    "nao/nao.xml": "home",
    "participant/participant.xml": "home",
}
# Scene file -> (the robot file it brings in, the prefix its names get there, its home key's name).
# The tea scene attaches YuMi with a prefix, and its keyframe comes along prefixed;
# sim.tasks.tea.scene renames it "home". The greeting scene includes NAO as it is.
SCENES = {
    "tea/scene.xml": ("yumi/yumi.xml", "yumi/", "yumi/home"),
    "greeting/scene.xml": ("nao/nao.xml", "", "home"),
}
HOLD_STEPS = 500  # one second at the 2 ms timestep
FREE_BODY_DRIFT_M = 0.005
JOINT_DRIFT_RAD = 0.02


def _load(path: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(ASSETS / path))


def _hold_home(model: mujoco.MjModel, key: str) -> tuple[mujoco.MjData, np.ndarray]:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
    mujoco.mj_forward(model, data)
    start = data.qpos.copy()
    for _ in range(HOLD_STEPS):
        mujoco.mj_step(model, data)
    return data, start


def _class_tree(root: ET.Element) -> dict[str, str | None]:
    """Each default class of an MJCF file -> its parent class (None for ``main``)."""
    parents: dict[str, str | None] = {}

    def walk(element: ET.Element, parent: str | None) -> None:
        name = element.get("class", "main")
        parents[name] = parent
        for child in element.findall("default"):
            walk(child, name)

    for top in root.findall("default"):
        walk(top, None)
    return parents


def _descends_from(name: str, ancestor: str, parents: dict[str, str | None]) -> bool:
    while name is not None:
        if name == ancestor:
            return True
        name = parents.get(name)
    return False


def test_the_asset_tree_is_one_folder_per_robot_and_scene():
    files = sorted(str(p.relative_to(ASSETS)) for p in ASSETS.rglob("*.xml"))
    assert files == sorted([*ROBOTS, *SCENES])


@pytest.mark.parametrize("path", [*ROBOTS, *SCENES])
def test_compiler_uses_radians_and_autolimits(path):
    compiler = ET.parse(ASSETS / path).getroot().find("compiler")
    assert compiler is not None, f"{path} has no <compiler>"
    assert compiler.get("angle") == "radian" and compiler.get("autolimits") == "true"


@pytest.mark.parametrize("path", ROBOTS)
def test_robot_geoms_are_visual_or_collision(path):
    parents = _class_tree(ET.parse(ASSETS / path).getroot())
    assert "visual" in parents and "collision" in parents
    spec = mujoco.MjSpec.from_file(str(ASSETS / path))
    model = spec.compile()
    assert len(spec.geoms) == model.ngeom
    kinds = {"visual": 0, "collision": 0}
    # spec.geoms and the model's geoms are in the same order: world geoms, then body by body.
    for geom_id, geom in enumerate(spec.geoms):
        name = geom.classname.name
        if _descends_from(name, "visual", parents):
            kinds["visual"] += 1
            assert model.geom_group[geom_id] == 2, f"{path}: visual geom {geom_id} ({name}) not in group 2"
            assert model.geom_contype[geom_id] == 0 and model.geom_conaffinity[geom_id] == 0, (
                f"{path}: visual geom {geom_id} ({name}) collides"
            )
        elif _descends_from(name, "collision", parents):
            kinds["collision"] += 1
            assert model.geom_group[geom_id] == 3, f"{path}: collision geom {geom_id} ({name}) not in group 3"
            assert model.geom_contype[geom_id] or model.geom_conaffinity[geom_id], (
                f"{path}: collision geom {geom_id} ({name}) collides with nothing"
            )
        else:
            pytest.fail(f"{path}: geom {geom_id} has class {name!r}, neither visual nor collision")
    assert kinds["visual"] and kinds["collision"], kinds


@pytest.mark.parametrize("path", ROBOTS)
def test_robot_home_key_and_position_servos(path):
    model = _load(path)
    key = model.key(ROBOTS[path])
    assert key.qpos.shape == (model.nq,) and key.ctrl.shape == (model.nu,)
    assert model.nu > 0
    for actuator in range(model.nu):
        name = model.actuator(actuator).name
        # A position servo: gain kp on ctrl, bias -kp on the joint's position.
        assert model.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_biasprm[actuator, 1] == -model.actuator_gainprm[actuator, 0], name
        assert model.actuator_forcelimited[actuator] and model.actuator_forcerange[actuator, 1] > 0, (
            f"{path}: actuator {name} has no force range"
        )
        joint = model.actuator_trnid[actuator, 0]
        assert model.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_JOINT
        assert key.ctrl[actuator] == pytest.approx(key.qpos[model.jnt_qposadr[joint]]), name


@pytest.mark.parametrize("path", [*ROBOTS, *SCENES])
def test_holds_still_for_a_second_from_home(path):
    model = _load(path)
    key = ROBOTS[path] if path in ROBOTS else SCENES[path][2]
    data, start = _hold_home(model, key)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    warnings = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}
    assert not warnings, warnings
    for joint in range(model.njnt):
        address = model.jnt_qposadr[joint]
        name = model.joint(joint).name
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
            drift = np.linalg.norm(data.qpos[address:address + 3] - start[address:address + 3])
            assert drift < FREE_BODY_DRIFT_M, f"{path}: free body {name} moved {drift:.4f} m"
        else:
            drift = abs(data.qpos[address] - start[address])
            assert drift < JOINT_DRIFT_RAD, f"{path}: joint {name} moved {drift:.4f}"


@pytest.mark.parametrize("path", SCENES)
def test_scene_brings_in_its_robot_with_floor_lights_cameras_and_buffer(path):
    robot_path, prefix, key = SCENES[path]
    scene, robot = _load(path), _load(robot_path)
    for body in range(1, robot.nbody):
        scene.body(prefix + robot.body(body).name)
    for actuator in range(robot.nu):
        scene.actuator(prefix + robot.actuator(actuator).name)
    # The scene's home key is the robot's, with the rest of the scene at its reference pose.
    home, robot_home = scene.key(key), robot.key(ROBOTS[robot_path])
    for joint in range(robot.njnt):
        address = scene.jnt_qposadr[scene.joint(prefix + robot.joint(joint).name).id]
        assert home.qpos[address] == robot_home.qpos[robot.jnt_qposadr[joint]]
    assert scene.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert scene.nlight >= 1 and scene.ncam >= 1
    visual = ET.parse(ASSETS / path).getroot().find("visual/global")
    assert visual is not None and visual.get("offwidth") and visual.get("offheight")
    assert (scene.vis.global_.offwidth, scene.vis.global_.offheight) == (1280, 960)


def test_scene_cameras_are_the_ones_the_code_names():
    tea_scene, greeting_scene = _load("tea/scene.xml"), _load("greeting/scene.xml")
    for camera in tea.CAMERAS:
        tea_scene.camera(camera)
    for camera in greeting.CAMERAS:
        greeting_scene.camera(camera)


def test_tea_dimensions_in_the_code_match_the_file():
    model = _load("tea/scene.xml")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = model.geom("table_top")
    assert top.pos[2] + top.size[2] == pytest.approx(tea.TABLE_HEIGHT)
    assert model.site("robot_mount").pos[2] == pytest.approx(tea.TABLE_HEIGHT)
    assert data.body(tea.ROBOT_PREFIX + "torso").xpos[2] == pytest.approx(tea.TABLE_HEIGHT)


def test_greeting_dimensions_in_the_code_match_the_file():
    model = _load("greeting/scene.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    top = model.geom("table_top")
    assert top.pos[2] + top.size[2] == pytest.approx(greeting.TABLE_HEIGHT_M)
    assert model.geom("floor").size[0] == greeting.ROOM_HALF_SIZE_M
    back = model.geom("back_wall")
    assert back.pos[0] - back.size[0] == pytest.approx(greeting.BACK_WALL_X_M)
    # NAO's soles float just clear of the table top (2.1 mm at home): the lowest point of its geoms.
    robot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]
    gap = min(_lowest_point(model, data, g) for g in robot_geoms) - greeting.TABLE_HEIGHT_M
    assert greeting.ROBOT_SOLE_GAP_M <= gap < 0.005
    assert data.ncon == 0, "at home the robot touches nothing"


def _lowest_point(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    """The lowest z of a box geom (the soles are boxes); other geoms report their centre's z."""
    if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_BOX:
        return float(data.geom_xpos[geom, 2])
    rotation = data.geom_xmat[geom].reshape(3, 3)
    return float(data.geom_xpos[geom, 2] - np.abs(rotation[2]) @ model.geom_size[geom])


def test_participant_seat_is_a_named_frame_the_code_moves():
    spec = mujoco.MjSpec.from_file(str(ASSETS / "greeting/scene.xml"))
    seat = spec.frame(greeting.PARTICIPANT_SEAT_FRAME)
    nominal = greeting.GreetingLayout()
    np.testing.assert_allclose(seat.pos, [nominal.participant_distance_m, nominal.participant_lateral_m, 0.0])
    spec.light(greeting.CEILING_LIGHT)
