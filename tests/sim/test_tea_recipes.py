"""Tea recipes that repeat sub-tasks (issue: repeated and recursive events): the recipe files, their
orders, the judge of an episode's counts, and the datasets they generate."""

import json

import pytest

from formats.errors import UserError
from sim.tasks.tea.recipes import COUNTABLE, available, load_recipe, parse_recipe
from sim.tasks.tea.task import PRECEDENCE, SUBTASKS, allowed_orders


def _recipe(**fields):
    return {"format": "tlfd-tea-recipe", "version": 1, "name": "mine", "before": [["turn_on_oven", "*"]], **fields}


def test_the_canonical_recipe_is_the_task_itself():
    canonical = load_recipe("canonical")
    assert canonical.is_canonical and canonical.steps == SUBTASKS and canonical.repeated == ()
    assert set(canonical.before) == set(PRECEDENCE)
    assert canonical.orders == allowed_orders()  # the same orders, in the same order: the same draws


def test_two_sugars_keeps_each_sugar_before_its_stir_in_every_order():
    recipe = load_recipe("two_sugars")
    assert {"canonical", "two_sugars", "double_stir"} <= set(available())
    assert recipe.counts["add_sugar"] == recipe.counts["stir"] == 2 and recipe.repeated == ("add_sugar", "stir")
    assert len(recipe.orders) > 1
    for order in recipe.orders:
        where = {step: i for i, step in enumerate(order)}
        assert where["add_sugar#1"] < where["stir#1"] < where["add_sugar#2"] < where["stir#2"]
        assert order[0] == "turn_on_oven" and order[-1] == "turn_off_oven"
        assert where["add_water"] < where["add_sugar#1"] and where["add_milk"] < where["stir#2"]
    assert recipe.allowed_next(["turn_on_oven", "add_water", "add_sugar#1"]) == ["add_teabag", "stir#1", "add_milk"]


def test_a_stir_too_few_or_a_sugar_too_many_or_out_of_order_fails_the_recipe():
    double = load_recipe("double_stir")
    once = {label: [float(i)] for i, label in enumerate(SUBTASKS)}
    ok, why = double.judge(once)
    assert not ok and "stir: 1 done" in why and "asks for 2" in why
    twice = {**once, "stir": [5.0, 5.5], "turn_off_oven": [6.0]}
    assert double.judge(twice) == (True, "")
    assert not double.judge({**twice, "add_sugar": [3.0, 3.2]})[0]  # a second spoonful it did not ask for
    late_milk = {**twice, "add_milk": [5.2]}  # the milk between the two stirs: the first stir came too early
    ok, why = double.judge(late_milk)
    assert not ok and "does not allow" in why


@pytest.mark.parametrize("fields, field", [
    ({"counts": {"add_honey": 2}}, "'counts'"),
    ({"counts": {"add_water": 2}}, "'counts'"),  # water does not count: it cannot repeat
    ({"counts": {"stir": 0}}, "'counts'"),
    ({"before": [["stir", "add_sugar"], ["add_sugar", "stir"]]}, "'before'"),  # a cycle: no order
    ({"before": [["stir#2", "add_milk"]]}, "'before'"),  # stir is done once here
    ({"steps": ["add_water"]}, "'steps'"),
    ({"before": [["*", "*"]]}, "'before'"),
])
def test_a_bad_recipe_is_one_line_naming_its_file_and_field(tmp_path, fields, field):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(_recipe(**fields)))
    with pytest.raises(UserError) as error:
        load_recipe(path)
    message = str(error.value)
    assert "\n" not in message and str(path) in message and field in message


def test_an_unknown_recipe_name_lists_the_known_ones():
    with pytest.raises(UserError, match="no recipe 'three_sugars'.*two_sugars"):
        load_recipe("three_sugars")


def test_only_counted_sub_tasks_may_repeat():
    assert set(COUNTABLE) == {"add_sugar", "stir"}
    recipe = parse_recipe(_recipe(counts={"add_sugar": 3}), "<test>")
    assert recipe.steps.count("add_sugar#3") == 1 and len(recipe.steps) == len(SUBTASKS) + 2


def test_the_effects_count_two_sugars_and_two_stirs_and_a_repeat_is_judged_by_its_new_effect():
    import numpy as np

    from sim.tasks.tea.world import TeaWorld

    world = TeaWorld(np.random.default_rng(0), np.random.default_rng(1), counts_repeats=True)
    world.arrange_done(["turn_on_oven", "add_water"])
    results = [world.run_skill(label) for label in ("add_sugar", "stir", "add_sugar", "stir")]
    assert [r.success for r in results] == [True] * 4, [r.reason for r in results]
    counts = world.task_occurrences()
    assert len(counts["add_sugar"]) == 2 and len(counts["stir"]) == 2
    # Each occurrence falls inside the skill that made it.
    for result, time in zip(results, [counts["add_sugar"][0], counts["stir"][0], counts["add_sugar"][1],
                                      counts["stir"][1]]):
        assert result.start_s <= time <= result.end_s


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generating_the_canonical_recipe_is_generating_without_one_byte_for_byte(tmp_path):
    from sim.tasks.tea.dataset import generate_tea

    small = dict(episodes=1, seed=4, width=16, height=16, subtasks=2, workers=1, progress=False, order="varied")
    generate_tea(tmp_path / "plain", **small)
    generate_tea(tmp_path / "canonical", recipe="canonical", **small)
    assert _files(tmp_path / "plain") == _files(tmp_path / "canonical")


def test_a_recipe_dataset_records_its_repeats_and_validates(tmp_path):
    from formats.dataset import read_dataset
    from sim.tasks.tea.dataset import generate_tea

    # Two spoonfuls first (the performed prefix), then the rest of the task in any allowed order.
    path = tmp_path / "sugars_first.json"
    path.write_text(json.dumps(_recipe(
        name="sugars_first", counts={"add_sugar": 2},
        steps=["add_sugar#1", "add_sugar#2", "turn_on_oven", "add_water", "add_teabag", "add_milk", "stir",
               "turn_off_oven"],
        before=[["add_sugar#2", "turn_on_oven"], ["turn_on_oven", "add_water"], ["add_water", "add_teabag"],
                ["add_water", "add_milk"], ["add_milk", "stir"], ["*", "turn_off_oven"]])))
    (meta,) = generate_tea(tmp_path / "data", 1, seed=2, width=16, height=16, subtasks=2, workers=1, progress=False,
                           recipe=path, order="canonical")
    assert meta["success"], meta["failure"] or meta.get("recipe_failure")
    assert meta["steps"] == ["add_sugar#1", "add_sugar#2"] and meta["effect_counts"]["add_sugar"] == 2
    header = json.loads((tmp_path / "data" / "dataset.json").read_text())
    assert header["may_repeat"] == ["add_sugar"] and header["recipe"]["name"] == "sugars_first"
    (episode,) = read_dataset(tmp_path / "data", task="tea").episodes
    assert [s.label for s in episode.segments] == ["add_sugar", "add_sugar"]
