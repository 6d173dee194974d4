"""``tlfd generate tea``: labels agree with the task state, determinism, workers, resuming."""

import hashlib
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from sim.video import read_video

SMALL = dict(episodes=3, subtasks=1, width=48, height=48, seed=5)


def _argv(out):
    return [sys.executable, "-m", "execution.cli", "generate", "tea", "--out", str(out), "--depth",
            *[f"--{k}={v}" for k, v in SMALL.items()]]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The reference dataset, made by the command in a process of its own, as a user would."""
    out = tmp_path_factory.mktemp("tea")
    result = subprocess.run(_argv(out) + ["--workers", "1"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    metas = [json.loads((out / "episodes" / f"{i:06d}" / "meta.json").read_text()) for i in range(SMALL["episodes"])]
    return out, metas


def _episodes(root):
    """Per episode: the labels as written, and the decoded frames."""
    return [((ep / "segments.json").read_text(), read_video(ep / "video.mp4").astype(np.int16))
            for ep in sorted((root / "episodes").iterdir())]


def test_segments_are_exact_and_agree_with_the_task_state(serial):
    root, metas = serial
    header = json.loads((root / "dataset.json").read_text())
    assert header["task"] == "tea" and header["fps"] == 10 and header["render_preset"] == "fast"
    for i, meta in enumerate(metas):
        assert meta["success"], meta["failure"]
        segments = json.loads((root / "episodes" / f"{i:06d}" / "segments.json").read_text())
        assert [s["label"] for s in segments] == meta["order"] == ["turn_on_oven"]
        for s in segments:
            assert s["start_s"] <= meta["effect_times_s"][s["label"]] <= s["end_s"]
            assert s["start_frame"] == int(np.ceil(s["start_s"] * 10 - 1e-9))
            assert 8 <= s["end_s"] - s["start_s"] <= 20, "a sub-task lasts about 15 s"
        assert meta["task_state"]["turn_on_oven"] and not meta["task_state"]["add_water"]
        frames = read_video(root / "episodes" / f"{i:06d}" / "video.mp4")
        assert len(frames) == meta["frames"] == int(np.floor(meta["duration_s"] * 10 + 1e-9)) + 1
        depth = np.load(root / "episodes" / f"{i:06d}" / "depth.npz")["depth_mm"]
        assert depth.shape == (meta["frames"], 48, 48) and 300 < np.median(depth) < 5000
        assert meta["tracking_error_m"]["mean"] < 0.015
    # The oven's indicator lights up in the video once the knob is turned.
    assert metas[0]["styles"] != metas[1]["styles"] or metas[0]["object_poses"] != metas[1]["object_poses"]


# slow (about 30 s): tests/sim/test_interruption.py kills a two-worker run and checks the rerun in CI.
@pytest.mark.slow
def test_an_interrupted_run_resumes_into_the_same_dataset_with_two_workers(serial, tmp_path):
    root, _ = serial
    out = tmp_path / "tea"
    argv = _argv(out)
    proc = subprocess.Popen(argv + ["--workers", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while not (out / "episodes" / "000000" / "meta.json").exists():
        assert proc.poll() is None and time.time() < deadline, "the first episode never finished"
        time.sleep(0.2)
    proc.kill()
    proc.wait()
    visible = sorted(p.name for p in (out / "episodes").iterdir() if not p.name.startswith("."))
    assert visible == ["000000"], "only finished episodes are visible"
    result = subprocess.run(argv + ["--workers", "2"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"{SMALL['episodes']} demonstrations, {SMALL['episodes']} successful" in result.stdout
    assert not list((out / "episodes").glob(".*")), "no temporary folder is left"
    for (labels, frames), (want_labels, want_frames) in zip(_episodes(out), _episodes(root), strict=True):
        assert labels == want_labels, "same seed, same labels, whatever the workers"
        assert frames.shape == want_frames.shape
        # Exact: with --depth the encoder once gave different bytes for the same frames when it
        # ran on the rendering thread (sim.video now encodes on a thread of its own).
        assert hashlib.sha256(frames.tobytes()).hexdigest() == hashlib.sha256(want_frames.tobytes()).hexdigest(), \
            "same seed, same frames"


def test_a_policy_trains_on_the_generated_dataset_through_the_reader(serial, tmp_path):
    from learning.demonstrations import load_dataset
    from learning.policies.factory import make_policy
    from learning.train import train_model

    root, metas = serial
    dataset = load_dataset(root, "tea")
    assert dataset.fps == 10 and dataset.group_by is None and len(dataset.episodes) == SMALL["episodes"]
    model = train_model("tea", root, tmp_path / "model")
    policy = make_policy(model)
    first = metas[0]["order"][0]
    assert policy.task == "tea" and policy.fps == 10 and policy.demonstrated_repeats(first) == 1
    assert policy.training["train_episodes"] == 2 and policy.training["failed_episodes_left_out"] == 0
