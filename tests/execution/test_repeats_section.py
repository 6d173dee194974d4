"""The ``repeats`` section of ``tlfd reproduce``: its datasets' sizes, its seeds, how it judges a
recipe's counts and a greeting's late answers, and its figures (the section end to end is in
``test_the_repeats_section_runs_end_to_end``, slow)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from execution.cli import main
from execution.reproduce import pipeline, repeats_section
from execution.reproduce.pipeline import DEFAULT_SECTIONS, build_stages, stage_configs
from execution.reproduce.report import FIGURES_BY_SECTION
from execution.reproduce.stages import StageRecord
from learning.demonstrations import split_groups


def test_each_dataset_trains_on_the_demonstrations_its_name_says():
    configs = stage_configs(False)
    for prefix, _, n in repeats_section.tea_names():
        episodes = configs[f"{prefix}_data"]["episodes"]
        train, _ = split_groups([f"episode_{i:06d}" for i in range(episodes)], 0.25, 0)
        assert len(train) == n, (prefix, episodes, len(train))


def test_its_datasets_and_rollouts_have_seeds_of_their_own_and_it_runs_only_when_named():
    stages = build_stages(stage_configs(False), 0)
    assert "repeats" not in DEFAULT_SECTIONS
    repeats = [s for s in stages if s.section == "repeats"]
    assert len(repeats) == 3 * (len(repeats_section.tea_names()) + len(repeats_section.greeting_names()))
    data_seeds = [s.seed for s in stages if s.name.endswith("_data")]
    assert len(set(data_seeds)) == len(data_seeds)
    # The sizes of one recipe roll out on the same placements; none on another section's.
    others = {s.seed for s in stages if s.section != "repeats" and "rollout" in s.name}
    rollouts = {s.name: s.seed for s in repeats if s.name.endswith("_rollout")}
    assert rollouts["repeats_tea_two_sugars_5_rollout"] == rollouts["repeats_tea_two_sugars_15_rollout"]
    assert rollouts["repeats_tea_two_sugars_5_rollout"] != rollouts["repeats_tea_double_stir_5_rollout"]
    assert not set(rollouts.values()) & others
    assert all("--recipe" in s.command for s in repeats if s.name.startswith("repeats_tea") and "_data" in s.name)


def test_a_recipe_count_is_right_only_when_every_counted_sub_task_is():
    counts = {"add_sugar": 2, "stir": 2}
    assert repeats_section.counts_right({"effect_counts": {"add_sugar": 2, "stir": 2, "add_milk": 1}}, counts)
    assert not repeats_section.counts_right({"effect_counts": {"add_sugar": 2, "stir": 1}}, counts)
    assert not repeats_section.counts_right({"effect_counts": {"add_sugar": 3, "stir": 2}}, counts)
    assert not repeats_section.counts_right({}, counts)


def test_late_answers_are_counted_by_the_prompt_they_followed():
    episodes = [{"responded_to": "sd", "success": True}, {"responded_to": "prompt 3", "success": True},
                {"responded_to": "prompt 3", "success": False}, {"responded_to": None, "success": True}]
    assert pipeline.by_answer(episodes) == {"sd": [1, 1], "prompt 3": [1, 2], "none": [1, 1]}


def _record(name: str, results: dict) -> StageRecord:
    return StageRecord(name, "repeats", "k", Path("/nowhere"), results, 1.0, "cmd", {}, 0)


def test_its_figures_give_counts_intervals_and_the_papers_one_prompt_rows():
    tea = {"aggregated": {"n_episodes": 30, "pc_success": 90.0}, "counts_right": 28, "train_episodes": 15,
           "recipe": "two_sugars", "counts": {"add_sugar": 2, "stir": 2}, "policy": "maxent", "failures": [],
           "effect_counts": []}
    greeting = {"aggregated": {"n_episodes": 30, "pc_success": 100.0}, "policy": "itbn", "observer": "learned",
                "table_i": [{"response": "gaze", "gaze": True, "gesture": False, "speech": False, "episodes": 6,
                             "successes": 5, "accuracy": 5 / 6}],
                "by_answer": {"prompt 3": [4, 4], "none": [10, 10]}}
    records = {"repeats_tea_two_sugars_15_rollout": _record("repeats_tea_two_sugars_15_rollout", tea),
               "repeats_greeting_3prompts_rollout": _record("repeats_greeting_3prompts_rollout", greeting)}
    figures = {f["id"]: f for f in FIGURES_BY_SECTION["repeats"](records)}
    loop = figures["repeats.tea.two_sugars.15.closed_loop"]
    assert loop["ours"] == pytest.approx(0.9) and "27/30" in loop["ours_text"] and "Wilson" in loop["ours_text"]
    assert "trained on 15 demonstrations" in loop["figure"]
    assert figures["repeats.tea.two_sugars.15.counts_right"]["ours_text"].startswith("93.3% (28/30")
    row = figures["repeats.greeting.3prompts.table_i.gaze"]
    assert row["published"] == pytest.approx(0.944) and "5/6" in row["ours_text"]
    assert figures["repeats.greeting.3prompts.answered.prompt_3"]["ours"] == 1.0
    assert figures["repeats.greeting.3prompts.answered.prompt_3"]["figure"].endswith("answered after prompt 3")
    assert "never" in figures["repeats.greeting.3prompts.answered.none"]["figure"]
    assert "repeats.tea.double_stir.5.closed_loop" not in figures  # a stage not run gives no figure


@pytest.mark.parametrize("content, expected", [
    ('{"repeats_tea_two_sugars_5_data": {"recipe": "nosuch"}}', "repeats_tea_two_sugars_5_data.recipe"),
    ('{"repeats_greeting_2prompts_data": {"max_prompts": 0}}', "max_prompts"),
    ('{"repeats_greeting_3prompts_rollout": {"episodes": -1}}', "repeats_greeting_3prompts_rollout.episodes")])
def test_a_wrong_config_of_the_section_is_a_one_line_error(tmp_path, capsys, content, expected):
    config = tmp_path / "c.json"
    config.write_text(content)
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--only", "repeats", "--config", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "o" / "stages").exists()


TINY = {
    **{f"{p}_data": {"episodes": 4, "width": 32, "height": 32} for p, _, _ in repeats_section.tea_names()},
    **{f"{p}_model": {"features": {"epochs": 1, "gcn_epochs": 2, "spatial_epochs": 2, "threads": 1}}
       for p, _, _ in repeats_section.tea_names()},
    **{f"{p}_rollout": {"episodes": 0} for p, _, _ in repeats_section.tea_names()},
    "repeats_tea_double_stir_5_rollout": {"episodes": 1, "time_limit_s": 120.0},
    **{f"{p}_data": {"sessions": 9, "participants": 3, "width": 64, "height": 48}
       for p, _ in repeats_section.greeting_names()},
    **{f"{p}_model": {"srl": {"epochs": 1}} for p, _ in repeats_section.greeting_names()},
    "repeats_greeting_2prompts_rollout": {"episodes": 0},
    "repeats_greeting_3prompts_rollout": {"episodes": 1},
}


@pytest.mark.slow
def test_the_repeats_section_runs_end_to_end(tmp_path):
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps(TINY))
    out = tmp_path / "out"
    assert main(["reproduce", "--only", "repeats", "--out", str(out), "--config", str(config), "--workers", "1"]) == 0
    report = (out / "REPORT.md").read_text()
    assert "## Repeated events" in report
    ids = {f["id"] for f in json.loads((out / "results.json").read_text())["figures"]}
    assert {"repeats.tea.double_stir.5.closed_loop", "repeats.tea.double_stir.5.counts_right",
            "repeats.greeting.3prompts.closed_loop"} <= ids
    assert not (out / "stages" / "repeats_tea_two_sugars_15_data").exists()  # its rollouts were 0: left out
    record = json.loads((out / "stages" / "repeats_tea_double_stir_5_rollout" / "stage.json").read_text())
    assert record["results"]["recipe"] == "double_stir" and record["results"]["counts"]["stir"] == 2


def test_the_recipes_pages_table_holds_only_numbers_of_its_results_json():
    from execution.reproduce import readme

    assert readme.check_table(Path(__file__).resolve().parents[2] / "docs" / "recipes.md") == []
