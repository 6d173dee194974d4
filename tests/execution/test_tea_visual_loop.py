"""The tea loop that sees: a feature policy (``tlfd train tea --features``) watches the rendered camera,
chooses sub-tasks while the robot is idle, and is told nothing else; frames can be lost."""

from __future__ import annotations

import json

import numpy as np
import pytest

from execution.cli import main
from execution.rollout import rollout_seeds
from execution.runtime import FrameDrop, ObserverSpec, camera_frames
from execution.tasks.tea import run_tea_episode
from learning.perception.configuration_itr import ItrConfig
from learning.perception.window import PerceptionWindow
from learning.policies.factory import make_policy
from learning.policies.bc.modeling_bc import BcFeaturePolicy
from learning.policies.completion import CompletionCheck
from learning.policies.maxent.modeling_maxent import MaxEntFeaturePolicy
from learning.policies.pretrained import CameraFrames, VisualPolicy

TINY = ItrConfig(image_size=32, clip_frames=16, channels=[8, 16], bottleneck=8, epochs=2, frames_per_clip=4,
                 crop_pixels=2, gcn_hidden=16, gcn_epochs=4, spatial_epochs=4, threads=1)


@pytest.fixture(scope="module")
def trained(tiny_tea, tmp_path_factory):
    """The max-entropy policy on the features of ``tiny_tea`` (tests/conftest.py: four 32x32
    demonstrations of the first two sub-tasks)."""
    root = tmp_path_factory.mktemp("tea-visual")
    data = tiny_tea
    TINY.save(root / "itr.json")
    assert main(["train", "tea", "--features", "--features-config", str(root / "itr.json"), "--top-features", "6",
                 "--data", str(data), "--out", str(root / "maxent")]) == 0
    return data, root


def test_train_tea_features_names_the_feature_policy_in_config_json(trained, tmp_path, capsys):
    data, root = trained
    config = json.loads((root / "maxent" / "config.json").read_text())
    assert config["type"] == "maxent" and config["top_features"] == 6
    policy = make_policy(root / "maxent")
    assert isinstance(policy, MaxEntFeaturePolicy) and policy.task == "tea"
    # The demonstrations did two sub-tasks: the last of them ends the task, as far as the policy learned.
    assert policy.record["terminal"] == ["add_water"]
    assert len(policy.features) == 6
    assert json.loads((root / "maxent" / "features" / "policies.json").read_text())["features"] == policy.features
    # A feature policy without the features is a one-line error.
    assert main(["train", "tea", "--policy", "bc", "--data", str(data), "--out", str(tmp_path / "m")]) == 2
    assert "--features" in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_policy_sees_camera_frames_only_and_chooses_while_the_robot_is_idle(trained):
    _, root = trained
    policy = make_policy(root / "maxent")
    seen, asked = [], []
    see, decide = policy.see, policy.decide

    def recording_see(frames):
        seen.append(frames)
        return see(frames)

    def recording_decide(t):
        asked.append(t)
        return decide(t)

    policy.see, policy.decide = recording_see, recording_decide
    seed = rollout_seeds(5, 1)[0]
    record = run_tea_episode(policy, 0, seed, ObserverSpec("learned"), width=32, height=32, max_duration_s=16.0)
    # Its inputs: CameraFrames (times and pixels, nothing else) and the time of each question.
    assert seen and all(type(f) is CameraFrames for f in seen)
    assert not hasattr(seen[0], "__dict__") and set(CameraFrames.__slots__) == {"times", "frames"}
    assert all(type(t) is float for t in asked)
    # Every filmed frame reached it once (windows of 10 frames every 10), and it chose sub-tasks.
    times = np.concatenate([f.times for f in seen])
    assert len(times) == len(np.unique(times)) == record["windows"] * 10
    # A skill takes about 13 s: one decision at the first second, the next once it has ended.
    assert len(record["decisions"]) >= 2 and record["decisions"][0]["t"] == pytest.approx(1.0)
    assert all(d["action"] in ("turn_on_oven", "add_water") for d in record["decisions"])
    assert record["actions"]  # the chosen skills ran in the simulator
    # It was asked only while no skill was running: never between a skill's start and its end.
    for label, start, end in record["action_times_s"]:
        assert not any(start < t < end - 1e-6 for t in asked), (label, start, end)
    # The two sub-tasks it learned never finish tea: the episode ends at the time limit, judged by the task state.
    assert not record["success"] and record["duration_s"] == pytest.approx(16.0, abs=0.01)
    # The executor-report and window inputs of other policies are not in its interface at all.
    assert policy.inputs == "frames" and not hasattr(policy, "action_finished") and not hasattr(policy, "step")
    with pytest.raises(TypeError):
        VisualPolicy.see(policy, PerceptionWindow(0.0, 1.0, np.zeros(1), np.zeros((1, 32, 32, 3), np.uint8)))


