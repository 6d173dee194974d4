"""The tea skills: keyframe files load and validate, each skill achieves its effect in the task
state from randomised layouts and allowed starting states, whole episodes succeed and the task
state's timeline agrees with the skills' spans. Seeds are fixed; tolerances come from measurement
(tracking error: mean 2-8 mm, max up to 50 mm while the pitcher swings)."""

import json

import numpy as np
import pytest

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
from sim.tasks.tea.keyframes import FORMAT, SKILLS_DIR, load_skill, load_trajectory
from sim.tasks.tea.task import CANONICAL_ORDER, SUBTASKS, allowed_orders
from sim.tasks.tea.scene import held_body
from sim.tasks.tea.world import RECOVER, SkillStyle, TeaWorld

FAST_STARTS = 1  # in CI; with `-m slow` the other starts make 10 per skill
SLOW_STARTS = 10
MEAN_TRACKING_ERROR = 0.015  # m; measured 2-8 mm
MAX_TRACKING_ERROR = 0.07  # m; measured up to 48 mm


def random_start(label: str, seed: int) -> tuple[TeaWorld, tuple[str, ...], SkillStyle]:
    """A randomised layout, an allowed order's sub-tasks before ``label`` arranged done, a style."""
    rng = np.random.default_rng(1000 + seed)
    orders = allowed_orders()
    order = orders[int(rng.integers(len(orders)))]
    done = order[: order.index(label)]
    world = TeaWorld(np.random.default_rng(seed), rng)
    world.arrange_done(done)
    style = SkillStyle(speed=float(rng.uniform(0.8, 1.25)), tremor_m=float(rng.uniform(0.0, 0.002)))
    return world, done, style


def check_skill(world: TeaWorld, label: str, done: tuple[str, ...], style: SkillStyle = SkillStyle()) -> None:
    result = world.run_skill(label, style)
    assert result.success, f"{label}: {result.reason}"
    assert result.reason == ""
    state, timeline = world.task_state(), world.task_timeline()
    assert state[label]
    assert result.start_s <= timeline[label] <= result.end_s, (label, timeline[label], result)
    untouched = [s for s in SUBTASKS if s not in done and s != label]
    assert not any(state[s] for s in untouched), {s: state[s] for s in untouched}
    assert result.tracking_error_mean_m < MEAN_TRACKING_ERROR, result
    assert result.tracking_error_max_m < MAX_TRACKING_ERROR, result


def test_every_skill_file_loads_and_lasts_about_fifteen_seconds():
    durations = {label: load_skill(label).duration() for label in SUBTASKS}
    assert all(10.0 <= d <= 25.0 for d in durations.values()), durations
    assert 100.0 <= sum(durations.values()) <= 140.0, durations
    assert load_skill("add_water").arms == ("left", "right")  # one hand holds the cup while the other pours
    assert load_skill("add_water").duration(speed=1.25) == pytest.approx(durations["add_water"] / 1.25)


@pytest.mark.parametrize("change, message", [
    (lambda doc: doc.update(format="other"), "expected format"),
    (lambda doc: doc["keyframes"][0].update(arm="middle"), "field 'arm'"),
    (lambda doc: doc["keyframes"][0].update(quat=[1, 1, 0, 0]), "unit quaternion"),
    (lambda doc: doc["keyframes"][0].update(duration=0), "field 'duration'"),
    (lambda doc: doc["keyframes"][0].update(frame="home", gripper="closed"), "cannot be grasped"),
    (lambda doc: doc["keyframes"].pop(), "must end at frame 'home'"),
    (lambda doc: doc["keyframes"][1].update(with_previous=True), "still moving"),
])
def test_loader_rejects_malformed_files(tmp_path, change, message):
    doc = json.loads((SKILLS_DIR / "turn_on_oven.json").read_text())
    assert doc["format"] == FORMAT
    change(doc)
    path = tmp_path / "turn_on_oven.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=message):
        load_trajectory(path, "turn_on_oven")


def test_world_holds_still_and_nothing_is_done_at_the_start():
    world = TeaWorld()
    world.idle(1.0)
    assert not any(world.task_state().values())
    assert max(world.tracking_error().values()) < 0.005
    poses = world.gripper_poses()
    assert poses["left"]["target"].shape == (4, 4) and poses["right"]["actual"].shape == (4, 4)
    assert len(world.object_poses()["cup"]) == 7
    with pytest.raises(ValueError, match="unknown skill"):
        world.start_skill("make_coffee")


def test_out_of_reach_object_fails_at_once_with_a_reason():
    world = TeaWorld()
    world.data.joint("teabag").qpos[:3] = [1.1, 0.0, 0.75]  # far beyond either arm
    world.start_skill("add_teabag")
    assert not world.skill_running
    result = world.skill_result()
    assert not result.success and "out of reach" in result.reason and result.end_s == result.start_s


