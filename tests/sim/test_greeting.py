"""The greeting intervention: protocol, participants' behaviour, audio, motion, datasets, labels."""

import hashlib
import json

import numpy as np
import pytest

from sim.labels import LabelError, export_trlfd, import_trlfd, parse_trlfd, to_trlfd
from sim.tasks.greeting.protocol import ACTORS, VALID_COMBINATIONS, is_valid_response, plan_sessions, sample_participants
from sim.tasks.greeting.audio import SAMPLE_RATE, read_wav
from sim.tasks.greeting.dataset import generate_greeting
from sim.tasks.greeting.session import GreetingConfig, run_demonstration
from sim.video import read_video


def check_protocol(labels, segments, modalities, max_prompts):
    """The rules of the intervention, as a reviewer of a session would check them."""
    robot = [s for s in segments if s["actor"] == "robot"]
    assert robot[0]["label"] == "sd", "a session starts with the discriminative stimulus"
    assert robot[-1]["label"] in ("reward", "abort"), "a session ends with reward or abort"
    assert [s["label"] for s in robot[1:-1]] == ["prompt"] * (len(robot) - 2)
    assert len(robot) - 2 <= max_prompts
    for a, b in zip(robot, robot[1:]):
        assert a["end_s"] <= b["start_s"], "robot actions do not overlap"
    responses = [s for s in segments if s["label"] == "response"]
    if robot[-1]["label"] == "reward":
        assert is_valid_response(modalities), "a reward only after a valid response"
        assert len(responses) == 1 and responses[0]["end_s"] <= robot[-1]["start_s"]
    else:
        assert len(robot) - 2 == max_prompts, "abort only after the last allowed prompt"
        assert not responses


# 10-20 s a case: CI runs the case with up to two prompts, the others are slow.
@pytest.mark.parametrize("max_prompts", [pytest.param(0, marks=pytest.mark.slow), pytest.param(1, marks=pytest.mark.slow), 2])
def test_every_session_follows_the_protocol(max_prompts):
    rng = np.random.default_rng(5)
    person = sample_participants(1, rng)[0]
    plans = plan_sessions(12, 8, max_prompts, rng)  # 12 sessions, 8 of them compliant
    for k, plan in enumerate(plans):
        record = run_demonstration(person, plan, np.random.default_rng(k), GreetingConfig(render=False,
                                   max_prompts=max_prompts))
        segments = [s.to_json() for s in record.segments]
        check_protocol(record.actions, segments, plan.modalities, max_prompts)
        assert (record.actions[-1] == "reward") == plan.compliant
        if plan.compliant:
            # The participant answered the action the plan said: the sd or the k-th prompt.
            answered = [s for s in segments if s["actor"] == "robot"][plan.respond_to]
            response = next(s for s in segments if s["label"] == "response")
            assert answered["end_s"] < response["start_s"]
            assert all(s["label"] != "prompt" or s["start_s"] < response["start_s"] for s in segments)


def test_sessions_balance_the_study_response_combinations():
    plans = plan_sessions(18, 12, 1, np.random.default_rng(0))
    assert sum(p.compliant for p in plans) == 12
    combos = [p.modalities for p in plans if p.compliant]
    assert all(combos.count(c) == 2 for c in VALID_COMBINATIONS)
    assert sorted(p.modalities for p in plans if not p.compliant) == [(), (), (), ("gaze",), ("gaze",), ("gaze",)]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("greeting")
    generate_greeting(out, episodes=6, participants=2, seed=11, width=128, height=96, progress=False)
    return out


def _episodes(root):
    return sorted(p for p in (root / "episodes").iterdir() if p.is_dir())


def test_a_policy_trains_on_the_generated_dataset_through_the_reader(dataset, tmp_path):
    from learning.demonstrations import load_dataset
    from learning.policies.factory import make_policy
    from learning.train import train_model

    data = load_dataset(dataset, "greeting")
    assert data.group_by == "participant" and {e.group for e in data.episodes} == {"p00", "p01"}
    policy = make_policy(train_model("greeting", dataset, tmp_path / "model"))
    # One participant of two is held out: training sees the other's three sessions only.
    assert len(policy.training["test_groups"]) == 1 and policy.training["train_episodes"] == 3
    assert policy.fps == 15 and policy.demonstrated_repeats("sd") == 1