def test_the_timed_ablation_takes_an_attempt_too_short_to_be_the_subtask_as_not_done(trained):
    data, root = trained
    policy = make_policy(root / "maxent")
    policy.config.attempt_check = "timed"  # the ablation of config.json; "seen" is the default
    # model.json keeps each sub-task's shortest demonstrated duration (from the training split).
    train = set(policy.training["features"]["split"]["train_episodes"])
    shortest = {}
    for path in sorted((data / "episodes").glob("*/segments.json")):
        if int(path.parent.name) in train:
            for segment in json.loads(path.read_text()):
                duration = segment["end_s"] - segment["start_s"]
                shortest[segment["label"]] = min(shortest.get(segment["label"], duration), duration)
    assert set(policy.record["durations_s"]) == {"turn_on_oven", "add_water"}
    assert policy.record["durations_s"] == pytest.approx(shortest, abs=1e-6)
    rng = np.random.default_rng(0)

    def film(start: float, end: float) -> int:
        times = np.round(np.arange(start + 0.1, end + 1e-9, 0.1), 6)
        policy.see(CameraFrames(times, rng.integers(0, 255, (len(times), 32, 32, 3), dtype=np.uint8)))
        return len(times)

    film(0.0, 1.0)
    first = policy.decide(1.0)
    before = policy.snapshot(1.0)
    history, done = policy._history, policy._done
    # An attempt seen for 3 s, far less than 0.9 of the shortest demonstration: not done. The policy
    # decides again from the state before it, so it chooses the same sub-task with the same odds.
    film(1.0, 4.0)
    assert policy.decide(4.0) == first
    again = policy.snapshot(4.0)
    assert again.candidates == before.candidates and "taken as not done" in again.text
    assert policy._history is history and policy._done is done  # the attempt left no trace in the memory
    # An attempt as long as the demonstrations: a new state from its own frames (those since 4.0 s only).
    span = policy.config.attempt_share * policy.record["durations_s"][first] + 0.5
    frames = film(4.0, 4.0 + span)
    policy.decide(4.0 + span)
    after = policy.snapshot(4.0 + span)
    assert "taken as not done" not in after.text and f"a clip of {frames} frames" in after.text
    assert policy._history is not history
    # attempt_share 0 takes every attempt as done.
    policy.reset()
    policy.config.attempt_share = 0.0
    film(0.0, 1.0)
    policy.decide(1.0)
    film(1.0, 2.0)
    policy.decide(2.0)
    assert "taken as not done" not in policy.snapshot(2.0).text


