"""Greeting rollouts: the ITBN-RM runs the intervention with new simulated participants.

The model is trained from labelled sessions with the simulator's demonstrator timings
(tests/greeting_segments.py: generating real sessions costs seconds each); the rollouts run in the
simulator itself, filmed at a small size.
"""

import json

import numpy as np
import pytest
from greeting_segments import write_greeting_dataset

from execution.cli import main
from execution.runtime import ObserverSpec
from execution.tasks.greeting import TABLE_I_RESPONSES, GreetingScenario, run_greeting_episode
from execution.rollout import rollout, rollout_seeds
from learning.policies.itbn.configuration_itbn import paper_like_confusion
from formats.errors import UserError
from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel
from learning.train import train_model

SMALL = dict(width=32, height=24)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    data = write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0)
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "greeting")


@pytest.fixture(scope="module")
def policy(model_dir):
    return ItbnPolicy(ItbnReasoningModel.load(model_dir), action_end="reported")


def episode(policy, index, observer="oracle", seed=0, **kwargs):
    return run_greeting_episode(policy, index, rollout_seeds(seed, index + 1)[index],
                                ObserverSpec(observer, paper_like_confusion()), **{**SMALL, **kwargs})


def test_episodes_cycle_through_table_i_with_new_identities():
    assert len(TABLE_I_RESPONSES) == 8 and TABLE_I_RESPONSES[-2:] == ((), ("gaze",))
    scenarios = [GreetingScenario.draw(i, np.random.default_rng(s.spawn(1)[0]), 1)
                 for i, s in enumerate(rollout_seeds(0, 16))]
    assert [s.plan.modalities for s in scenarios] == list(TABLE_I_RESPONSES) * 2
    assert all(s.plan.compliant == (i % 8 < 6) for i, s in enumerate(scenarios))
    assert len({s.participant.appearance_seed for s in scenarios}) == 16
    assert scenarios[6].expected_actions() == ["sd", "prompt", "abort"]


def test_a_compliant_participant_is_rewarded(policy):
    record = episode(policy, 0)  # a wave (Table I's first row)
    assert record["response"] == "gesture" and record["success"], record["failure"]
    assert record["actions"] == record["expected_actions"] == (
        ["sd", "reward"] if record["responded_to"] == "sd" else ["sd", "prompt", "reward"])
    # The decision sequence: the robot's actions and, before the reward, the detected response.
    events = [(d.event, d.kind) for d in policy.decisions]
    assert events[-2:] == [("response", "detection"), ("reward", "action")]
    response_start, response_end = record["response_times_s"]
    reward_start = record["action_times_s"][-1][1]
    assert response_end <= reward_start, "the reward waits for the response to end"
    assert record["windows_misread"] == 0


@pytest.mark.parametrize("index", [6, 7])  # no response; gaze alone (not a valid response)
def test_a_non_compliant_participant_is_prompted_then_left(policy, index):
    record = episode(policy, index)
    assert record["success"], record["failure"]
    assert record["actions"] == ["sd", "prompt", "abort"]
    assert [d.kind for d in policy.decisions] == ["action"] * 3
    (_, sd_start, sd_end), (_, prompt_start, prompt_end), (_, abort_start, _) = record["action_times_s"]
    waits = policy.model.waits_s
    assert prompt_start - sd_end >= waits["sd"] and abort_start - prompt_end >= waits["prompt"]


def test_a_wrong_action_fails_the_protocol():
    scenario = GreetingScenario.draw(0, np.random.default_rng(1), 1)
    from sim.tasks.greeting.session import RobotAction

    actions = [RobotAction("sd", 1.0, 2.5), RobotAction("reward", 3.0, 4.0)]
    expected = scenario.expected_actions()
    verdict = scenario.judge(actions, response_start=3.5, timed_out=False)
    if expected == ["sd", "reward"]:
        assert verdict == "rewarded before the participant began to respond"
    else:
        assert "the protocol wants sd prompt reward" in verdict
    assert "ran out of time" in scenario.judge(actions[:1], None, timed_out=True)


