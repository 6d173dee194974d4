"""The property of failed demonstrations, through ``tlfd``: with failures made likely, every dataset
``generate`` writes passes ``validate`` and trains, for both tasks, and ``generate`` exits 0 when it
wrote the dataset asked for."""

from __future__ import annotations

import functools
import json

import pytest

from execution.cli import main
from sim.tasks.tea import dataset as tea_dataset

TINY_TEA = ["--subtasks", "1", "--width", "8", "--height", "8"]


@pytest.fixture
def slipping_grasps(monkeypatch):
    """Tea's generator with grasps that slip (the world's injected fault) at the given probability."""
    original = tea_dataset.generate_tea

    def slip(probability: float) -> None:
        monkeypatch.setattr(tea_dataset, "generate_tea", functools.partial(original, grasp_slip=probability))
    return slip


def _generate_validate_train(task, data, model, generate_args, capsys):
    assert main(["generate", task, "--out", str(data), *generate_args]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert main(["validate", str(data)]) == 0, capsys.readouterr().out
    capsys.readouterr()
    assert main(["train", task, "--data", str(data), "--out", str(model)]) == 0
    return summary, capsys.readouterr().out


def test_tea_with_slipping_grasps_validates_trains_and_evaluates(slipping_grasps, tmp_path, capsys):
    # Seed 0 at slip probability 0.5: the first two demonstrations slip, the next three succeed.
    slipping_grasps(0.5)
    data, model = tmp_path / "data", tmp_path / "model"
    summary, trained = _generate_validate_train("tea", data, model, ["--successful", "3", "--seed", "0", *TINY_TEA],
                                                capsys)
    assert summary == f"{data}: 5 demonstrations, 3 successful, 2 failed (episodes 0, 1)"
    header = json.loads((data / "dataset.json").read_text())
    assert header["episodes"] == 5 and header["successful"] == 3 and header["failed_episodes"] == [0, 1]
    assert header["grasp_slip"] == 0.5
    for index in (0, 1):
        meta = json.loads((data / "episodes" / f"{index:06d}" / "meta.json").read_text())
        assert "the grasp slipped" in meta["failure"]
    assert "2 failed demonstration(s) left out" in trained
    assert json.loads((model / "model.json").read_text()) is not None
    assert main(["evaluate", "tea", "--model", str(model), "--data", str(data), "--split", "all"]) == 0
    assert "2 failed demonstration(s) left out" in capsys.readouterr().out


def test_greeting_asked_for_successful_sessions_validates_and_trains(tmp_path, capsys):
    data, model = tmp_path / "data", tmp_path / "model"
    summary, trained = _generate_validate_train(
        "greeting", data, model, ["--successful", "3", "--participants", "3", "--seed", "38", "--width", "32",
                                  "--height", "24"], capsys)
    assert "3 sessions" in summary
    assert json.loads((data / "dataset.json").read_text())["successful"] == 3
    assert "no failed demonstrations" in trained


def test_episodes_and_successful_are_one_or_the_other(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", "tea", "--episodes", "2", "--successful", "2", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", "tea", "--out", str(tmp_path)])
    assert exit_info.value.code == 2 and "--episodes --successful" in capsys.readouterr().err


def test_generate_help_states_the_exit_statuses(capsys):
    with pytest.raises(SystemExit):
        main(["generate", "tea", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "Exit status: 0 when the dataset asked for is written, failed demonstrations included; 1 when " \
           "--successful N" in text


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_tea_over_seeds_with_two_sub_tasks_and_slips(slipping_grasps, tmp_path, capsys, seed):
    """Slow (about two minutes a seed on one core): two sub-tasks, so that the second can also fail
    before it starts (after the first knocked something over)."""
    slipping_grasps(0.3)
    _generate_validate_train("tea", tmp_path / "data", tmp_path / "model",
                             ["--successful", "3", "--seed", str(seed), "--order", "varied", "--subtasks", "2",
                              "--width", "8", "--height", "8"], capsys)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_greeting_over_seeds(tmp_path, capsys, seed):
    _generate_validate_train("greeting", tmp_path / "data", tmp_path / "model",
                             ["--episodes", "6", "--participants", "3", "--max-prompts", "2", "--seed", str(seed),
                              "--width", "32", "--height", "24"], capsys)


@pytest.mark.slow
def test_the_reported_reproduction(tmp_path, capsys):
    """The issue's reproduction at its own size (minutes on 2 cores)."""
    data, model = tmp_path / "D", tmp_path / "M"
    assert main(["generate", "tea", "--episodes", "24", "--order", "varied", "--seed", "555001", "--width", "112",
                 "--height", "112", "--workers", "2", "--out", str(data)]) == 0
    assert "1 failed (episode 4)" in capsys.readouterr().out
    assert main(["validate", str(data)]) == 0
    assert main(["train", "tea", "--features", "--data", str(data), "--out", str(model)]) == 0