def test_dataset_layout_and_meta(dataset):
    header = json.loads((dataset / "dataset.json").read_text())
    assert header["task"] == "greeting" and header["fps"] == 15 and header["actors"] == ACTORS
    assert len(_episodes(dataset)) == 6
    for ep in _episodes(dataset):
        meta = json.loads((ep / "meta.json").read_text())
        segments = json.loads((ep / "segments.json").read_text())
        check_protocol(meta["actions"], segments, meta["response_modalities"], header["max_prompts"])
        assert meta["participant"] in ("p00", "p01")
        video = read_video(ep / "video.mp4")
        assert video.shape[1:] == (96, 128, 3) and len(video) == meta["frames"]
        assert abs(meta["frames"] / 15 - meta["duration_s"]) < 0.2
        assert max(s["end_frame"] for s in segments) <= meta["frames"]
        assert len(read_wav(ep / "audio.wav")) == pytest.approx(meta["duration_s"] * SAMPLE_RATE, abs=2)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_audio_has_speech_inside_utterances_and_little_outside(dataset):
    for ep in _episodes(dataset):
        audio = read_wav(ep / "audio.wav")
        segments = json.loads((ep / "segments.json").read_text())
        meta = json.loads((ep / "meta.json").read_text())
        quiet = np.ones(len(audio), bool)
        for s in segments:
            quiet[max(0, int((s["start_s"] - 0.3) * SAMPLE_RATE)):int((s["end_s"] + 0.3) * SAMPLE_RATE)] = False
        noise = _rms(audio[quiet])
        for s in segments:
            inside = _rms(audio[int(s["start_s"] * SAMPLE_RATE):int(s["end_s"] * SAMPLE_RATE)])
            if s["actor"] == "robot" or "speech" in meta["response_modalities"]:
                assert inside > 5 * noise, f"{ep.name} {s['label']}: speech {inside:.4f} vs noise {noise:.4f}"
            else:
                assert inside < 2 * noise, f"{ep.name}: a silent response is silent"


def test_a_wave_shows_as_motion_in_the_head_camera(dataset):
    waves = 0
    for ep in _episodes(dataset):
        meta = json.loads((ep / "meta.json").read_text())
        segments = json.loads((ep / "segments.json").read_text())
        frames = read_video(ep / "video.mp4").astype(float)
        motion = np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3))
        busy = np.zeros(len(motion), bool)
        for s in segments:
            busy[max(0, s["start_frame"] - 3):s["end_frame"] + 3] = True
        idle = motion[~busy].mean()
        for s in segments:
            if s["label"] == "response" and "gesture" in meta["response_modalities"]:
                waves += 1
                assert motion[s["start_frame"]:s["end_frame"] - 1].mean() > 3 * idle
    assert waves >= 1


# slow (15-20 s): in CI, tests/sim/test_interruption.py checks a two-worker run, killed and resumed,
# against a one-worker one, byte for byte, and tests/execution/test_ray_executor.py one on Ray.
@pytest.mark.slow
def test_same_seed_same_dataset_whatever_the_workers(dataset, tmp_path):
    generate_greeting(tmp_path, episodes=6, participants=2, seed=11, width=128, height=96, workers=2,
                      progress=False)

    def digest(root):
        h = hashlib.sha256()
        for ep in _episodes(root):
            h.update((ep / "segments.json").read_bytes())
            h.update(read_video(ep / "video.mp4").tobytes())
            h.update((ep / "audio.wav").read_bytes())
        return h.hexdigest()

    assert digest(tmp_path) == digest(dataset)


def test_trlfd_labels_round_trip(dataset, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(dataset, copy)
    before = {ep.name: (ep / "segments.json").read_text() for ep in _episodes(copy)}
    export_trlfd(copy)
    first = (_episodes(copy)[0] / "labels.trlfd.txt").read_text().splitlines()
    assert first[0].startswith("sd_s ") and all(line.split()[0][-2:] in ("_s", "_e") for line in first)
    import_trlfd(copy)
    assert {ep.name: (ep / "segments.json").read_text() for ep in _episodes(copy)} == before


@pytest.mark.parametrize("text, message", [
    ("sd_s 1.0\n", "sd_s at 1.0 s has no sd_e"),
    ("sd_s 2.0\nsd_e 1.5\n", "ends at 1.5 s, before its start"),
    ("hello_s 1.0\nhello_e 2.0\n", "unknown event 'hello'"),
    ("sd_e 1.0\n", "sd_e has no sd_s"),
    ("sd_s one\n", "'one' is not a time"),
])
def test_trlfd_labeller_mistakes_are_reported_with_their_line(text, message):
    with pytest.raises(LabelError, match=message) as info:
        parse_trlfd(text, ACTORS, 15, "labels.txt")
    assert str(info.value).startswith("labels.txt:")


def test_trlfd_text_orders_boundaries_in_time():
    text = to_trlfd([{"label": "sd", "start_s": 0.5, "end_s": 2.0}, {"label": "response", "start_s": 1.5, "end_s": 3.0}])
    assert text.split() == ["sd_s", "0.500000", "response_s", "1.500000", "sd_e", "2.000000", "response_e", "3.000000"]
    assert [s.label for s in parse_trlfd(text, ACTORS, 15)] == ["sd", "response"]
