"""The dataset writer: layout, per-episode seeds independent of workers, atomic episodes, resume."""

import json
import os

import numpy as np
import pytest

from formats.atomic import write_json_atomic as write_json
from formats.dataset import DatasetHeader, Segment, episode_dir
from formats.errors import UserError
from sim.generation import generate


def _header(episodes=4, seed=3):
    return DatasetHeader(task="toy", labels=("a", "b"), actors={"a": "robot", "b": "human"}, fps=10,
                         width=8, height=8, cameras=("demo",), render_preset="fast", seed=seed,
                         episodes=episodes)


def toy_episode(index, seed_seq, folder):
    rng = np.random.default_rng(seed_seq)
    start = float(rng.uniform(0, 1))
    segments = [Segment.from_times("a", "robot", start, start + 1.0, fps=10).to_json()]
    write_json(folder / "segments.json", segments)
    return {"seed": int(seed_seq.generate_state(1)[0]), "success": True, "frames": 20, "start": start}


def crash_on_two(index, seed_seq, folder):
    if index == 2:
        (folder / "partial.bin").write_bytes(b"half")
        raise RuntimeError("killed mid-episode")
    return toy_episode(index, seed_seq, folder)


def _read(root):
    return [json.loads((episode_dir(root, i) / "segments.json").read_text()) for i in range(4)]


def test_layout_and_frame_bounds(tmp_path):
    generate(_header(), tmp_path, toy_episode, progress=False)
    header = json.loads((tmp_path / "dataset.json").read_text())
    assert header["format"] == "tlfd-dataset" and header["version"] == 3 and header["group_by"] is None and header["episodes"] == 4
    assert sorted(os.listdir(tmp_path / "episodes")) == ["000000", "000001", "000002", "000003"]
    seg = _read(tmp_path)[0][0]
    assert seg["start_frame"] == int(np.ceil(seg["start_s"] * 10)) and seg["end_frame"] - seg["start_frame"] == 10


def test_workers_give_the_same_dataset(tmp_path):
    generate(_header(), tmp_path / "one", toy_episode, workers=1, progress=False)
    generate(_header(), tmp_path / "two", toy_episode, workers=2, progress=False)
    assert _read(tmp_path / "one") == _read(tmp_path / "two")


def test_an_interrupted_run_leaves_no_half_episode_and_a_rerun_completes_it(tmp_path):
    with pytest.raises(RuntimeError, match="killed"):
        generate(_header(), tmp_path, crash_on_two, progress=False)
    assert not (episode_dir(tmp_path, 2)).exists()
    done_before = (episode_dir(tmp_path, 1) / "meta.json").stat().st_mtime_ns
    metas = generate(_header(), tmp_path, toy_episode, progress=False)
    assert len(metas) == 4 and all(m["success"] for m in metas)
    assert (episode_dir(tmp_path, 1) / "meta.json").stat().st_mtime_ns == done_before, "finished episodes are kept"
    assert not list((tmp_path / "episodes").glob(".*")), "no temporary folder remains"
    fresh = tmp_path / "fresh"
    generate(_header(), fresh, toy_episode, progress=False)
    assert _read(tmp_path) == _read(fresh)


def test_a_folder_made_with_other_settings_is_refused(tmp_path):
    generate(_header(seed=3), tmp_path, toy_episode, progress=False)
    with pytest.raises(UserError, match="seed"):
        generate(_header(seed=4), tmp_path, toy_episode, progress=False)
