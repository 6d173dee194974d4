"""The seams' test: a third task registered from outside the packages runs generate -> train -> rollout."""

from __future__ import annotations

import json

import pytest

import reach_task
from execution.cli import main
from execution.tasks import get_runtime, register_runtime, runtimes, unregister_runtime
from learning.demonstrations import load_dataset
from sim.tasks import get_task, register_task, tasks, unregister_task


@pytest.fixture
def reach():
    register_task(reach_task.TASK)
    register_runtime(reach_task.RUNTIME)
    yield reach_task
    unregister_task(reach_task.NAME)
    unregister_runtime(reach_task.NAME)


def test_the_packaged_tasks_are_found_by_the_registries():
    assert {"greeting", "tea"} <= set(tasks()) and {"greeting", "tea"} <= set(runtimes())
    assert get_task("tea").labels[0] == "turn_on_oven" and get_runtime("greeting").env_id == "Greeting-v0"


def test_a_third_task_runs_generate_train_rollout_through_the_cli(reach, tmp_path, capsys):
    data, model, out = tmp_path / "data", tmp_path / "model", tmp_path / "rollout"
    assert main(["generate", "reach", "--episodes", "4", "--out", str(data), "--width", "48", "--height", "48"]) == 0
    assert "4 demonstrations, 4 successful" in capsys.readouterr().out
    dataset = load_dataset(data, "reach")
    assert dataset.labels == reach.SUBTASKS and dataset.fps == reach.FPS
    assert all([s.label for s in e.segments] == list(reach.SUBTASKS) for e in dataset.episodes)
    assert (data / "episodes" / "000000" / "video.mp4").stat().st_size > 0

    assert main(["train", "reach", "--data", str(data), "--out", str(model)]) == 0
    config = json.loads((model / "config.json").read_text())
    assert config["type"] == "itbn" and config["fps"] == reach.FPS  # the dataset's rate, carried into the model

    assert main(["rollout", "reach", "--model", str(model), "--episodes", "2", "--out", str(out),
                 "--width", "48", "--height", "48"]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["task"] == "reach" and info["aggregated"]["n_episodes"] == 2
    assert [e["actions"] for e in info["per_episode"]] == [list(reach.SUBTASKS)] * 2
    assert info["aggregated"]["pc_success"] == 100.0


def test_an_unregistered_task_is_refused_in_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        main(["generate", "reach", "--episodes", "1", "--out", str(tmp_path)])
    assert exit_info.value.code == 2 and "invalid choice: 'reach'" in capsys.readouterr().err


def test_a_third_task_trains_a_feature_policy_and_rolls_it_out_watching_the_camera(reach, tmp_path, capsys):
    """The feature policies are not the tea's: any task whose dataset has video can learn them."""
    from learning.perception.configuration_itr import ItrConfig

    data, model, out = tmp_path / "data", tmp_path / "model", tmp_path / "rollout"
    assert main(["generate", "reach", "--episodes", "6", "--out", str(data), "--width", "32", "--height", "32"]) == 0
    ItrConfig(image_size=32, clip_frames=8, channels=[8, 16], bottleneck=8, epochs=2, frames_per_clip=4,
              crop_pixels=2, gcn_hidden=16, gcn_epochs=4, spatial_epochs=4, threads=1).save(tmp_path / "itr.json")
    assert main(["train", "reach", "--features", "--features-config", str(tmp_path / "itr.json"), "--top-features",
                 "4", "--data", str(data), "--out", str(model)]) == 0
    config = json.loads((model / "config.json").read_text())
    record = json.loads((model / "model.json").read_text())
    assert config["type"] == "maxent" and record["task"] == "reach" and record["terminal"] == ["reach_right"]
    capsys.readouterr()
    assert main(["rollout", "reach", "--model", str(model), "--observer", "learned", "--episodes", "1",
                 "--out", str(out)]) == 0
    info = json.loads((out / "eval_info.json").read_text())
    assert info["task"] == "reach" and info["policy"] == "maxent" and info["render"]["width"] == 32
    assert info["per_episode"][0]["actions"], "the policy chose from what it saw"
