"""Training through the policy factory: failed demonstrations left out, the dataset's frame rate kept."""

from __future__ import annotations

import json

import pytest
from greeting_segments import write_greeting_dataset
from tea_segments import write_tea_dataset

from formats.errors import UserError
from learning.evaluate import evaluate
from learning.policies.factory import make_policy, model_type
from learning.train import train_model


def test_failed_demonstrations_are_left_out_and_counted(tmp_path):
    data = write_greeting_dataset(tmp_path / "data")
    reference = make_policy(train_model("greeting", data, tmp_path / "all"))
    trained_on = [e for e in sorted((data / "episodes").iterdir())
                  if json.loads((e / "meta.json").read_text())["participant"] in reference.training["train_groups"]]
    meta_path = trained_on[0] / "meta.json"
    meta_path.write_text(json.dumps({**json.loads(meta_path.read_text()), "success": False}))
    lines = []
    policy = make_policy(train_model("greeting", data, tmp_path / "model", report=lines.append))
    assert policy.training["failed_episodes_left_out"] == 1
    assert policy.training["train_episodes"] == reference.training["train_episodes"] - 1
    assert any("1 failed demonstration(s) left out" in line for line in lines)


def test_the_dataset_frame_rate_is_carried_into_the_model_and_its_evaluation(tmp_path):
    data = write_tea_dataset(tmp_path / "tea", episodes=8, fps=10)
    model = train_model("tea", data, tmp_path / "model")
    assert model_type(model) == "itbn" and make_policy(model).fps == 10
    metrics = evaluate(model, data, split="all")
    assert metrics["session_accuracy"] == 1.0
    other = write_tea_dataset(tmp_path / "fast", episodes=4, fps=15)
    with pytest.raises(UserError, match="filmed at 15 fps.*trained at 10 fps"):
        evaluate(model, other, split="all")


def test_an_unknown_policy_type_in_config_json_is_refused_naming_the_file(tmp_path):
    model = train_model("tea", write_tea_dataset(tmp_path / "tea", episodes=4), tmp_path / "model")
    config = json.loads((model / "config.json").read_text())
    (model / "config.json").write_text(json.dumps({**config, "type": "telepathy"}))
    with pytest.raises(UserError, match=r"config.json: field 'type' must be one of bc, drqn, gti, itbn, maxent"):
        make_policy(model)