def test_the_same_seed_gives_the_same_eval_info(model_dir, tmp_path, capsys):
    one = rollout("greeting", model_dir, 2, tmp_path / "one", seed=3, render=False, progress=False)
    assert main(["rollout", "greeting", "--model", str(model_dir), "--episodes", "2", "--seed", "3",
                 "--no-render", "--out", str(tmp_path / "two")]) == 0
    assert (tmp_path / "one" / "eval_info.json").read_bytes() == (tmp_path / "two" / "eval_info.json").read_bytes()
    printed = capsys.readouterr().out
    assert "pc_success" in printed and "Table I" in printed
    assert one["aggregated"]["pc_success"] == 100.0
    assert [e["seed"] for e in one["per_episode"]] == [int(s.generate_state(1)[0]) for s in rollout_seeds(3, 2)]
    rows = {row["response"]: row for row in one["table_i"]}
    assert rows["gesture"]["episodes"] == 1 and rows["none"]["episodes"] == 0 and rows["none"]["accuracy"] is None
    timing = json.loads((tmp_path / "one" / "timing.json").read_text())
    assert timing["realtime_factor_per_worker"] > 0


def test_an_interrupted_run_is_completed_by_running_again(model_dir, tmp_path, monkeypatch):
    from execution import rollout as runner

    calls = []
    run_episode = runner.RolloutJob.__call__

    def interrupted(self, index, seed_seq):
        calls.append(index)
        if index == 1 and len(calls) == 2:
            raise KeyboardInterrupt
        return run_episode(self, index, seed_seq)

    monkeypatch.setattr(runner.RolloutJob, "__call__", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rollout("greeting", model_dir, 2, tmp_path / "resumed", seed=4, render=False, progress=False)
    assert not (tmp_path / "resumed" / "eval_info.json").exists()
    rollout("greeting", model_dir, 2, tmp_path / "resumed", seed=4, render=False, progress=False)
    assert calls == [0, 1, 1], "the second run only ran the episode the first did not finish"
    assert not (tmp_path / "resumed" / ".episodes").exists()
    rollout("greeting", model_dir, 2, tmp_path / "fresh", seed=4, render=False, progress=False)
    assert (tmp_path / "resumed" / "eval_info.json").read_bytes() == (tmp_path / "fresh" / "eval_info.json").read_bytes()


def test_a_model_retrained_into_the_same_folder_does_not_reuse_old_episodes(tmp_path, monkeypatch):
    from execution import rollout as runner

    model = tmp_path / "model"
    train_model("greeting", write_greeting_dataset(tmp_path / "a", seed=0), model)
    calls = []
    run_episode = runner.RolloutJob.__call__

    def interrupted(self, index, seed_seq):
        calls.append(index)
        if index == 1:
            raise KeyboardInterrupt
        return run_episode(self, index, seed_seq)

    monkeypatch.setattr(runner.RolloutJob, "__call__", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rollout("greeting", model, 2, tmp_path / "out", seed=4, render=False, progress=False)
    assert (tmp_path / "out" / ".episodes" / "000000.json").exists()
    train_model("greeting", write_greeting_dataset(tmp_path / "b", seed=1), model)  # same path, new content
    monkeypatch.setattr(runner.RolloutJob, "__call__", lambda self, i, s: (calls.append(i), run_episode(self, i, s))[1])
    rollout("greeting", model, 2, tmp_path / "out", seed=4, render=False, progress=False)
    assert calls == [0, 1, 0, 1], "episode 0 of the old model was run again for the new one"


@pytest.mark.slow
def test_results_do_not_depend_on_the_number_of_workers(model_dir, tmp_path):
    rollout("greeting", model_dir, 3, tmp_path / "one", seed=5, render=False, progress=False)
    rollout("greeting", model_dir, 3, tmp_path / "two", seed=5, workers=2, render=False, progress=False)
    assert (tmp_path / "one" / "eval_info.json").read_bytes() == (tmp_path / "two" / "eval_info.json").read_bytes()


def test_the_rerun_recording_holds_the_loop(model_dir, tmp_path):
    from rerun.chunk import RrdReader

    path = tmp_path / "greeting.rrd"
    info = rollout("greeting", model_dir, 1, tmp_path / "out", rerun_path=path, video=True, progress=False, **SMALL)
    assert info["video_paths"] == ["videos/episode_000000.mp4"]
    assert (tmp_path / "out" / "videos" / "episode_000000.mp4").stat().st_size > 0
    assert not (tmp_path / "out" / ".rerun").exists()
    entities = set(RrdReader(path).store().schema().entity_paths())
    root = "/episodes/000000"
    for name in ("camera/head_camera", "perception/observed", "perception/truth", "policy/candidates/sd",
                 "policy/candidates/reward", "policy/wait_left_s", "policy/state", "policy/decisions",
                 "timeline/robot", "timeline/participant"):
        assert f"{root}/{name}" in entities, name


def test_user_errors_are_one_line(model_dir, tmp_path):
    with pytest.raises(UserError, match="is for task 'greeting', not 'tea'"):
        rollout("tea", model_dir, 1, tmp_path)
    with pytest.raises(UserError, match="--rerun must name a .rrd file"):
        rollout("greeting", model_dir, 1, tmp_path, rerun_path=tmp_path / "x.txt")
    with pytest.raises(UserError, match="--video needs rendering"):
        rollout("greeting", model_dir, 1, tmp_path, video=True, render=False)


@pytest.mark.slow
def test_noisy_observations_at_the_papers_rate(model_dir, tmp_path):
    """Measured, not asserted: the share of successful rollouts when ~5% of windows are misread."""
    noisy = rollout("greeting", model_dir, 16, tmp_path / "noisy", observer="noisy", render=False, progress=False)
    aggregated = noisy["aggregated"]
    assert 0.02 < aggregated["windows_misread"] / aggregated["windows"] < 0.09
    print(f"noisy greeting rollouts: pc_success {aggregated['pc_success']:.1f} over 16")


def test_the_observed_action_end_mode_runs_and_is_recorded_beside_the_reported_default(model_dir, tmp_path):
    """TR-LfD's two modes: the robot's action's end reported by the executor, or observed in the windows."""
    observed = rollout("greeting", model_dir, 2, tmp_path / "observed", progress=False, action_end="observed", **SMALL)
    reported = rollout("greeting", model_dir, 2, tmp_path / "reported", progress=False, **SMALL)
    assert observed["action_end"] == "observed" and "action_end" not in reported  # the default's file as before
    assert [e["actions"][0] for e in observed["per_episode"]] == ["sd", "sd"]
    with pytest.raises(UserError, match="--action-end must be one of"):
        rollout("greeting", model_dir, 1, tmp_path / "bad", progress=False, action_end="guessed", **SMALL)


def test_the_oracle_still_succeeds_at_every_axis_on_level_3_and_eval_info_holds_the_values(model_dir, tmp_path):
    """A perturbation must keep the task doable: the protocol, followed from the ground truth,
    still ends every session right, with the participant answering late and the room loud."""
    from sim.perturb import parse_spec

    # The oracle reads the ground truth, not the frames: no camera (the visual axes' cost is not the point).
    plain = rollout("greeting", model_dir, 4, tmp_path / "plain", seed=11, progress=False, render=False)
    hard = rollout("greeting", model_dir, 4, tmp_path / "hard", seed=11, progress=False, render=False,
                   perturb=parse_spec("greeting", "all=3"))
    assert plain["aggregated"]["pc_success"] == hard["aggregated"]["pc_success"] == 100.0
    assert "perturb" not in plain and hard["perturb"]["levels"]["latency"] == 3
    values = [e["perturbation"]["values"] for e in hard["per_episode"]]
    assert all(3.0 <= v["audio_noise"]["snr_db"] + 2 <= 12.0 and 0.7 <= v["latency"]["shift_s"] <= 1.2 for v in values)
    late = [h["response_times_s"][0] - p["response_times_s"][0] for p, h in zip(plain["per_episode"], hard["per_episode"])
            if p["response_times_s"] and h["response_times_s"]]
    assert late and all(delay > 0.5 for delay in late), late
