"""The greeting scene: the NAO-like robot, the participant and their composition."""

import numpy as np
import pytest

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco
from sim.rendering import SceneRenderer, body_pixel_count
from sim.tasks.greeting import scene as gs

# Measured at 640x480 in the nominal layout (full look): the head ~9,400-10,500 pixels, a resting
# hand ~2,100, the waving hand ~1,900. The thresholds leave a factor of about three.
MIN_FACE_PIXELS = 3000
MIN_HAND_PIXELS = 500


def _at_home(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return gs.build_greeting_spec().compile()


@pytest.fixture(scope="module")
def head_renderer(scene):
    with SceneRenderer(scene, 640, 480, preset="fast") as renderer:
        yield renderer


@pytest.mark.parametrize(
    "build",
    [
        lambda: gs.load_nao_spec(),
        lambda: gs.load_participant_spec(),
        lambda: gs.build_greeting_spec(),
        lambda: gs.build_greeting_spec(np.random.default_rng(7)),
    ],
    ids=["nao", "participant", "scene", "scene_seed7"],
)
def test_home_is_stable_for_two_seconds(build):
    model = build().compile()
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    data = _at_home(model)
    home = data.qpos.copy()
    for _ in range(1000):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.abs(data.qpos - home).max() < 0.01


def test_scene_names_and_home_keyframe(scene):
    cameras = {scene.camera(i).name for i in range(scene.ncam)}
    assert set(gs.CAMERAS) <= cameras
    for joint in gs.ROBOT_JOINTS + gs.PARTICIPANT_JOINTS:
        scene.joint(joint)
    actuators = [scene.actuator(i).name for i in range(scene.nu)]
    assert actuators == list(gs.ROBOT_ACTUATORS + gs.PARTICIPANT_ACTUATORS)
    for body in (gs.ROBOT_HEAD_BODY, gs.PARTICIPANT_HEAD_BODY, gs.PARTICIPANT_RIGHT_HAND_BODY,
                 gs.PARTICIPANT_LEFT_HAND_BODY):
        scene.body(body)
    assert scene.geom(gs.PARTICIPANT_FACE_GEOM).bodyid[0] == scene.body(gs.PARTICIPANT_HEAD_BODY).id
    assert (scene.vis.global_.offwidth, scene.vis.global_.offheight) == (1280, 960)

    # Every servo's home target is its joint's home angle.
    home = scene.key("home")
    for actuator in range(scene.nu):
        qposadr = scene.jnt_qposadr[scene.actuator_trnid[actuator, 0]]
        assert home.ctrl[actuator] == pytest.approx(home.qpos[qposadr])
    participant_home = gs.load_participant_spec().compile().key("home").qpos
    arms = [scene.joint(name).qposadr[0] for name in gs.PARTICIPANT_JOINTS[2:]]
    np.testing.assert_allclose(home.qpos[arms], participant_home[2:])


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_participant_looks_at_the_robot_at_home(seed):
    model = gs.build_greeting_spec(None if seed is None else np.random.default_rng(seed)).compile()
    data = _at_home(model)
    eyes = sum(data.geom(gs.PARTICIPANT_PREFIX + f"{side}_eye").xpos for side in ("left", "right")) / 2
    to_camera = data.cam(gs.HEAD_CAMERA).xpos - eyes
    facing = data.body(gs.PARTICIPANT_HEAD_BODY).xmat.reshape(3, 3)[:, 0]
    angle = np.arccos(facing @ to_camera / np.linalg.norm(to_camera))
    assert angle < np.radians(5)


def test_face_and_hands_are_visible_from_the_head_camera(scene, head_renderer):
    data = _at_home(scene)
    segmentation = head_renderer.segmentation(data, gs.HEAD_CAMERA)
    assert body_pixel_count(scene, segmentation, gs.PARTICIPANT_HEAD_BODY) >= MIN_FACE_PIXELS
    assert body_pixel_count(scene, segmentation, gs.PARTICIPANT_RIGHT_HAND_BODY) >= MIN_HAND_PIXELS
    assert body_pixel_count(scene, segmentation, gs.PARTICIPANT_LEFT_HAND_BODY) >= MIN_HAND_PIXELS


def test_waving_hand_is_visible_from_the_head_camera(scene, head_renderer):
    data = _at_home(scene)
    resting_hand = data.body(gs.PARTICIPANT_RIGHT_HAND_BODY).xpos.copy()
    gs.apply_pose(scene, data, gs.WAVE_POSE)
    for _ in range(250):  # the servos hold the pose
        mujoco.mj_step(scene, data)
    waving_hand = data.body(gs.PARTICIPANT_RIGHT_HAND_BODY).xpos
    assert waving_hand[2] > resting_hand[2] + 0.25
    assert waving_hand[2] > data.body(gs.PARTICIPANT_HEAD_BODY).xpos[2]
    segmentation = head_renderer.segmentation(data, gs.HEAD_CAMERA)
    assert body_pixel_count(scene, segmentation, gs.PARTICIPANT_RIGHT_HAND_BODY) >= MIN_HAND_PIXELS
    assert body_pixel_count(scene, segmentation, gs.PARTICIPANT_HEAD_BODY) >= MIN_FACE_PIXELS


@pytest.mark.parametrize("seed", range(4))
def test_face_stays_in_view_in_random_layouts(seed):
    model = gs.build_greeting_spec(np.random.default_rng(seed)).compile()
    data = _at_home(model)
    with SceneRenderer(model, 224, 224, preset="fast") as renderer:
        segmentation = renderer.segmentation(data, gs.HEAD_CAMERA)
    # 224x224 holds ~1/6 of the pixels of 640x480 (and a narrower view: 4:3 becomes 1:1).
    assert body_pixel_count(model, segmentation, gs.PARTICIPANT_HEAD_BODY) >= MIN_FACE_PIXELS / 6


def _shirt_colour_and_head_height(appearance: gs.ParticipantAppearance) -> tuple[np.ndarray, float]:
    model = gs.build_greeting_spec(appearance=appearance).compile()
    data = _at_home(model)
    with SceneRenderer(model, 320, 240, preset="fast") as renderer:
        rgb = renderer.rgb(data, gs.HEAD_CAMERA)
        segmentation = renderer.segmentation(data, gs.HEAD_CAMERA)
    torso = (segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & (
        segmentation[..., 0] == model.geom(gs.PARTICIPANT_PREFIX + "torso").id
    )
    assert torso.sum() > 500
    return rgb[torso].mean(axis=0), float(data.body(gs.PARTICIPANT_HEAD_BODY).xpos[2])


def test_appearance_sets_colours_and_height():
    red = gs.ParticipantAppearance(shirt_rgba=(0.9, 0.1, 0.1, 1.0), height_m=1.1)
    blue = gs.ParticipantAppearance(shirt_rgba=(0.1, 0.2, 0.9, 1.0), height_m=1.4)
    red_shirt, short_head = _shirt_colour_and_head_height(red)
    blue_shirt, tall_head = _shirt_colour_and_head_height(blue)
    assert red_shirt[0] > red_shirt[2] + 60
    assert blue_shirt[2] > blue_shirt[0] + 60
    # Heights scale about the floor: the head's height is proportional to the child's.
    assert tall_head / short_head == pytest.approx(1.4 / 1.1, rel=1e-6)

    spec = gs.load_participant_spec(gs.ParticipantAppearance(skin_rgba=(0.3, 0.2, 0.15, 1.0)))
    np.testing.assert_allclose(spec.compile().mat("skin").rgba, [0.3, 0.2, 0.15, 1.0], rtol=1e-6)


def test_appearance_rejects_bad_values():
    with pytest.raises(ValueError, match="shirt_rgba"):
        gs.ParticipantAppearance(shirt_rgba=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="height_m"):
        gs.ParticipantAppearance(height_m=3.0)


def test_randomisation_comes_from_the_generator_only():
    first = gs.sample_layout(np.random.default_rng(3))
    np.random.seed(0)  # global state must not matter
    assert gs.sample_layout(np.random.default_rng(3)) == first
    assert gs.sample_layout(np.random.default_rng(4)) != first
    for seed in range(20):
        layout = gs.sample_layout(np.random.default_rng(seed))
        assert gs.DISTANCE_RANGE_M[0] <= layout.participant_distance_m <= gs.DISTANCE_RANGE_M[1]
        assert gs.HEIGHT_RANGE_M[0] <= layout.appearance.height_m <= gs.HEIGHT_RANGE_M[1]

    a = gs.build_greeting_spec(np.random.default_rng(5)).compile()
    b = gs.build_greeting_spec(np.random.default_rng(5)).compile()
    np.testing.assert_array_equal(a.key("home").qpos, b.key("home").qpos)
    np.testing.assert_array_equal(a.geom_size, b.geom_size)
    # An explicit appearance leaves the rest of a seeded layout as drawn.
    c = gs.build_greeting_spec(np.random.default_rng(5), appearance=gs.ParticipantAppearance()).compile()
    np.testing.assert_array_equal(a.light_pos, c.light_pos)
    seat = gs.PARTICIPANT_BASE_BODY
    np.testing.assert_array_equal(a.body(seat).pos[:2], c.body(seat).pos[:2])
