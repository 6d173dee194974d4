"""A tea rollout of a recipe that repeats sub-tasks is judged by the recipe: every count, in order."""

import numpy as np

from execution.tasks.tea import TeaSession
from sim.tasks.tea.recipes import load_recipe


def _session(recipe):
    return TeaSession(np.random.default_rng(1), np.random.default_rng(2), 10, 10, render=False,
                      stop_on_failure=False, recipe=recipe)


def test_a_rollout_that_stirs_once_on_double_stir_fails_and_stirring_again_makes_it():
    recipe = load_recipe("double_stir")
    session = _session(recipe)
    _arrange(session)
    assert "stir: 1 done" in _outcome_after(session, "turn_off_oven")
    assert session.terminal == {"turn_off_oven"}

    session = _session(recipe)
    _arrange(session)
    assert _outcome_after(session, "stir", "turn_off_oven") == ""
    assert len(session.world.task_occurrences()["stir"]) == 2


def test_without_a_recipe_the_canonical_judge_is_unchanged():
    session = _session(None)
    _arrange(session)
    assert _outcome_after(session, "turn_off_oven") == ""


def _arrange(session):
    """Every sub-task but the oven's switching off done once, one after another (arranged, not performed)."""
    done = ["turn_on_oven", "add_water", "add_teabag", "add_sugar", "add_milk", "stir"]
    for k in range(1, len(done) + 1):
        session.world.arrange_done(done[:k])


def _outcome_after(session, *labels):
    for label in labels:
        result = session.world.run_skill(label)
        assert result.success, result.reason
        session.results.append(result)
    return session.outcome()


def test_a_model_of_one_recipe_refuses_rollouts_of_another_naming_both(tmp_path):
    import json
    import subprocess
    import sys

    from sim.tasks.tea.recipes import load_recipe

    model = tmp_path / "model"
    model.mkdir()
    (model / "model.json").write_text(json.dumps({"training": {"recipe": load_recipe("double_stir").to_json()}}))
    result = subprocess.run([sys.executable, "-m", "execution.cli", "rollout", "tea", "--model", str(model),
                             "--recipe", "two_sugars", "--episodes", "1", "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    line = result.stderr.strip().splitlines()[-1]
    assert "'double_stir'" in line and "'two_sugars'" in line
    assert not (tmp_path / "out").exists()
