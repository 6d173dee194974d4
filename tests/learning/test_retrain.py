"""Training into an existing folder replaces it as a whole, or not at all, and never a user's folder."""

import json
import os
from pathlib import Path

import pytest
from greeting_segments import write_greeting_dataset

from execution.cli import main
from formats.errors import UserError
from learning.evaluate import evaluate
from learning.policies.itbn.modeling_itbn import ItbnPolicy
from learning.train import train_model


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)


@pytest.fixture
def old_model(data, tmp_path):
    """A trained and evaluated model, with a file of its owner's beside it."""
    model = train_model("greeting", data, tmp_path / "models" / "greeting")
    evaluate(model, data, observations="oracle")
    (model / "notes.txt").write_text("kept by hand\n")
    return model


def _files(root):
    """Every file under ``root`` and its bytes, hidden ones included."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_retraining_leaves_only_the_new_models_files(data, old_model, tmp_path):
    assert (old_model / "eval-oracle" / "metrics.json").is_file()
    other = write_greeting_dataset(tmp_path / "other", seed=3)
    lines = []
    assert train_model("greeting", other, old_model, report=lines.append) == old_model
    fresh = train_model("greeting", other, tmp_path / "fresh")
    assert set(_files(old_model)) == set(_files(fresh))
    assert (old_model / "model.json").read_bytes() == (fresh / "model.json").read_bytes()
    assert json.loads((old_model / "model.json").read_text())["training"]["dataset"] == str(other.resolve())
    assert sorted(p.name for p in old_model.parent.iterdir()) == ["greeting"], "a temporary folder was left"
    assert any(f"model: {old_model / 'model.json'}" in line for line in lines), "the report named the staging folder"


def test_a_training_that_fails_leaves_the_old_model_byte_identical(data, old_model, monkeypatch):
    before = _files(old_model)

    def broken(data, out_dir, config=None, report=None):
        (out_dir / "model.json").write_text("{half")
        raise RuntimeError("training broke")

    monkeypatch.setattr(ItbnPolicy, "train", broken)
    with pytest.raises(RuntimeError, match="training broke"):
        train_model("greeting", data, old_model)
    assert _files(old_model) == before
    assert sorted(p.name for p in old_model.parent.iterdir()) == ["greeting"]


def test_a_failed_rename_into_place_puts_the_old_model_back(data, old_model, monkeypatch):
    before = _files(old_model)
    replace = os.replace
    calls = []

    def second_fails(src, dst):
        if Path(dst).parent == old_model.parent:  # a rename of a whole folder, not one of a file's
            calls.append((src, dst))
            if len(calls) == 2:
                raise OSError(28, "No space left on device")
        return replace(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(OSError, match="No space left"):
        train_model("greeting", data, old_model)
    assert len(calls) == 3, "the old model was not renamed back"
    assert _files(old_model) == before
    assert sorted(p.name for p in old_model.parent.iterdir()) == ["greeting"]


def test_an_out_folder_of_unrelated_files_is_refused_and_untouched(data, tmp_path, capsys):
    documents = tmp_path / "Documents"
    (documents / "taxes").mkdir(parents=True)
    (documents / "taxes" / "2024.pdf").write_bytes(b"%PDF")
    (documents / "letter.txt").write_text("dear\n")
    before = _files(documents)
    with pytest.raises(UserError, match=r"Documents: a non-empty folder that is not a model \(no config.json\)"):
        train_model("greeting", data, documents)
    status = main(["train", "greeting", "--data", str(data), "--out", str(documents)])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and "not a model" in err
    assert _files(documents) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Documents"]


def test_an_out_path_that_is_a_file_is_refused(data, tmp_path):
    path = tmp_path / "model"
    path.write_text("not a folder\n")
    with pytest.raises(UserError, match="exists and is not a directory"):
        train_model("greeting", data, path)
    assert path.read_text() == "not a folder\n"


def test_an_empty_out_folder_is_trained_into(data, tmp_path):
    (tmp_path / "model").mkdir()
    model = train_model("greeting", data, tmp_path / "model")
    assert (model / "model.json").is_file() and (model / "config.json").is_file()
