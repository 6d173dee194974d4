"""ITBN-RM and Algorithm 1: traces of hand-made observation streams, learned waits, tea's order."""

import dataclasses
import json

import numpy as np
import pytest
from greeting_segments import write_greeting_dataset
from tea_segments import TEA, write_tea_dataset

from learning.policies.itbn.configuration_itbn import ItbnConfig
from learning.demonstrations import load_dataset
from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel, ObservationWindow, learn_waits
from learning.train import train_model

ROBOT_WINDOWS = 4  # each robot action shows as ROBOT in the 4 windows after it starts


@pytest.fixture(scope="module")
def greeting(tmp_path_factory):
    return load_dataset(write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data"), "greeting")


@pytest.fixture(scope="module")
def model(greeting):
    return ItbnReasoningModel.learn("greeting", greeting.episodes, greeting.actors, greeting.labels, ItbnConfig())


def drive(policy, person, windows=120):
    """Feed windows to the policy: ROBOT while its own action runs, else what ``person`` shows.

    ``person(j, actions)`` gives window j's class from the (window, action) pairs taken so far.
    Returns those pairs.
    """
    c = policy.config
    actions, robot_until = [], -1
    for j in range(windows):
        start = j * c.stride_frames / c.fps
        observation = "ROBOT" if j <= robot_until else person(j, actions)
        action = policy.step(ObservationWindow(start, start + c.window_s, observation))
        if action is not None:
            actions.append((j, action))
            robot_until = j + ROBOT_WINDOWS
        if policy.finished:
            break
    return actions


def silent(j, actions):
    return "NULL"


def responds(to_action, delay=3, length=4):
    """A person who answers the ``to_action``-th robot action ``delay`` windows after it is seen to end."""
    def person(j, actions):
        if len(actions) <= to_action:
            return "NULL"
        first = actions[to_action][0] + ROBOT_WINDOWS + 1 + delay
        return "HUMAN" if first <= j < first + length else "NULL"
    return person


def test_response_to_the_sd_is_rewarded(model):
    policy = ItbnPolicy(model)
    actions = drive(policy, responds(0))
    assert [a for _, a in actions] == ["sd", "reward"]
    assert [(d.event, d.kind) for d in policy.decisions] == [("sd", "action"), ("response", "detection"),
                                                            ("reward", "action")]
    # The response is detected on its second HUMAN window, the reward follows its end after the
    # learned pause.
    first_human = ROBOT_WINDOWS + 1 + 3
    detection = policy.decisions[1].time_s
    assert detection == pytest.approx((first_human + 1) * 7 / 15 + 20 / 15)
    gap = policy.decisions[2].time_s - policy.state.event_times["response"][1]
    assert model.waits_s["response"] <= gap < model.waits_s["response"] + 7 / 15


def test_a_wait_that_expires_prompts_then_aborts(model):
    policy = ItbnPolicy(model)
    actions = drive(policy, silent)
    assert [a for _, a in actions] == ["sd", "prompt", "abort"]
    times = policy.state.event_times
    prompt_gap = times["prompt"][0] - times["sd"][1]
    assert model.waits_s["sd"] <= prompt_gap < model.waits_s["sd"] + 7 / 15
    abort_gap = times["abort"][0] - times["prompt"][1]
    assert model.waits_s["prompt"] <= abort_gap < model.waits_s["prompt"] + 7 / 15
    assert policy.finished and policy.step(ObservationWindow(99, 100, "HUMAN")) is None


def test_a_single_spurious_human_window_is_ignored(model):
    policy = ItbnPolicy(model)
    actions = drive(policy, lambda j, actions: "HUMAN" if j == 9 else "NULL")
    assert [a for _, a in actions] == ["sd", "prompt", "abort"]
    assert all(d.kind == "action" for d in policy.decisions)


def test_a_response_to_the_prompt_is_rewarded(model):
    policy = ItbnPolicy(model)
    actions = drive(policy, responds(1))
    assert [a for _, a in actions] == ["sd", "prompt", "reward"]
    assert [d.event for d in policy.decisions] == ["sd", "prompt", "response", "reward"]


def test_human_detection_windows_is_configurable(model):
    two_windows = responds(0, length=2)
    assert [a for _, a in drive(ItbnPolicy(model), two_windows)] == ["sd", "reward"]
    strict = dataclasses.replace(model, config=dataclasses.replace(model.config, human_detection_windows=3))
    assert [a for _, a in drive(ItbnPolicy(strict), two_windows)] == ["sd", "prompt", "abort"]


def test_pgmpy_inference_takes_the_same_decisions(model):
    for person in (silent, responds(0), responds(1)):
        fast, slow = ItbnPolicy(model, inference="fast"), ItbnPolicy(model, inference="pgmpy")
        assert drive(fast, person) == drive(slow, person)
        assert [d.posterior for d in fast.decisions] == pytest.approx([d.posterior for d in slow.decisions])


def test_reported_action_ends(model):
    policy = ItbnPolicy(model, action_end="reported")
    window = lambda j, obs: ObservationWindow(j * 7 / 15, j * 7 / 15 + 20 / 15, obs)  # noqa: E731
    assert policy.step(window(0, "NULL")) == "sd"
    for j in range(1, 40):  # the robot is busy until told otherwise, however long that takes
        assert policy.step(window(j, "NULL")) is None
    policy.action_finished(40 * 7 / 15)
    actions = [policy.step(window(j, "NULL")) for j in range(40, 60)]
    # Window 40 + k ends 20/15 + 7k/15 s after the reported end; the first past the wait prompts.
    assert actions.index("prompt") == int(np.ceil((model.waits_s["sd"] - 20 / 15) / (7 / 15)))


def test_waits_are_learned_from_the_demonstrations(greeting, model):
    gaps = []
    for episode in greeting.episodes:
        labels = [s.label for s in episode.segments]
        if labels[:2] == ["sd", "prompt"]:
            gaps.append(episode.segments[1].start_s - episode.segments[0].end_s)
    assert 4.0 <= min(gaps) and max(gaps) <= 5.5  # the demonstrator's waits
    assert model.waits_s["sd"] == pytest.approx(np.quantile(gaps, 0.9))
    median = learn_waits(greeting.episodes, greeting.actors, model.itbn.events, 0.5)
    assert median["sd"] == pytest.approx(np.quantile(gaps, 0.5))
    assert 0.4 <= model.waits_s["response"] <= 1.2  # the pause before a reward


def test_the_model_saves_and_loads_as_json(model, tmp_path):
    model.save(tmp_path)
    assert json.loads((tmp_path / "model.json").read_text())["format"] == "tlfd-itbn-rm"
    assert json.loads((tmp_path / "config.json").read_text())["window_frames"] == 20
    loaded = ItbnReasoningModel.load(tmp_path)
    assert loaded.waits_s == model.waits_s and loaded.itbn.edges == model.itbn.edges
    assert drive(ItbnPolicy(loaded), responds(1)) == drive(ItbnPolicy(model), responds(1))


def test_tea_sub_tasks_follow_the_learned_order(tmp_path):
    model_dir = train_model("tea", write_tea_dataset(tmp_path / "tea"), tmp_path / "model")
    model = ItbnReasoningModel.load(model_dir)
    assert model.training["split_key"] == "episode" and model.training["train_episodes"] == 18
    # Every demonstrated precedence is a network edge (structure learning sees the null sessions).
    assert "style=dashed" not in (model_dir / "structure.dot").read_text()
    assert set(model.itbn.edges) >= set(model.itbn.precedence_reduction())
    assert model.start_nodes == ("turn_on_oven",) and model.terminal_nodes == ("turn_off_oven",)
    precedence = set(model.itbn.precedence_reduction())
    assert {("turn_on_oven", "add_water"), ("stir", "turn_off_oven"), ("add_milk", "stir")} <= precedence
    assert ("add_sugar", "add_milk") not in precedence and ("add_milk", "add_sugar") not in precedence
    actions = [a for _, a in drive(ItbnPolicy(model), silent, windows=200)]
    assert sorted(actions) == sorted(TEA)
    assert actions[:2] == TEA[:2] and actions[-2:] == TEA[-2:]
