"""``tlfd evaluate TASK --stress``: one model's closed loop in every perturbation cell, and the
table computed from the cells' eval_info.json."""

from __future__ import annotations

import json

import pytest
from greeting_segments import write_greeting_dataset

from execution.cli import main
from execution.stress import stress_table, wilson
from learning.train import train_model


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    data = write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "greeting")


def test_the_stress_cells_run_and_the_table_is_their_eval_info(model_dir, tmp_path, capsys):
    out = tmp_path / "stress"
    assert main(["evaluate", "greeting", "--stress", "--model", str(model_dir), "--out", str(out), "--episodes", "2",
                 "--stress-axes", "latency,audio_noise", "--stress-levels", "3", "--observer", "oracle",
                 "--seed", "5", "--no-render"]) == 0
    table = json.loads((out / "stress.json").read_text())
    assert [c["cell"] for c in table["cells"]] == ["none", "audio_noise=3", "latency=3", "all=3"]
    assert all(c["successes"] == c["episodes"] == 2 for c in table["cells"]), "the oracle keeps the task doable"
    latency = json.loads((out / "cells" / "latency=3" / "eval_info.json").read_text())
    assert latency["perturb"]["levels"] == {"latency": 3} and latency["seed"] == 5
    assert "| latency | 2/2 (100%; 34-100) |" in (out / "stress.md").read_text()

    # The table is the cells' files: a failure written into one is counted, with its interval.
    latency["per_episode"][0]["success"] = False
    (out / "cells" / "latency=3" / "eval_info.json").write_text(json.dumps(latency))
    cell = next(c for c in stress_table(out)["cells"] if c["cell"] == "latency=3")
    assert (cell["successes"], cell["pc_success"]) == (1, 50.0) and cell["wilson_95"] == list(wilson(1, 2))
    assert cell["wilson_95"][0] == pytest.approx(9.45, abs=0.01) and cell["wilson_95"][1] == pytest.approx(90.55, abs=0.01)


@pytest.mark.parametrize("argv, message", [
    (["--stress-axes", "fog"], "--stress-axes: unknown axis 'fog' for greeting"),
    (["--stress-levels", "0"], "--stress-levels must be levels 1-3, got 0"),
    (["--stress-levels", "a"], "--stress-levels must be levels 1-3 separated by commas"),
])
def test_bad_stress_options_are_one_line(model_dir, tmp_path, capsys, argv, message):
    assert main(["evaluate", "greeting", "--stress", "--model", str(model_dir), "--out", str(tmp_path / "s"),
                 *argv]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_evaluate_without_stress_still_needs_data(model_dir, capsys):
    assert main(["evaluate", "greeting", "--model", str(model_dir)]) == 2
    assert "--data is needed" in capsys.readouterr().err