def test_tipped_object_fails_its_precondition():
    world = TeaWorld()
    world.data.joint("milk_jug").qpos[3:] = [np.cos(0.4), np.sin(0.4), 0.0, 0.0]  # leaning 46 deg
    result = world.run_skill("add_milk")
    assert not result.success and "leans" in result.reason


@pytest.mark.parametrize("seed", range(FAST_STARTS))
@pytest.mark.parametrize("label", SUBTASKS)
def test_skill_achieves_its_effect(label, seed):
    world, done, style = random_start(label, seed)
    check_skill(world, label, done, style)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(FAST_STARTS, SLOW_STARTS))
@pytest.mark.parametrize("label", SUBTASKS)
def test_skill_achieves_its_effect_from_more_starts(label, seed):
    world, done, style = random_start(label, seed)
    check_skill(world, label, done, style)


def run_episode(order: tuple[str, ...], seed: int) -> None:
    world = TeaWorld(np.random.default_rng(seed), np.random.default_rng(seed))
    spans = {}
    for i, label in enumerate(order):
        check_skill(world, label, order[:i])
        result = world.skill_result()
        lit = world.model.geom_rgba[world.model.geom("oven_indicator").id, 0] > 0.9
        assert lit == (label != "turn_off_oven")
        spans[label] = (result.start_s, result.end_s)
        world.idle(0.5)
    assert all(world.task_state().values())
    timeline = world.task_timeline()
    assert sorted(timeline, key=timeline.get) == list(order)
    for label, (start, end) in spans.items():
        assert start <= timeline[label] <= end


# slow (about 40 s): every skill is checked on its own above, and the tea dataset tests run whole episodes.
@pytest.mark.slow
def test_full_canonical_episode():
    """About 50 s on 2 loaded cores: kept in CI as the one end-to-end check."""
    run_episode(CANONICAL_ORDER, seed=11)


@pytest.mark.slow
def test_full_varied_episode():
    order = ("turn_on_oven", "add_water", "add_milk", "add_sugar", "add_teabag", "stir", "turn_off_oven")
    assert order in allowed_orders()
    run_episode(order, seed=12)


def test_a_held_body_leaves_the_fingers_alone_and_keeps_its_other_contacts():
    """While a weld holds the knob, the fingers neither touch it nor close into it; released, they touch again."""
    world = TeaWorld(np.random.default_rng(2), np.random.default_rng(2))
    model, data = world.model, world.data
    knob = model.body("oven_knob").id
    fingers = {g for arm in ("left", "right") for i in (1, 2)
               for g in np.flatnonzero(model.geom_bodyid == model.body(f"yumi/{arm}_finger_{i}").id)}
    knob_geoms = [g for g in np.flatnonzero(model.geom_bodyid == knob) if model.geom_contype[g]]
    free_bits = model.geom_contype[knob_geoms].copy()
    held_ticks, opening_while_held = 0, []
    world.start_skill("turn_on_oven")
    while world.skill_running:
        world.step()
        if held_body(model, data, "right") == "oven_knob":
            held_ticks += 1
            pairs = {(c.geom1, c.geom2) for c in data.contact[:data.ncon]}
            assert not any({a, b} & fingers and {a, b} & set(knob_geoms) for a, b in pairs)
            opening_while_held.append(float(data.joint("yumi/right_finger_1").qpos[0]))
    assert held_ticks > 250 and world.skill_result().success
    assert min(opening_while_held) > max(opening_while_held) - 0.002  # the fingers hold their opening
    assert (model.geom_contype[knob_geoms] == free_bits).all()  # released: the fingers' bit is back


def test_the_servos_get_each_ticks_interpolated_command_also_after_a_grasp_edits_the_interval():
    """The rows an interval computes once are its ``commands_at`` of each tick's end, to the bit;
    a grasp keeps the gripper's servo at its opening mid-interval, and the rows follow that edit."""
    world = TeaWorld(np.random.default_rng(3), np.random.default_rng(3))
    world.start_skill("turn_on_oven")
    ticks, edited = 0, 0
    while world.skill_running:
        held = held_body(world.model, world.data, "right")
        world.step()
        if not world.skill_running:
            break  # the finished skill holds its servos with a new interval
        ticks += 1
        edited += held is None and held_body(world.model, world.data, "right") is not None
        wanted = world._interval.commands_at(world._share(world._tick))
        assert np.array_equal(world.data.ctrl[world._actuators], wanted), world._tick
    assert ticks > 1000 and edited == 1  # the knob was grasped once, mid-skill
    assert world.skill_result().success


