"""``tlfd labels import`` and ``export`` write every file or none."""

import pytest
from greeting_segments import write_greeting_dataset

import sim.labels
from formats.errors import DatasetError, UserError
from sim.labels import TRLFD_FILE, export_trlfd, import_trlfd


def _episodes(root):
    return sorted(p for p in (root / "episodes").iterdir() if p.is_dir())


def _files(root):
    """Every file under ``root`` and its bytes, hidden ones included."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def relabelled(tmp_path):
    """A dataset whose label files, once imported, would change every ``segments.json``."""
    root = write_greeting_dataset(tmp_path / "data", participants=2, sessions=3)
    export_trlfd(root)
    for episode in _episodes(root):
        path = episode / TRLFD_FILE
        lines = [line.split() for line in path.read_text().splitlines()]
        path.write_text("".join(f"{event} {float(time) + 0.25:.6f}\n" for event, time in lines))
    return root


def _fail_on_second_call(monkeypatch, name):
    write = getattr(sim.labels, name)
    calls = []

    def failing(path, content):
        calls.append(path)
        if len(calls) == 2:
            raise PermissionError(13, "Permission denied", str(path))
        return write(path, content)

    monkeypatch.setattr(sim.labels, name, failing)
    return calls


def test_import_with_one_failed_write_changes_no_segments(relabelled, monkeypatch):
    before = _files(relabelled)
    calls = _fail_on_second_call(monkeypatch, "write_json_atomic")
    with pytest.raises(UserError, match=r"000001/segments.json: cannot write.*Permission denied.*nothing was written"):
        import_trlfd(relabelled)
    assert len(calls) == 2
    assert _files(relabelled) == before, "a segments.json changed, or a temporary file was left behind"


def test_import_refuses_a_segments_path_that_is_not_a_file_before_writing_any(relabelled):
    target = _episodes(relabelled)[-1] / "segments.json"
    target.unlink()
    target.mkdir()
    before = _files(relabelled)
    with pytest.raises(UserError, match=r"segments.json: exists and is not a file"):
        import_trlfd(relabelled)
    assert _files(relabelled) == before


def test_import_replaces_every_segments_file_and_leaves_no_temporary(relabelled):
    before = _files(relabelled)
    written = import_trlfd(relabelled)
    after = _files(relabelled)
    assert written == [ep / "segments.json" for ep in _episodes(relabelled)]
    assert set(after) == set(before)
    assert all(after[name] != before[name] for name in before if name.endswith("segments.json"))


@pytest.mark.parametrize("damage, message", [
    (lambda path: path.unlink(), r"000003/segments.json: no such file"),
    (lambda path: path.write_text("[{"), r"000003/segments.json: not valid JSON"),
    (lambda path: path.write_text('[{"label": "sd"}]'), r"000003/segments.json: segment 0: missing field 'actor'"),
])
def test_export_with_one_missing_or_malformed_segments_writes_no_label_file(tmp_path, damage, message):
    root = write_greeting_dataset(tmp_path / "data", participants=2, sessions=3)
    damage(_episodes(root)[3] / "segments.json")
    before = _files(root)
    with pytest.raises(DatasetError, match=message):
        export_trlfd(root)
    assert _files(root) == before
    assert not list(root.rglob(f"*{TRLFD_FILE}*"))


def test_export_with_one_failed_write_writes_no_label_file(tmp_path, monkeypatch):
    root = write_greeting_dataset(tmp_path / "data", participants=2, sessions=3)
    before = _files(root)
    _fail_on_second_call(monkeypatch, "write_text_atomic")
    with pytest.raises(UserError, match="nothing was written"):
        export_trlfd(root)
    assert _files(root) == before
