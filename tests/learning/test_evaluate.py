"""Training and evaluation end to end: split, oracle and noisy replays, metrics, CLI, dataset errors."""

import json
import shutil

import pytest
from greeting_segments import write_greeting_dataset

from execution.cli import main
from learning.demonstrations import load_dataset
from learning.errors import DatasetError, UserError
from learning.evaluate import evaluate
from learning.perception.labels import window_class
from learning.train import train_model


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)


@pytest.fixture(scope="module")
def held_out_data(tmp_path_factory):
    return write_greeting_dataset(tmp_path_factory.mktemp("held_out") / "data", seed=11)


@pytest.fixture(scope="module")
def model_dir(data, tmp_path_factory):
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "greeting")


def test_training_splits_by_participant_and_saves_json(model_dir):
    model = json.loads((model_dir / "model.json").read_text())
    training = model["training"]
    assert training["split_key"] == "participant"
    assert len(training["train_groups"]) == 4 and len(training["test_groups"]) == 2
    assert not set(training["train_groups"]) & set(training["test_groups"])
    assert training["train_episodes"] == 72 and training["test_episodes"] == 36
    assert {"sd -> prompt", "prompt -> abort"} <= {f"{x} -> {y}" for x, y in model["itbn"]["edges"]}
    assert (model_dir / "structure.dot").read_text().startswith("digraph")
    assert "response -> reward" in (model_dir / "structure.txt").read_text()


def test_oracle_evaluation_on_held_out_participants_is_perfect(model_dir, data):
    metrics = evaluate(model_dir, data, observations="oracle")
    assert metrics["sessions"] == 36
    assert metrics["session_accuracy"] == 1.0
    assert {label for label in metrics["atomic"]} == {"sd", "prompt", "reward", "abort"}
    assert all(entry["accuracy"] == 1.0 for entry in metrics["atomic"].values())
    written = json.loads((model_dir / "eval-oracle" / "metrics.json").read_text())
    assert written["session_accuracy"] == 1.0 and written["windows_misread"] == 0


def test_oracle_evaluation_on_a_held_out_dataset_is_perfect(model_dir, held_out_data, tmp_path):
    metrics = evaluate(model_dir, held_out_data, observations="oracle", split="all", out_dir=tmp_path)
    assert metrics["sessions"] == 108 and metrics["session_accuracy"] == 1.0


def test_noisy_evaluation_is_seeded_and_misreads_about_five_percent(model_dir, held_out_data, tmp_path):
    first = evaluate(model_dir, held_out_data, observations="noisy", seed=3, split="all", out_dir=tmp_path / "a")
    again = evaluate(model_dir, held_out_data, observations="noisy", seed=3, split="all", out_dir=tmp_path / "b")
    other = evaluate(model_dir, held_out_data, observations="noisy", seed=4, split="all", out_dir=tmp_path / "c")
    assert first["per_session"] == again["per_session"]
    assert first["per_session"] != other["per_session"]
    assert 0.03 < first["windows_misread"] / first["windows"] < 0.08
    assert 0.85 <= first["session_accuracy"] <= 1.0


def test_a_confusion_matrix_from_a_file(model_dir, data, tmp_path):
    identity = {c: {o: float(c == o) for o in ("ROBOT", "HUMAN", "NULL")} for c in ("ROBOT", "HUMAN", "NULL")}
    (tmp_path / "identity.json").write_text(json.dumps(identity))
    exact = evaluate(model_dir, data, observations="noisy", confusion_path=tmp_path / "identity.json",
                     out_dir=tmp_path / "identity")
    assert exact["session_accuracy"] == 1.0 and exact["windows_misread"] == 0
    # A classifier blind to people: every session goes sd, prompt, abort; only those without a
    # response are right.
    blind = json.loads(json.dumps(identity))
    blind["HUMAN"] = {"ROBOT": 0.0, "HUMAN": 0.0, "NULL": 1.0}
    (tmp_path / "blind.json").write_text(json.dumps(blind))
    metrics = evaluate(model_dir, data, observations="noisy", confusion_path=tmp_path / "blind.json",
                       out_dir=tmp_path / "blind")
    silent = sum(1 for s in metrics["per_session"] if "abort" in s["expected"])
    assert metrics["sessions_correct"] == silent
    assert metrics["atomic"]["reward"]["correct"] == 0 and metrics["atomic"]["abort"]["accuracy"] == 1.0
    (tmp_path / "bad.json").write_text(json.dumps({"ROBOT": {"ROBOT": 1.0}}))
    with pytest.raises(UserError, match="bad.json"):
        evaluate(model_dir, data, observations="noisy", confusion_path=tmp_path / "bad.json", out_dir=tmp_path)


def test_window_class():
    segments = [("robot", 0.0, 2.0), ("human", 1.5, 4.0)]
    assert window_class(segments, 0.0, 1.33, 5 / 15) == "ROBOT"
    assert window_class(segments, 1.4, 2.73, 5 / 15) == "HUMAN"
    assert window_class(segments, 4.2, 5.5, 5 / 15) == "NULL"
    assert window_class(segments, 3.8, 5.1, 5 / 15) == "NULL"  # 0.2 s of overlap is under 5 frames


