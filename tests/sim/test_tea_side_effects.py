"""A skill acts on its own objects only: placements where an earlier version of a skill turned
the oven knob, knocked the milk jug over or reported a reachable pose as out of reach.

The placements are the layouts of tea rollout episodes (``tlfd rollout tea --seed 0``) that
failed in the 100-episode oracle run before the skills were fixed: episode 5 (the pitcher,
pouring, brushed the knob back to off), 17, 43 and 94 (the reach check jumped from pose to
pose and stuck at a joint limit: "9 to 11 cm out of reach"), 69 and 89 (the scooping
spoon's handle swept the milk jug over: layouts with the jug in the scoop's sweep are now drawn
again, and episode 89's placement is a new one). One more is from a learned rollout (seed 9401,
episode 85), where the reach check's look-ahead stalled by chance."""

import numpy as np
import pytest

import sim  # noqa: F401  (selects MUJOCO_GL before mujoco is imported)
import mujoco
from execution.rollout import rollout_seeds
from sim.tasks.tea.effects import EffectParameters
from sim.tasks.tea.scene import build_tea_spec, scoop_blocked
from sim.tasks.tea.task import CANONICAL_ORDER
from sim.tasks.tea.world import TeaWorld, _trajectory


def rollout_layout(index: int) -> TeaWorld:
    """The world of tea rollout episode ``index`` (seed 0): its placement and its randomness."""
    layout, world, _observer = rollout_seeds(0, 100)[index].spawn(3)
    return TeaWorld(np.random.default_rng(layout), np.random.default_rng(world))


def lean_deg(world: TeaWorld, body: str) -> float:
    return float(np.degrees(np.arccos(np.clip(world.data.body(body).xmat[8], -1.0, 1.0))))


def test_reach_check_follows_the_path_so_a_reachable_skill_starts():
    world = rollout_layout(94)
    assert world.run_skill("turn_on_oven").success  # leaves the right arm's posture the check starts from
    world.start_skill("add_water")
    assert world.skill_running, world.skill_result().reason


def test_reach_check_looks_closer_before_calling_a_pose_near_the_body_out_of_reach():
    # Episode 57 of the 100-episode oracle run after the fixes above: the milk jug near the
    # robot's centre; the quick check stalled 1.5 cm short of the first keyframe, then "9.4 cm".
    world = rollout_layout(57)
    world.arrange_done(("turn_on_oven", "add_water", "add_teabag", "add_sugar"))
    world.start_skill("add_milk")
    assert world.skill_running, world.skill_result().reason


def test_reach_check_has_the_trackers_own_steps_as_its_last_word():
    # There both look-ahead checks stalled 9.4 cm short of the milk jug's handle; fresh, the same
    # checks passed. The policy chose add_milk 245 times until the time limit.
    layout, world_seq, _observer = rollout_seeds(9401, 100)[85].spawn(3)
    world = TeaWorld(np.random.default_rng(layout), np.random.default_rng(world_seq))
    for label in ("turn_on_oven", "add_water"):  # they leave the arms at rest, give or take an ulp
        assert world.run_skill(label).success
    segments = world._resolve(_trajectory("add_milk"), 1.0)["left"]
    fine = world.tracker.reach_error("left", [s.pose_to for s in segments], iterations=200, waypoints=20,
                                     waypoint_iterations=10)
    assert max(error[0] for error in fine) > 0.05  # the premise: the look-ahead stalls from here
    assert max(error[0] for error in world._follow_errors("left", segments)) < 0.005
    world.start_skill("add_milk")
    assert world.skill_running, world.skill_result().reason
    world.data.joint("milk_jug").qpos[:3] = [1.1, 0.0, 0.75]  # out of reach: the dry run says so too
    mujoco.mj_forward(world.model, world.data)
    far = world._resolve(_trajectory("add_milk"), 1.0)["left"]
    assert max(error[0] for error in world._follow_errors("left", far)) > 0.2


def test_pouring_leaves_the_oven_knob_where_it_was():
    world = rollout_layout(5)
    world.arrange_done(("turn_on_oven",))
    before = float(world.data.joint("oven_knob").qpos[0])
    assert before > EffectParameters().knob_on
    result = world.run_skill("add_water")
    assert result.success, result.reason
    assert abs(float(world.data.joint("oven_knob").qpos[0]) - before) < 0.05
    assert world.task_state()["turn_on_oven"] and not world.task_state()["turn_off_oven"]


def test_scooping_sugar_leaves_the_milk_jug_standing():
    world = rollout_layout(89)
    world.arrange_done(("turn_on_oven", "add_water", "add_teabag"))
    result = world.run_skill("add_sugar")
    assert result.success, result.reason
    assert lean_deg(world, "milk_jug") < 5.0


def test_layouts_keep_the_milk_jug_out_of_the_scoops_sweep():
    blocked = [scoop_blocked(np.array([0.24 + dx, 0.13 + dy]), np.array([0.38, 0.2]))
               for dx in (-0.03, 0.0, 0.03) for dy in (-0.03, 0.0, 0.03)]
    assert any(blocked) and not all(blocked), "the rule excludes part of the ranges, not all of them"
    for seed in range(40):
        model = build_tea_spec(np.random.default_rng(seed)).compile()
        jug, bowl = (model.body(name).pos for name in ("milk_jug", "sugar_bowl"))
        assert not scoop_blocked(jug, bowl), seed


@pytest.mark.slow
@pytest.mark.parametrize("index", [5, 17, 69, 89])
def test_canonical_episode_succeeds_where_it_once_failed(index):
    world = rollout_layout(index)
    for label in CANONICAL_ORDER:
        result = world.run_skill(label)
        assert result.success, f"{label}: {result.reason}"
        world.idle(0.5)
    timeline = world.task_timeline()
    assert sorted(timeline, key=timeline.get) == list(CANONICAL_ORDER)
