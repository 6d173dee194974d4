"""The reactive ablation: a next-action table from the demonstrations, one HUMAN window, fixed waits."""

import json

import pytest
from greeting_segments import write_greeting_dataset

from formats.errors import ModelError
from learning.policies.factory import make_policy
from learning.policies.reactive.modeling_reactive import ReactivePolicy
from learning.policies.pretrained import ObservationWindow
from learning.train import train_model

STRIDE_S = 7 / 15
WINDOW_S = 20 / 15


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data", seed=0, max_prompts=2)


@pytest.fixture(scope="module")
def model_dir(data, tmp_path_factory):
    return train_model("greeting", data, tmp_path_factory.mktemp("models") / "reactive", policy="reactive")


def run(policy, person, windows=200):
    """Windows every stride; the robot's action ends (reported) 2 s after it starts; ``person(t)``
    says what the other windows show. Returns the (time, action) pairs."""
    policy.reset()
    taken, ends_at = [], None
    for j in range(windows):
        start = j * STRIDE_S
        end = start + WINDOW_S
        if ends_at is not None and end >= ends_at:
            policy.action_finished(ends_at)
            ends_at = None
        observation = "ROBOT" if ends_at is not None else person(end, taken)
        action = policy.step(ObservationWindow(start, end, observation))
        if action is not None:
            taken.append((end, action))
            ends_at = end + 2.0
        if policy.finished:
            break
    return taken


def test_the_table_is_the_demonstrators_next_action(model_dir, data, tmp_path):
    model = json.loads((model_dir / "model.json").read_text())
    assert json.loads((model_dir / "config.json").read_text())["type"] == "reactive"
    assert model["first"] == "sd"
    assert model["table"] == {"sd|human": "reward", "sd|none": "prompt", "prompt|human": "reward",
                              "prompt|none": "prompt", "prompt#2|human": "reward", "prompt#2|none": "abort",
                              "reward|none": "", "abort|none": ""}
    assert model["repeats"]["prompt"] == 2
    # The same held-out participants as an ITBN-RM trained on the same data.
    itbn = json.loads((train_model("greeting", data, tmp_path / "itbn") / "model.json").read_text())
    assert model["training"]["test_groups"] == itbn["training"]["test_groups"]
    assert len(model["training"]["test_groups"]) == 2


def test_a_silent_person_is_prompted_twice_after_fixed_waits_then_left(model_dir):
    policy = make_policy(model_dir, action_end="reported")
    assert isinstance(policy, ReactivePolicy)
    taken = run(policy, lambda t, taken: "NULL")
    assert [a for _, a in taken] == ["sd", "prompt", "prompt", "abort"]
    wait = policy.config.wait_after_action_s
    for (t0, _), (t1, _) in zip(taken, taken[1:]):
        # the action lasted 2 s, then the fixed wait, then the next window
        assert wait + 2.0 <= t1 - t0 < wait + 2.0 + STRIDE_S + 1e-9
    assert policy.finished


def test_one_human_window_is_enough_for_a_reward(model_dir):
    """What the ITBN-RM does not do (it wants two in a row and a response that has ended): a
    single misread window right after the sd is rewarded at once."""
    policy = make_policy(model_dir, action_end="reported")
    flips = []

    def person(t, taken):
        if len(taken) == 1 and not flips:
            flips.append(t)
            return "HUMAN"
        return "NULL"

    taken = run(policy, person)
    assert [a for _, a in taken] == ["sd", "reward"]
    assert taken[1][0] == flips[0]
    assert [d.kind for d in policy.decisions] == ["action", "detection", "action"]


def test_a_broken_model_is_refused_in_one_line(model_dir, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text((model_dir / "config.json").read_text())
    model = json.loads((model_dir / "model.json").read_text())
    del model["table"]
    (broken / "model.json").write_text(json.dumps(model))
    with pytest.raises(ModelError, match=r"model\.json: field 'table' must be an object"):
        make_policy(broken)
    (broken / "config.json").write_text(json.dumps({"type": "reactive", "wait_after_action_s": "long"}))
    with pytest.raises(ModelError, match="wait_after_action_s"):
        make_policy(broken)
