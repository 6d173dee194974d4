"""The tea seed sweep (``python -m execution.reproduce.seeds``, issue 39): the smaller datasets it
trains on are the ones ``tlfd generate`` writes, and its table tells why each rollout failed."""

import json

import pytest

from execution.reproduce.seeds import cell_name, first_episodes, segment_options, summarise, table, undone
from formats.errors import UserError
from formats.dataset import read_dataset


def _files(root):
    """Every file but the writer's ``.lock``."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def test_the_first_episodes_of_a_dataset_are_the_dataset_generate_writes_with_fewer(tiny_tea, tmp_path):
    from sim.tasks.tea.dataset import generate_tea

    subset = first_episodes(tiny_tea, tmp_path / "first2", 2)
    direct = tmp_path / "direct"
    generate_tea(direct, 2, seed=11, width=32, height=32, demonstrators=2, subtasks=2, workers=1, progress=False)
    assert _files(subset) == _files(direct)
    assert len(read_dataset(subset).episodes) == 2
    # a rerun keeps the finished folder; a source with fewer episodes than asked for is refused
    assert first_episodes(tiny_tea, tmp_path / "first2", 2) == subset
    try:
        first_episodes(tiny_tea, tmp_path / "first9", 9)
    except Exception as error:  # noqa: BLE001 - the message is what a user sees
        assert "fewer than 9" in str(error)
    else:
        raise AssertionError("a subset larger than the dataset was written")
    assert not (tmp_path / "first9").exists()


def _episode(ix, success, actions, state, failed=()):
    return {"episode_ix": ix, "success": success, "actions": actions, "task_state": state,
            "failed_skills": [[name, "the grasp slipped"] for name in failed]}


def test_a_failed_rollout_says_which_sub_task_was_undone_and_why():
    state = {"turn_on_oven": True, "add_teabag": False, "stir": False, "add_sugar": False}
    episode = _episode(0, False, ["turn_on_oven", "stir", "add_sugar", "turn_off_oven"], state, failed=["stir"])
    assert undone(episode, ["turn_off_oven"]) == [{"subtask": "add_teabag", "why": "skipped"},
                                                  {"subtask": "stir", "why": "failed"},
                                                  {"subtask": "add_sugar", "why": "no effect"}]


def test_a_sub_task_never_chosen_before_the_time_limit_is_not_counted_as_judged_done():
    # The label-free cell's failures: turn_on_oven chosen again and again until the time ran out.
    state = {"turn_on_oven": True, "add_water": False, "turn_off_oven": False}
    episode = _episode(0, False, ["turn_on_oven"] * 23, state)
    assert undone(episode, ["turn_off_oven"]) == [{"subtask": "add_water", "why": "not reached"},
                                                  {"subtask": "turn_off_oven", "why": "not reached"}]


def test_the_summary_pools_seeds_and_counts_skipped_sub_tasks(tmp_path):
    full = {"a": True, "b": True}
    for seed, outcomes in ((5, [True, True, False]), (7, [True, True, True])):
        cell = tmp_path / "rollouts" / f"{seed}-12-maxent"
        cell.mkdir(parents=True)
        episodes = [_episode(i, ok, ["a", "b"] if ok else ["a"], full if ok else {"a": True, "b": False})
                    for i, ok in enumerate(outcomes)]
        (cell / "eval_info.json").write_text(json.dumps({"per_episode": episodes}))
        model = tmp_path / "models" / f"{seed}-12-maxent"
        model.mkdir(parents=True)
        (model / "model.json").write_text(json.dumps({"terminal": ["a"],
                                                      "training": {"split": {"train_episodes": [0, 1, 2]}}}))
    summary = summarise(tmp_path, [5, 7], [6, 8], [12, 24], ["maxent"])
    (row,) = summary["rows"]
    assert row["pooled"] == [5, 6] and row["seeds"] == 2 and row["skipped"] == 1
    assert row["not_reached"] == 0
    assert abs(row["mean"] - 100.0 * (2 / 3 + 1) / 2) < 1e-9 and row["min"] < row["max"] == 100.0
    assert summary["cells"][0]["trained_on"] == 3
    text = table(summary)
    assert "2/3 (" in text and "3/3 (" in text and "5/6 (" in text
    assert "exact labels, maxent, 12 demonstrations, data seed 5, episode 2: chose a; left undone: b (skipped)" in text
    assert "predicted segments" not in text  # exact labels have no segment scores


def test_a_cell_on_predicted_segments_is_paired_with_its_exact_twin_and_carries_the_segments_scores(tmp_path):
    assert cell_name(5, 12, "maxent") == "5-12-maxent" and cell_name(5, 12, "bc", "label-free") == "5-12-bc-label-free"
    assert segment_options("few-shot-3") == ["--method", "few-shot", "--labelled", "3"]
    assert segment_options("label-free") == ["--method", "label-free"]
    with pytest.raises(UserError, match="--labels"):
        segment_options("few-shot-x")
    for label, outcomes in (("exact", [True, True]), ("label-free", [True, False])):
        name = cell_name(5, 12, "maxent", label)
        (tmp_path / "rollouts" / name).mkdir(parents=True)
        episodes = [_episode(i, ok, ["a"], {"a": ok}) for i, ok in enumerate(outcomes)]
        (tmp_path / "rollouts" / name / "eval_info.json").write_text(json.dumps({"per_episode": episodes}))
        (tmp_path / "models" / name).mkdir(parents=True)
        (tmp_path / "models" / name / "model.json").write_text("{}")
    segments = tmp_path / "segments" / "5-12-label-free"
    segments.mkdir(parents=True)
    (segments / "scores.json").write_text(json.dumps({"named": {"f1@50": 91.8, "mof": 76.8, "edit": 100.0,
                                                                "episodes": 11}}))
    summary = summarise(tmp_path, [5], [6], [12], ["maxent"], ["exact", "label-free"])
    assert [(r["labels"], r["pooled"]) for r in summary["rows"]] == [("exact", [2, 2]), ("label-free", [1, 2])]
    text = table(summary)
    assert "| label-free | 12 | 5 | 11 | 91.8 | 100.0 | 76.8 |" in text
    assert "label-free labels, maxent, 12 demonstrations, data seed 5, episode 1: chose a; left undone: a (no effect)" in text


def test_a_finished_cell_is_not_rolled_out_again(tmp_path):
    from execution.reproduce.seeds import _rolled_out

    assert not _rolled_out(tmp_path, 30, 7)
    (tmp_path / "eval_info.json").write_text(json.dumps({"episodes": 30, "seed": 7, "per_episode": []}))
    assert _rolled_out(tmp_path, 30, 7)
    assert not _rolled_out(tmp_path, 100, 7) and not _rolled_out(tmp_path, 30, 8)  # more asked, or another seed


def test_a_choice_repeated_is_written_once_with_its_count():
    from execution.reproduce.seeds import _runs

    assert _runs(["a", "b", "b", "b", "c", "a"]) == "a -> b x3 -> c -> a"


def test_a_rerun_keeps_each_steps_first_time(tmp_path):
    from execution.reproduce.seeds import _merge_timings

    _merge_timings(tmp_path, {"generate 5": 458.04})
    _merge_timings(tmp_path, {"generate 5": 0.3, "train 5-12-maxent": 97.0})  # an instant resume, a new step
    assert json.loads((tmp_path / "timings.json").read_text()) == {"generate 5": 458.0, "train 5-12-maxent": 97.0}
