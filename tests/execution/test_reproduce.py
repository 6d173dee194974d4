"""``tlfd reproduce``: the stage engine's caching, one section end to end on a tiny configuration,
the results page's table generator, and bad arguments refused in one line."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from execution.cli import main
from execution.reproduce import readme
from execution.reproduce.code import code_version, snapshot
from execution.reproduce.stages import STAGE_FILE, Stage, run_stages
from execution.reproduce.stress_section import stress_stage_names
from formats.atomic import write_text_atomic
from formats.errors import UserError

# The speed section on a tiny greeting dataset: 6 sessions of 2 participants at 64x48, one
# generated and one rolled-out episode for the rates, 0.5 s for each raw limit.
TINY_SPEED = {
    "greeting_data": {"sessions": 6, "participants": 2, "width": 64, "height": 48},
    "speed_generation": {"greeting_episodes": 1, "tea_episodes": 0, "raw_seconds": 0.5},
    "speed_latency": {"sessions": 2},
    "speed_loop": {"greeting_episodes": 1, "tea_episodes": 0, "raw_seconds": 0.5},
    # Their upstream stages are the greeting perception and the tea features: left out here.
    "speed_perception": {"windows": 0, "episodes": 0, "raw_seconds": 0.5},
    "speed_tea_decisions": {"episodes": 0, "raw_seconds": 0.5},
}
PLACEHOLDERS = re.compile(r"\bTODO\b|\bnan\b|\bNaN\b|\bNone\b|\|[ \t]*\|")  # an empty cell: two bars on a line


# ---------------------------------------------------------------------------------------------
# The engine, on cheap real stages: each writes a file and returns a number from its upstream.


def _count_stage(context):
    """A stage that adds its config's ``add`` to its upstream's value and writes it to a file."""
    before = sum(r.results["value"] for r in context.upstream.values())
    assert not any(context.folder.iterdir()), "a stage starts from an empty folder"
    if context.config.get("fail"):
        (context.folder / "partial.txt").write_text("half")
        raise RuntimeError("interrupted")
    value = before + context.config["add"]
    write_text_atomic(context.folder / "value.txt", str(value))  # project code: the stages run formats.atomic
    return {"value": value}


def _chain(adds: dict[str, int], fail: str | None = None) -> list[Stage]:
    names = list(adds)
    return [Stage(name, "test", _count_stage, {"add": adds[name], "fail": name == fail}, 0, f"count {name}",
                  tuple(names[:i][-1:])) for i, name in enumerate(names)]


def test_a_rerun_runs_no_stage_and_a_changed_config_reruns_that_stage_and_those_after(tmp_path):
    first = run_stages(_chain({"a": 1, "b": 2, "c": 3}), tmp_path, progress=False, report=lambda line: None)
    assert [r.ran for r in first.values()] == [True, True, True] and first["c"].results == {"value": 6}
    mtimes = {n: (tmp_path / "stages" / n / STAGE_FILE).stat().st_mtime_ns for n in "abc"}
    again = run_stages(_chain({"a": 1, "b": 2, "c": 3}), tmp_path, progress=False, report=lambda line: None)
    assert not any(r.ran for r in again.values()) and again["c"].results == {"value": 6}
    assert {n: (tmp_path / "stages" / n / STAGE_FILE).stat().st_mtime_ns for n in "abc"} == mtimes
    changed = run_stages(_chain({"a": 1, "b": 5, "c": 3}), tmp_path, progress=False, report=lambda line: None)
    assert {n: r.ran for n, r in changed.items()} == {"a": False, "b": True, "c": True}
    assert changed["c"].results == {"value": 9}
    # A module the stages do not run changes no key; one they run is another key for every stage.
    unrelated = snapshot()
    unrelated.files["learning/policies/gti/modeling_gti.py"] = "0" * 64
    same = run_stages(_chain({"a": 1, "b": 5, "c": 3}), tmp_path, progress=False, report=lambda line: None,
                      code=unrelated)
    assert not any(r.ran for r in same.values())
    edited = snapshot()
    edited.files["formats/atomic.py"] = "0" * 64
    other = run_stages(_chain({"a": 1, "b": 5, "c": 3}), tmp_path, progress=False, report=lambda line: None,
                       code=edited)
    assert all(r.ran for r in other.values())


def test_an_interrupted_stage_is_run_again_from_an_empty_folder(tmp_path):
    with pytest.raises(RuntimeError):
        run_stages(_chain({"a": 1, "b": 2}, fail="b"), tmp_path, progress=False, report=lambda line: None)
    assert (tmp_path / "stages" / "b" / "partial.txt").is_file()
    assert not (tmp_path / "stages" / "b" / STAGE_FILE).exists()
    # The same stages, now able to finish: a is cached, b is run again in a clean folder.
    done = run_stages(_chain({"a": 1, "b": 2}), tmp_path, progress=False, report=lambda line: None)
    assert {n: r.ran for n, r in done.items()} == {"a": False, "b": True}
    assert sorted(p.name for p in (tmp_path / "stages" / "b").iterdir()) == [STAGE_FILE, "value.txt"]


def test_the_code_version_changes_with_any_source_file_committed_or_not(tmp_path):
    for package in ("sim", "learning", "execution", "formats", "parallel"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "m.py").write_text("x = 1\n")
    before = code_version(tmp_path)
    (tmp_path / "learning" / "__pycache__").mkdir()
    (tmp_path / "learning" / "__pycache__" / "m.pyc").write_bytes(b"cache")
    assert code_version(tmp_path) == before
    (tmp_path / "formats" / "m.py").write_text("x = 2\n")
    assert code_version(tmp_path) != before


# ---------------------------------------------------------------------------------------------
# The speed section end to end (real generation, training, rollouts and benchmarks), tiny.


@pytest.fixture(scope="module")
def speed_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("reproduce")
    config = root / "tiny.json"
    config.write_text(json.dumps(TINY_SPEED))
    out = root / "out"
    assert main(["reproduce", "--out", str(out), "--only", "speed", "--config", str(config), "--workers", "1"]) == 0
    return root, out, config


def _ran(out: Path) -> list[str]:
    return json.loads((out / "run.json").read_text())["ran"]


def test_only_speed_writes_a_report_with_the_section_and_no_placeholder(speed_run):
    _, out, _ = speed_run
    assert _ran(out) == ["greeting_data", "greeting_itbn", "speed_generation", "speed_latency", "speed_loop"]
    report = (out / "REPORT.md").read_text()
    assert "## Speed (this stack)" in report and "Machine: " in report and "Wall time" in report
    # The smaller counts are stated.
    assert "greeting_data: sessions 108 -> 6" in report
    assert not PLACEHOLDERS.search(report), PLACEHOLDERS.search(report)
    results = json.loads((out / "results.json").read_text())
    ids = {f["id"] for f in results["figures"]}
    assert {"speed.generation.greeting", "speed.latency.fast", "speed.latency.pgmpy", "speed.loop.greeting"} <= ids
    for figure in results["figures"]:
        assert math.isfinite(figure["ours"]) and math.isfinite(figure["raw_limit"]) and figure["raw_limit"] > 0
        assert figure["ours_text"] in report
    assert results["sections"] == {"speed": {"paper": "Speed (this stack)", "complete": True}}
    # Each stage's CPU time and its process tree's peak memory, in run.json and in the stage list.
    run = json.loads((out / "run.json").read_text())
    generation = run["stages"]["speed_generation"]
    assert generation["cpu_s"] > 0.5 and 50 < generation["peak_rss_mb"] < 24 * 1024, generation
    assert re.search(r"`speed_generation` \([\d.]+ s, CPU \d+ s \(\d+% of \d+ cores\), peak memory [\d.]+ GB\)",
                     report), report


def test_a_rerun_of_real_stages_runs_nothing(speed_run):
    _, out, config = speed_run
    mtimes = {p.parent.name: p.stat().st_mtime_ns for p in (out / "stages").glob(f"*/{STAGE_FILE}")}
    assert main(["reproduce", "--out", str(out), "--only", "speed", "--config", str(config)]) == 0
    assert _ran(out) == []
    assert {p.parent.name: p.stat().st_mtime_ns for p in (out / "stages").glob(f"*/{STAGE_FILE}")} == mtimes
    # A changed config reruns that stage and those after it: the engine's test above, on cheap stages.


def test_the_results_table_holds_only_numbers_of_the_results_json_it_names(speed_run, tmp_path):
    _, out, _ = speed_run
    page = tmp_path / "docs" / "results.md"
    page.parent.mkdir()
    page.write_text(f"# title\n\n{readme.BEGIN}\n{readme.END}\n\nafter\n")
    assert readme.main([str(out / "results.json"), "--out", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# title\n") and text.endswith("\nafter\n")
    # The page names its results.json relative to its own folder.
    assert f"From `../../{out.relative_to(tmp_path.parent).as_posix()}/results.json`" in text
    rows = [line for line in text.splitlines() if line.startswith("| speed.")]
    assert len(rows) == len(json.loads((out / "results.json").read_text())["figures"])
    assert readme.check_table(page) == []
    # --readme, the option's other name, writes the same table.
    other = tmp_path / "README.md"
    other.write_text(f"{readme.BEGIN}\n{readme.END}\n")
    assert readme.main([str(out / "results.json"), "--readme", str(other)]) == 0
    assert [line for line in other.read_text().splitlines() if line.startswith("| speed.")] == rows
    # A number typed in by hand is caught.
    cells = rows[0].split("|")
    cells[4] = " 99.9 typed in "
    page.write_text(text.replace(rows[0], "|".join(cells), 1))
    assert any("99.9" in problem for problem in readme.check_table(page))


def test_check_names_the_stages_whose_code_changed_and_only_those(speed_run, tmp_path, capsys):
    _, out, _ = speed_run
    page = tmp_path / "results.md"
    page.write_text(f"{readme.BEGIN}\n{readme.END}\n")
    assert readme.main([str(out / "results.json"), "--out", str(page)]) == 0
    assert readme.main(["--check", str(page)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert readme.stale_stages(results, out / "results.json") == []
    # An edit to a file the loop benchmark's stage runs makes that stage's figures stale, not the others'.
    edited = snapshot()
    edited.files["benchmarks/loop_rate.py"] = "0" * 64
    stale = readme.stale_stages(results, out / "results.json", edited)
    assert len(stale) == 1 and stale[0].startswith("stage speed_loop:") and "benchmarks/loop_rate.py" in stale[0]
    # A module a stage does not run changes none of its figures.
    unrelated = snapshot()
    runs = set(results["stages"]["speed_generation"]["code_files"])
    elsewhere = next(path for path in sorted(unrelated.files) if path.endswith(".py") and path not in runs)
    unrelated.files[elsewhere] = "0" * 64
    assert not any(line.startswith("stage speed_generation") for line in readme.stale_stages(
        results, out / "results.json", unrelated))
    # A results.json of other code is refused when writing a table.
    with pytest.raises(UserError, match="speed_loop"):
        readme.write_results_table(out / "results.json", page, edited)


def test_check_fails_on_a_results_json_of_other_code_without_stage_records(speed_run, tmp_path, capsys):
    """A results.json from before per-stage code records (the committed full run's) is stale as a whole."""
    _, out, _ = speed_run
    old = json.loads((out / "results.json").read_text())
    del old["code_files"]
    old["code_version"] = "0" * 64
    (tmp_path / "results.json").write_text(json.dumps(old))
    page = tmp_path / "results.md"
    page.write_text(f"{readme.BEGIN}\n{readme.results_table(old, 'results.json')}\n{readme.END}\n")
    assert readme.check_table(page) == []  # its numbers are its own
    capsys.readouterr()
    assert readme.main(["--check", str(page)]) == 1
    assert "without per-stage code records" in capsys.readouterr().out


# The stress section on one method: the oracle's ITBN-RM of the speed run's greeting data, one
# rollout in each of three cells (every other stress stage has no rollouts, so it and the trainings
# only it needs are left out).
TINY_STRESS = {**TINY_SPEED, **{name: {"episodes": 0} for name, *_ in stress_stage_names()},
               "stress_greeting_oracle_level0": {"episodes": 1, "levels": [3], "axes": ["latency"]}}


def test_the_stress_section_rolls_a_method_out_in_every_cell_and_reports_its_table(speed_run):
    root, out, _ = speed_run
    config = root / "stress.json"
    config.write_text(json.dumps(TINY_STRESS))
    assert main(["reproduce", "--out", str(out), "--only", "stress", "--config", str(config)]) == 0
    assert _ran(out) == ["stress_greeting_oracle_level0"]  # the greeting data and its ITBN: cached
    stage = out / "stages" / "stress_greeting_oracle_level0"
    assert sorted(p.name for p in (stage / "stress" / "cells").iterdir()) == ["all=3", "latency=3", "none"]
    report = (out / "REPORT.md").read_text()
    section = report[report.index("## Stress (perturbations)"):]
    assert "| method | training | none | latency=3 | all=3 |" in section
    row = next(line for line in section.splitlines() if line.startswith("| ITBN-RM, oracle observer"))
    assert row.split(" | ")[2].startswith("1/1 (100%")  # the yardstick succeeds without perturbation
    assert not PLACEHOLDERS.search(section), PLACEHOLDERS.search(section)
    results = json.loads((out / "results.json").read_text())
    ids = {f["id"] for f in results["figures"] if f["section"] == "stress"}
    assert ids == {"stress.greeting.oracle.level0.none", "stress.greeting.oracle.level0.all=3"}
    assert (out / "plots" / "stress_greeting.png").stat().st_size > 0


# Every section, tiny: a few sessions and demonstrations at 32-64 px, networks of a few units, one
# or two epochs, one or two rollouts each (about 15 minutes on the 2 loaded cores, section by section).
TINY_FEATURES = {"image_size": 32, "clip_frames": 16, "channels": [8, 16], "bottleneck": 8, "epochs": 2,
                 "frames_per_clip": 4, "crop_pixels": 2, "gcn_hidden": 16, "gcn_epochs": 4, "spatial_epochs": 4,
                 "threads": 1}
TINY_ALL = {
    **TINY_SPEED,
    "greeting_data": {"sessions": 12, "participants": 4, "width": 64, "height": 48},
    "greeting_model": {"srl": {"epochs": 2, "patience": 2}},
    "greeting_rollout_oracle": {"episodes": 2},
    "greeting_rollout_learned": {"episodes": 2},
    "greeting_rollout_reactive": {"episodes": 2},
    "drqn_data": {"sessions": 9, "participants": 3, "width": 48, "height": 36},
    "drqn_model": {"drqn": {"image_size": 36, "conv1_filters": 4, "conv2_filters": 8, "conv3_filters": 8,
                            "lstm_units": 8, "threads": 1, "epochs": 1}},
    "drqn_loo": {"folds": 2},
    "drqn_rollout": {"episodes": 2},
    "tea_canonical_data": {"episodes": 4, "demonstrators": 2, "width": 32, "height": 32, "subtasks": 2},
    "tea_canonical_model": {"features": TINY_FEATURES, "maxent": {"top_features": 6}},
    "tea_canonical_experiments": {"draws": 1},
    "tea_canonical_rollout": {"episodes": 1, "time_limit_s": 60.0},
    "tea_data": {"episodes": 4, "demonstrators": 2, "width": 32, "height": 32, "subtasks": 2},
    "tea_model": {"features": TINY_FEATURES, "maxent": {"top_features": 6}},
    "tea_experiments": {"draws": 1},
    "tea_gti": {"features": TINY_FEATURES, "gti": {"image_size": 32, "embedding": 8, "latent": 2, "encoder_epochs": 1,
                                                   "frames_per_segment": 4, "cvae_epochs": 20, "threads": 1}},
    "tea_rollout": {"episodes": 1, "time_limit_s": 60.0},
    "tea_rollout_frame_drop": {"episodes": 1, "time_limit_s": 60.0},
    "tea_rollout_grasp_slip": {"episodes": 1, "time_limit_s": 60.0},
    "speed_perception": {"windows": 3, "episodes": 1, "raw_seconds": 0.5},
    "speed_tea_decisions": {"episodes": 1, "raw_seconds": 0.5},
}


@pytest.mark.slow
def test_every_section_runs_end_to_end_on_a_tiny_configuration(tmp_path):
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps(TINY_ALL))
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--config", str(config), "--workers", "1"]) == 0
    report = (out / "REPORT.md").read_text()
    for title in ("## TR-LfD", "## DRQN", "## MSS", "## Speed"):
        assert title in report
    assert not PLACEHOLDERS.search(report), PLACEHOLDERS.search(report)
    ids = {f["id"] for f in json.loads((out / "results.json").read_text())["figures"]}
    assert {"trlfd.vi_a.session", "trlfd.vi_b.closed_loop", "trlfd.table_i.drlfd.all", "drqn.loo.mean",
            "mss.table_i.40%", "mss.varied.table_i.40%", "mss.gti.gti", "mss.tea_canonical_rollout",
            "mss.tea_rollout_frame_drop", "mss.tea_rollout_grasp_slip", "speed.loop.greeting",
            "speed.latency.perception", "speed.loop.greeting_learned", "speed.loop.tea_learned"} <= ids
    assert {p.name for p in (out / "plots").iterdir()} >= {"trlfd_confusion.png", "trlfd_table_i.png",
                                                            "drqn_folds.png", "mss_fig4a.png", "mss_fig5.png",
                                                            "mss_table1_frame_loss.png", "mss_varied_fig4b.png"}