def test_frame_drop_one_times_out_without_a_decision(trained, tmp_path, capsys):
    _, root = trained
    out = tmp_path / "r"
    assert main(["rollout", "tea", "--model", str(root / "maxent"), "--observer", "learned", "--episodes", "1",
                 "--frame-drop", "1.0", "--time-limit", "4", "--out", str(out)]) == 0
    episode = json.loads((out / "eval_info.json").read_text())["per_episode"][0]
    assert not episode["success"] and episode["failure"].startswith("no turn_off_oven within 4 s")
    assert episode["decisions"] == [] and episode["actions"] == []
    assert episode["frames_lost"] == episode["frames_filmed"] == 40
    # A feature policy is its own perception: a ground-truth observer is refused, in one line.
    assert main(["rollout", "tea", "--model", str(root / "maxent"), "--episodes", "1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--observer learned" in capsys.readouterr().err.strip().splitlines()[-1]
    with pytest.raises(SystemExit) as stopped:
        main(["rollout", "tea", "--model", str(root / "maxent"), "--observer", "learned", "--episodes", "1",
              "--frame-drop", "1.5", "--out", str(tmp_path / "o")])
    assert stopped.value.code == 2 and "--frame-drop" in capsys.readouterr().err


def test_grasp_slip_fails_the_grasps_and_a_seeing_policy_goes_on_choosing(trained, tmp_path, capsys):
    _, root = trained
    out = tmp_path / "r"
    assert main(["rollout", "tea", "--model", str(root / "maxent"), "--observer", "learned", "--episodes", "1",
                 "--grasp-slip", "1.0", "--time-limit", "24", "--out", str(out)]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    episode = info["per_episode"][0]
    # Both learned sub-tasks grasp (the knob, the pitcher): every attempt fails at its grasp, and the
    # policy, which sees rather than being told, goes on choosing until the time limit. After each
    # failure the executor opens the hand and takes the arms back to rest before the next choice,
    # so every attempt fails at its grasp again, not at a precondition the last one left unmet.
    assert len(episode["actions"]) >= 2 and len(episode["failed_skills"]) == len(episode["actions"])
    assert all("slipped" in reason for _, reason in episode["failed_skills"])
    recoveries = episode["recoveries"]
    assert len(recoveries) >= len(episode["actions"]) - 1 and all(ok for ok, *_ in recoveries)
    for (_, _, failed_end), (_, _, start, end), (_, next_start, _) in zip(
            episode["action_times_s"], recoveries, episode["action_times_s"][1:]):
        assert start == failed_end and next_start >= end > start + 2.0  # the robot was busy recovering
    assert not episode["success"] and not episode["recovered"] and episode["failure"].startswith("no turn_off_oven")
    assert info["grasp_slip"] == 1.0 and info["recovery"] == {"episodes_with_failed_skill": 1, "recovered": 0}
    # Out of range, or on a task with no grasps: one line, exit 2.
    with pytest.raises(SystemExit) as stopped:
        main(["rollout", "tea", "--model", str(root / "maxent"), "--observer", "learned", "--episodes", "1",
              "--grasp-slip", "2", "--out", str(tmp_path / "o")])
    assert stopped.value.code == 2 and "--grasp-slip" in capsys.readouterr().err


def test_the_bc_baseline_reads_the_same_features_and_state(trained, tmp_path):
    import shutil

    from learning.policies.bc.configuration_bc import BcConfig

    _, root = trained
    # The features' training fitted both policies (features/policies.json, bc.pt); a model folder
    # whose config.json names bc runs the baseline on them.
    shutil.copytree(root / "maxent", tmp_path / "bc")
    BcConfig(top_features=6).save(tmp_path / "bc" / "config.json")
    policy = make_policy(tmp_path / "bc")
    assert isinstance(policy, BcFeaturePolicy)
    maxent = make_policy(root / "maxent")
    assert policy.features == maxent.features
    frames = np.zeros((3, 32, 32, 3), np.uint8)
    for p in (policy, maxent):
        p.see(CameraFrames(np.array([0.0, 0.1, 0.2]), frames))
        assert p.decide(0.3) in p.labels
        assert p.decide(0.4) is None  # nothing new seen: no new decision
        assert p.snapshot(0.4).images["clip"].shape == (32, 32 * 8, 3)


def test_done_is_the_demonstrators_choices_in_training_and_its_own_choices_seen_done_in_the_loop(trained):
    from formats.dataset import read_dataset
    from learning.perception.modeling_itr import read_frames
    from learning.policies.feature_state import episode_decisions

    data, root = trained
    policy = make_policy(root / "maxent")
    model = policy.model
    episode = read_dataset(data).episodes[0]
    frames = read_frames(episode, model.config.image_size)
    first, second = sorted(episode.segments, key=lambda s: s.start_frame)[:2]
    decisions = episode_decisions(model, episode, frames=frames)
    # Training: nothing is done at the first decision; at the second, the first segment's sub-task.
    assert np.all(decisions.done[0] == 0)
    assert decisions.done[1].tolist() == [float(label == first.label) for label in model.labels]
    # The loop: its own choice counts as done only when the completion check sees it done.
    times = np.arange(len(frames)) / 10.0
    policy.see(CameraFrames(times[:first.start_frame], frames[:first.start_frame]))
    policy._decide(float(times[first.start_frame]))
    policy._last_action = first.label  # as if it had chosen the demonstrator's sub-task
    segment = slice(first.start_frame, first.end_frame)
    policy.see(CameraFrames(times[segment], frames[segment]))
    policy.completion = CompletionCheck(policy.labels, np.zeros_like(policy.completion.weights),
                                        np.full(len(policy.labels), -5.0))  # sees nothing done
    policy.config.completion_threshold = 0.5
    assert policy._decide(float(times[first.end_frame - 1])) == first.label  # not done: tried again
    assert np.all(policy._done == 0) and "taken as not done" in policy.snapshot(0.0).text
    policy.completion = CompletionCheck(policy.labels, np.zeros_like(policy.completion.weights),
                                        np.full(len(policy.labels), 5.0))  # sees every attempt done
    policy.see(CameraFrames(times[segment] + 100.0, frames[segment]))
    assert policy._decide(200.0) == second.label  # done: the other sub-task, the last one only now
    assert policy._done.tolist() == decisions.done[1].tolist()


@pytest.mark.slow
def test_train_tea_features_policy_bc(tiny_tea, tmp_path):
    TINY.save(tmp_path / "itr.json")
    assert main(["train", "tea", "--features", "--policy", "bc", "--features-config", str(tmp_path / "itr.json"),
                 "--data", str(tiny_tea), "--out", str(tmp_path / "bc")]) == 0
    assert isinstance(make_policy(tmp_path / "bc"), BcFeaturePolicy)


def _window(start: int, count: int) -> PerceptionWindow:
    times = np.arange(start, start + count) / 10.0
    frames = np.stack([np.full((4, 4, 3), k, np.uint8) for k in range(start, start + count)])
    return PerceptionWindow(times[0], times[-1] + 0.1, times, frames)


def test_frame_drop_draws_once_per_frame_and_holds_the_last_frame_for_window_observers():
    windows = [_window(0, 20), _window(7, 20), _window(14, 20)]  # overlapping, as the greeting's
    first = FrameDrop(0.5, np.random.default_rng(3))
    held = [first.held(w) for w in windows]
    again = FrameDrop(0.5, np.random.default_rng(3))
    dropped = [again.frames(w) for w in windows]
    # One draw per filmed frame: a frame lost in one window is lost in every window holding it.
    assert first.filmed == again.filmed == 34 and first.lost == again.lost and 0 < first.lost < 34
    for window, h, d in zip(windows, held, dropped):
        kept_values = set(d.frames[:, 0, 0, 0].tolist())
        assert kept_values == {int(v) for v, m in zip(window.frames[:, 0, 0, 0], again.kept(window.frame_times)) if m}
        # A visual policy gets the frames that arrived, with their times; nothing in place of the rest.
        assert np.array_equal(d.times * 10, d.frames[:, 0, 0, 0])
        # A window observer gets a full-length window: a lost frame shows the last one that arrived.
        assert len(h.frames) == len(window.frames) and np.array_equal(h.frame_times, window.frame_times)
        values = h.frames[:, 0, 0, 0].tolist()
        arrived = sorted(set(np.concatenate([x.frames[:, 0, 0, 0] for x in dropped]).tolist()))
        for k, value in enumerate(values):
            original = int(window.frames[k, 0, 0, 0])
            earlier = [a for a in arrived if a < original]
            expected = original if original in kept_values else (earlier[-1] if earlier else 0)
            assert value == expected, (k, original)
    assert np.array_equal(camera_frames(windows[0]).frames, windows[0].frames)
    with pytest.raises(ValueError):
        FrameDrop(1.5, np.random.default_rng(0))


@pytest.mark.slow  # two ResNet-18 trainings: kept out of CI's run for the suite's time
def test_the_gti_baseline_trains_saves_and_chooses_from_the_current_frame(trained, tmp_path):
    from learning.demonstrations import load_dataset
    from learning.policies.gti.configuration_gti import GtiConfig
    from learning.policies.gti.modeling_gti import GtiPolicy
    from learning.policies.pretrained import TrainingData

    data, root = trained
    dataset = load_dataset(data, "tea")
    split = json.loads((root / "maxent" / "features" / "features.json").read_text())["split"]
    config = GtiConfig(image_size=32, embedding=8, latent=2, encoder_epochs=1, frames_per_segment=4,
                       cvae_epochs=20, threads=1)
    out = tmp_path / "gti"
    out.mkdir()
    GtiPolicy.train(TrainingData(dataset, tuple(dataset.episodes), {"features": {"split": split}}), out, config)
    policy = make_policy(out)
    assert isinstance(policy, GtiPolicy) and policy.record["terminal"] == ["add_water"]
    # The goal bank: one end-of-segment embedding per training segment (two sub-tasks of two demonstrations).
    assert len(policy.record["goal_labels"]) == 2 * len(split["train_episodes"])
    assert policy.record["metrics"]["test_decision_accuracy"] is not None
    policy.see(CameraFrames(np.array([0.0]), np.zeros((1, 32, 32, 3), np.uint8)))
    assert policy.decide(0.1) in ("turn_on_oven", "add_water")
    assert policy.decide(0.2) is None  # no new frame: no new decision
    # The same seed gives the same weights.
    again = tmp_path / "again"
    again.mkdir()
    GtiPolicy.train(TrainingData(dataset, tuple(dataset.episodes), {"features": {"split": split}}), again, config)
    assert json.loads((again / "model.json").read_text())["goal_bank"] == policy.record["goal_bank"]


@pytest.mark.parametrize("stop_on_failure", [True, False])
def test_a_failed_skill_ends_only_a_blind_policys_episode(stop_on_failure):
    """The ITBN (told only that its action ended) stops at a failed skill; a seeing policy's episode
    goes on, to choose again. The failure is forced on a real skill: failures are rare here."""
    import dataclasses

    from execution.tasks.tea import TeaSession

    session = TeaSession(np.random.default_rng(1), np.random.default_rng(2), 10, 10, render=False,
                         max_duration_s=30.0, stop_on_failure=stop_on_failure)
    real = session.world.skill_result
    session.world.skill_result = lambda: dataclasses.replace(real(), success=False, reason="forced")
    session.start_action("turn_on_oven")
    while session.robot_busy:
        session.next_window()
    assert session.failed_skill is not None and session.failed_skill.reason == "forced"
    assert session.done is stop_on_failure and session.ended_at is None
    if stop_on_failure:
        assert session.outcome() == "turn_on_oven failed: forced"
    else:  # the world goes on: another skill can start, and the task state alone judges the end
        session.start_action("add_water")
        assert session.robot_busy and not session.done
        assert session.outcome().startswith("effects not reached")
    session.close()