def test_a_skill_that_fails_midway_stops_there_and_the_next_one_runs():
    world = TeaWorld()
    world.start_skill("add_teabag")
    world.step()
    world.data.joint("teabag").qpos[:3] = [0.0, -0.3, 0.8]  # taken away: the fingers close on nothing
    while world.skill_running:
        world.step()
    result = world.skill_result()
    assert not result.success and "grasp failed" in result.reason and result.end_s > result.start_s
    world.idle(0.5)
    check_skill(world, "turn_on_oven", ())


def test_an_injected_grasp_slip_fails_the_grasp_and_the_same_skill_then_runs_from_where_it_stopped():
    # `tlfd rollout tea --grasp-slip P`: the fault that measures recovery. After it the arm stands by
    # the teabag with empty fingers; trying the same skill again from there must be able to succeed.
    world = TeaWorld(grasp_slip=1.0)
    result = world.run_skill("add_teabag")
    assert not result.success and "slipped" in result.reason and result.end_s > result.start_s
    assert not world.task_state()["add_teabag"]
    assert all(held_body(world.model, world.data, arm) is None for arm in ("left", "right"))
    world.grasp_slip = 0.0
    world.idle(0.5)
    check_skill(world, "add_teabag", ())
    with pytest.raises(ValueError, match="grasp_slip"):
        TeaWorld(grasp_slip=1.5)


def at_rest(world: TeaWorld) -> bool:
    return all(np.allclose(world.tracker.arm_q(arm), world.tracker.home_arm_q(arm), atol=0.02)
               for arm in ("left", "right"))


def test_recovery_after_a_slip_lets_go_of_what_the_other_hand_holds_and_the_skill_then_succeeds():
    # add_water's left hand holds the cup when the right's pitcher grasp slips (fault stream 0 at
    # p 0.5 draws 0.64 for the cup, then 0.27 for the pitcher). Without recovery the next skill fails
    # its precondition ("the left gripper still holds the cup"); the recovery opens the right hand,
    # lets go of the cup where it stands and takes both arms back to rest.
    world = TeaWorld(np.random.default_rng(3), np.random.default_rng(0), grasp_slip=0.5,
                     fault_rng=np.random.default_rng(0))
    assert not world.start_recovery()  # at rest, nothing held: nothing to do
    result = world.run_skill("add_water")
    assert not result.success and "'grip the pitcher'" in result.reason and "slipped" in result.reason
    assert held_body(world.model, world.data, "left") == "cup"
    cup = world.data.body("cup").xpos.copy()
    assert world.start_recovery()
    with pytest.raises(RuntimeError, match="still running"):
        world.start_skill("add_water")
    while world.skill_running:
        world.step()
    recovery = world.skill_result()
    assert recovery.label == RECOVER and recovery.success, recovery.reason
    assert recovery.start_s == result.end_s and recovery.end_s - recovery.start_s > 3.0
    assert all(held_body(world.model, world.data, arm) is None for arm in ("left", "right")) and at_rest(world)
    assert np.linalg.norm(world.data.body("cup").xpos - cup) < 0.005
    world.grasp_slip = 0.0
    check_skill(world, "add_water", ())


def test_recovery_carries_a_lifted_object_back_to_where_it_was_grasped():
    # add_milk stopped 6 s in (an executor's stop), the jug lifted 9 cm and moved 5 cm: the recovery
    # carries it back level, sets it down where it was grasped (measured within 2 mm), lets go and
    # goes back to rest; add_milk then runs from the start and pours.
    world = TeaWorld(np.random.default_rng(3), np.random.default_rng(0))
    jug = world.data.body("milk_jug").xpos.copy()
    world.start_skill("add_milk")
    while world.t < 6.0:
        world.step()
    assert world.data.body("milk_jug").xpos[2] - jug[2] > 0.05
    world.abort_skill("stopped by the executor")
    stopped = world.skill_result()
    assert not stopped.success and stopped.reason == "stopped by the executor"
    assert held_body(world.model, world.data, "left") == "milk_jug"
    with pytest.raises(RuntimeError, match="no skill"):
        world.abort_skill("again")
    assert world.start_recovery()
    while world.skill_running:
        world.step()
    recovery = world.skill_result()
    assert recovery.success, recovery.reason
    assert recovery.tracking_error_max_m < MAX_TRACKING_ERROR and recovery.tracking_error_mean_m < MEAN_TRACKING_ERROR
    assert np.linalg.norm(world.data.body("milk_jug").xpos - jug) < 0.006
    assert world.data.body("milk_jug").xmat[8] > np.cos(0.1)  # upright
    assert held_body(world.model, world.data, "left") is None and at_rest(world)
    check_skill(world, "add_milk", ())
