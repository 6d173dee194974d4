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


def test_a_model_trained_on_perturbed_data_records_its_levels_and_held_out_cells_refuse_them(tmp_path, capsys):
    from execution.stress import held_out_only, training_levels
    from formats.errors import UserError
    from sim.perturb import parse_spec

    data = write_greeting_dataset(tmp_path / "data", seed=0)
    header = json.loads((data / "dataset.json").read_text())
    header["perturb"] = parse_spec("greeting", "all=1,latency=2").to_json()  # as tlfd generate --perturb writes it
    (data / "dataset.json").write_text(json.dumps(header))
    model = train_model("greeting", data, tmp_path / "model")
    training = json.loads((model / "model.json").read_text())["training"]
    assert training["perturb"] == header["perturb"]  # dataset.json's block, as it was
    levels = training_levels(model)
    assert levels["latency"] == 2 and levels["audio_noise"] == 1
    # Inside the training range: refused in one line, before any rollout.
    assert main(["evaluate", "greeting", "--stress", "--stress-held-out", "--model", str(model), "--out",
                 str(tmp_path / "s"), "--stress-axes", "audio_noise", "--stress-levels", "1,2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cell audio_noise=1 lies inside the training range" in err[0]
    assert not (tmp_path / "s").exists()
    with pytest.raises(UserError, match="latency=2"):
        held_out_only(["none", "latency=2"], levels, model)
    with pytest.raises(UserError, match="all=2"):
        held_out_only(["all=2"], levels, model)  # latency was trained at 2
    held_out_only(["none", "audio_noise=2", "latency=3", "all=3"], levels, model)  # all unseen: accepted
