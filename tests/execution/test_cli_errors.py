"""Errors a user can act on end in one line naming the option or the file, with exit status 2."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from greeting_segments import write_greeting_dataset

from execution.cli import main
from learning.train import train_model

UNWRITABLE = Path("/sys/tlfd-test-output")  # sysfs refuses new entries, even to root


def _unwritable_available() -> bool:
    try:
        UNWRITABLE.mkdir()
    except OSError:
        return True
    os.rmdir(UNWRITABLE)
    return False


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    data = write_greeting_dataset(root / "data")
    return data, train_model("greeting", data, root / "model")


def one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert all(needle in err for needle in needles), err
    return err


@pytest.mark.skipif(not _unwritable_available(), reason="needs a folder that refuses writes even to root")
@pytest.mark.parametrize("command", ["generate", "train", "evaluate", "rollout", "render"])
def test_an_unwritable_out_is_one_line_and_exit_two(trained, capsys, command):
    data, model = trained
    argv = {
        "generate": ["generate", "greeting", "--episodes", "1", "--participants", "1", "--width", "32",
                     "--height", "24", "--out", str(UNWRITABLE)],
        "train": ["train", "greeting", "--data", str(data), "--out", str(UNWRITABLE)],
        "evaluate": ["evaluate", "greeting", "--model", str(model), "--data", str(data), "--out", str(UNWRITABLE)],
        "rollout": ["rollout", "greeting", "--model", str(model), "--episodes", "1", "--no-render",
                    "--out", str(UNWRITABLE)],
        "render": ["render", "tea", "--out", str(UNWRITABLE / "x.png"), "--width", "32", "--height", "24"],
    }[command]
    assert main(argv) == 2
    one_line_error(capsys, "tlfd: error: ", str(UNWRITABLE))


@pytest.mark.parametrize("command", ["generate", "train", "evaluate", "rollout"])
def test_an_out_that_is_a_file_is_refused_before_anything_runs(trained, tmp_path, capsys, command):
    data, model = trained
    afile = tmp_path / "a-file"
    afile.write_text("mine")
    argv = {
        "generate": ["generate", "greeting", "--episodes", "1", "--participants", "1", "--out", str(afile)],
        "train": ["train", "greeting", "--data", str(data), "--out", str(afile)],
        "evaluate": ["evaluate", "greeting", "--model", str(model), "--data", str(data), "--out", str(afile)],
        "rollout": ["rollout", "greeting", "--model", str(model), "--episodes", "1", "--out", str(afile)],
    }[command]
    with pytest.raises(SystemExit) as stopped:
        main(argv)
    assert stopped.value.code == 2 and afile.read_text() == "mine"
    one_line_error(capsys, "argument --out", "exists and is not a folder")


@pytest.mark.parametrize("option, value, expected", [
    ("--seed", "-1", "argument --seed: must be an integer >= 0, got '-1'"),
    ("--width", "0", "argument --width: must be an integer >= 1, got '0'"),
    ("--episodes", "two", "argument --episodes: must be an integer >= 1, got 'two'"),
    ("--workers", "0", "argument --workers: must be an integer >= 1"),
])
def test_bad_numbers_name_their_option(trained, tmp_path, capsys, option, value, expected):
    _, model = trained
    argv = ["rollout", "greeting", "--model", str(model), "--episodes", "1", "--out", str(tmp_path / "r"),
            option, value]
    with pytest.raises(SystemExit) as stopped:
        main(argv)
    assert stopped.value.code == 2 and not (tmp_path / "r").exists()
    one_line_error(capsys, expected)


@pytest.mark.parametrize("command", ["generate", "rollout"])
@pytest.mark.parametrize("options, expected", [
    (["--executor", "ray"], "tlfd: error: --executor ray needs Ray, which is not installed: "
                            "pip install 'temporal-lfd[ray]'"),
    (["--address", "head:6379"], "tlfd: error: --address names a Ray cluster: it goes with the ray executor"),
])
def test_executor_options_without_ray_are_one_line(trained, tmp_path, capsys, monkeypatch, command, options, expected):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed: import ray fails
    _, model = trained
    argv = {
        "generate": ["generate", "greeting", "--episodes", "1", "--participants", "1", "--out", str(tmp_path / "r")],
        "rollout": ["rollout", "greeting", "--model", str(model), "--episodes", "1", "--out", str(tmp_path / "r")],
    }[command]
    assert main(argv + options) == 2 and not (tmp_path / "r").exists()
    assert one_line_error(capsys, expected) == expected + "\n"