def test_cli_train_and_evaluate(data, tmp_path, capsys):
    out = tmp_path / "model"
    assert main(["train", "greeting", "--data", str(data), "--out", str(out), "--estimator", "bdeu"]) == 0
    printed = capsys.readouterr().out
    assert "sd -> prompt" in printed and "response -> reward" in printed
    assert json.loads((out / "config.json").read_text())["estimator"] == "bdeu"
    assert main(["evaluate", "greeting", "--model", str(out), "--data", str(data), "--observations", "noisy",
                 "--seed", "1"]) == 0
    printed = capsys.readouterr().out
    assert "session" in printed and (out / "eval-noisy" / "metrics.json").exists()


def test_cli_errors_are_one_line(data, model_dir, tmp_path, capsys):
    assert main(["train", "greeting", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "m")]) == 2
    assert "no such dataset directory" in capsys.readouterr().err
    assert main(["evaluate", "tea", "--model", str(model_dir), "--data", str(data)]) == 2
    assert "not 'tea'" in capsys.readouterr().err
    assert main(["evaluate", "greeting", "--model", str(tmp_path), "--data", str(data)]) == 2
    assert "config.json: no such file" in capsys.readouterr().err


def broken_copy(data, tmp_path, edit):
    copy = tmp_path / "copy"
    shutil.copytree(data, copy)
    edit(copy)
    return copy


@pytest.mark.parametrize("edit, message", [
    (lambda d: (d / "dataset.json").write_text(json.dumps({**json.loads((d / "dataset.json").read_text()),
                                                          "version": 1})), "field 'version' is 1"),
    (lambda d: (d / "dataset.json").write_text(json.dumps({**json.loads((d / "dataset.json").read_text()),
                                                          "task": "juggling"})), "a 'juggling' dataset, not 'greeting'"),
    (lambda d: (d / "dataset.json").write_text(json.dumps({**json.loads((d / "dataset.json").read_text()),
                                                          "group_by": 3})), "field 'group_by'"),
    (lambda d: (d / "dataset.json").write_text("{"), "not valid JSON"),
    (lambda d: shutil.rmtree(d / "episodes" / "000005"), "field 'episodes' says 108"),
    (lambda d: (d / "episodes" / "000003" / "segments.json").write_text(json.dumps(
        [{"label": "sd", "actor": "human", "start_s": 0, "end_s": 1, "start_frame": 0, "end_frame": 15}])),
     "000003/segments.json: segment 0: field 'actor'"),
    (lambda d: (d / "episodes" / "000003" / "segments.json").write_text(json.dumps(
        [{"label": "sd", "actor": "robot", "start_s": 0, "end_frame": 15}])), "missing field 'end_s'"),
    (lambda d: (d / "episodes" / "000003" / "segments.json").write_text(json.dumps(
        [{"label": "sd", "actor": "robot", "start_s": 2, "end_s": 3, "start_frame": 30, "end_frame": 45},
         {"label": "reward", "actor": "robot", "start_s": 1, "end_s": 2, "start_frame": 15, "end_frame": 30}])),
     "sorted by start_s"),
    (lambda d: (d / "episodes" / "000004" / "meta.json").write_text(json.dumps({"duration_s": 20.0, "frames": 300})),
     "000004/meta.json: missing field 'participant'"),
])
def test_dataset_errors_name_the_file_and_field(data, tmp_path, edit, message):
    with pytest.raises(DatasetError, match=message.replace("(", r"\(")):
        load_dataset(broken_copy(data, tmp_path, edit), "greeting")


def test_tea_evaluation_accepts_any_order_the_demonstrations_allow(tmp_path):
    from learning.evaluate import demonstrated_precedence
    from learning.demonstrations import load_dataset
    from tea_segments import TEA, write_tea_dataset

    data = write_tea_dataset(tmp_path / "tea")
    precedence = demonstrated_precedence(load_dataset(data).episodes)
    # The demonstrations vary the middle three, so none of them is required before another.
    assert precedence["add_milk"] == {"turn_on_oven", "add_water"}
    assert precedence["stir"] == {"turn_on_oven", "add_water", "add_teabag", "add_sugar", "add_milk"}
    model_dir = train_model("tea", data, tmp_path / "model")
    metrics = evaluate(model_dir, data, observations="oracle")
    assert metrics["criterion"] == "partial_order"
    assert metrics["session_accuracy"] == 1.0 and metrics["atomic_accuracy"] == 1.0
    orders = {tuple(s["taken"]) for s in metrics["per_session"]}
    assert all(sorted(order) == sorted(TEA) for order in orders)


def test_an_internal_error_keeps_its_traceback_and_a_distinct_exit_status(monkeypatch, capsys, tmp_path):
    import learning.train
    from formats.errors import INTERNAL_ERROR_EXIT

    def broken(*args, **kwargs):
        raise KeyError("a bug of ours")

    monkeypatch.setattr(learning.train, "train_model", broken)
    status = main(["train", "greeting", "--data", str(tmp_path), "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err
    assert status == INTERNAL_ERROR_EXIT != 2
    assert "Traceback" in err and "KeyError: 'a bug of ours'" in err and "internal error" in err