# ---------------------------------------------------------------------------------------------
# Bad arguments: one line, exit 2.


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_an_unknown_section_is_a_one_line_error(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--only", "nosuch"]) == 2
    assert "nosuch" in _one_line_error(capsys)


@pytest.mark.parametrize("content, expected", [
    (None, "tiny.json"), ("{not json", "tiny.json"), ('{"nosuch_stage": {}}', "nosuch_stage"),
    ('{"greeting_data": {"sessions": "six"}}', "sessions"), ('{"greeting_data": {"colour": 1}}', "colour"),
    ('{"greeting_itbn": {"itbn": {"estimator": 3}}}', "estimator"),
    ('{"stress_greeting_oracle_level0": {"levels": [4]}}', "stress_greeting_oracle_level0"),
    ('{"stress_tea_data": {"perturb": "all=9"}}', "stress_tea_data.perturb")])
def test_an_unreadable_or_wrong_config_is_a_one_line_error(tmp_path, capsys, content, expected):
    config = tmp_path / "tiny.json"
    if content is not None:
        config.write_text(content)
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--only", "speed", "--config", str(config)]) == 2
    assert expected in _one_line_error(capsys)
    assert not (tmp_path / "o" / "stages").exists()


def test_the_results_pages_own_table_holds_only_numbers_of_its_results_json():
    assert readme.check_table(Path(__file__).resolve().parents[2] / "docs" / "results.md") == []


def test_the_readmes_results_rows_hold_only_numbers_of_the_reports_results_json():
    assert readme.check_table(Path(__file__).resolve().parents[2] / "README.md") == []
