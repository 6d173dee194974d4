"""The DRQN in the greeting's loop and on the command line: the depth stream it reads, a rollout's
grammar, the LOO's errors; and (slow) that it learns the greeting from generated sessions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from execution.cli import main
from execution.rollout import rollout
from learning.demonstrations import load_dataset
from learning.policies.drqn.features import episode_listening_windows
from learning.policies.drqn.configuration_drqn import DrqnConfig
from learning.policies.drqn.modeling_drqn import DrqnModel, build_network
from sim.tasks.greeting.dataset import generate_greeting

SMALL = DrqnConfig(image_size=36, conv1_filters=4, conv2_filters=8, conv3_filters=8, lstm_units=8, threads=1)


@pytest.fixture(scope="module")
def depth_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("drqn") / "data"
    generate_greeting(out, 2, participants=2, seed=3, width=32, height=24, max_prompts=1, depth=True, progress=False)
    return out


def test_generate_depth_writes_a_depth_frame_and_a_head_box_per_video_frame(depth_data):
    dataset = load_dataset(depth_data, "greeting")
    assert dataset.header["depth"] is True and "depth" in dataset.header["cameras"]
    for episode in dataset.episodes:
        with np.load(episode.path / "depth.npz") as archive:
            depth = archive["depth_mm"]
        boxes = json.loads((episode.path / "head_boxes.json").read_text())["boxes"]
        assert depth.shape == (episode.meta["frames"], 24, 32) and len(boxes) == episode.meta["frames"]
        # The participant sits about a metre from the camera to the robot's left, in front of a wall.
        assert 500 < np.median(depth) < 3500
        assert all(0 <= left < right <= 32 and 0 <= top < bottom <= 24 for left, top, right, bottom in boxes)
        windows = episode_listening_windows(episode, dataset.fps, SMALL)
        assert windows and all(w.images.rgb.shape[1:] == (3, 36, 36) and w.images.depth.shape[1:] == (1, 36, 36)
                                for w in windows)


def test_a_dataset_without_depth_is_refused_in_one_line(tmp_path, capsys):
    from greeting_segments import write_greeting_dataset

    data = write_greeting_dataset(tmp_path / "data")
    assert main(["train", "greeting", "--policy", "drqn", "--data", str(data), "--out", str(tmp_path / "m")]) == 2
    assert last_line_is_the_error(capsys, "--depth")


def last_line_is_the_error(capsys, needle: str) -> bool:
    """Whether stderr ends in one ``tlfd: error:`` line holding ``needle`` (progress bars may come before)."""
    err = capsys.readouterr().err
    lines = err.replace("\r", "\n").strip().split("\n")
    return "Traceback" not in err and err.count("tlfd: error:") == 1 and lines[-1].startswith("tlfd: error:") \
        and needle in lines[-1]


def untrained_model(folder, max_prompts: int = 1) -> DrqnModel:
    import torch

    torch.manual_seed(0)
    model = DrqnModel("greeting", build_network(SMALL), SMALL, (32, 24), max_prompts, 2.0, 1.0, {"test_groups": []})
    model.save(folder)
    return model


def test_a_drqn_rollout_completes_and_follows_the_protocols_grammar(tmp_path):
    untrained_model(tmp_path / "m")
    info = rollout("greeting", tmp_path / "m", 1, tmp_path / "out", seed=4, width=32, height=24, progress=False)
    for record in info["per_episode"]:
        actions = record["actions"]
        assert actions[0] == "sd" and actions[-1] in ("reward", "abort"), actions
        assert set(actions[1:-1]) <= {"prompt"} and len(actions) <= 1 + 1 + 1
        assert [d["action"] for d in record["decisions"]] == actions


def test_a_drqn_rollout_at_another_frame_size_is_refused_in_one_line(tmp_path, capsys):
    untrained_model(tmp_path / "m")
    code = main(["rollout", "greeting", "--model", str(tmp_path / "m"), "--episodes", "1", "--width", "48",
                 "--height", "36", "--out", str(tmp_path / "out"), "--workers", "1"])
    assert code == 2 and last_line_is_the_error(capsys, "--width 32 --height 24), not 48x36")


def test_folds_without_loo_and_loo_of_an_itbn_are_one_line_errors(tmp_path, capsys):
    from greeting_segments import write_greeting_dataset
    from learning.train import train_model

    data = write_greeting_dataset(tmp_path / "labels")
    itbn = train_model("greeting", data, tmp_path / "itbn")
    code = main(["evaluate", "greeting", "--model", str(itbn), "--data", str(data), "--folds", "2"])
    assert code == 2 and "--folds goes with --loo" in capsys.readouterr().err
    code = main(["evaluate", "greeting", "--model", str(itbn), "--data", str(data), "--loo"])
    assert code == 2 and last_line_is_the_error(capsys, "--policy drqn")


# The margin comes from other seeds than the test's: with this test's setup (40 sessions of 5
# participants at 64x48, 8 epochs; the first participant held out, 17-20 decision points), dataset
# seeds 5, 6, 7 and 9 gave 75.0%, 84.2%, 52.9% and 68.4% against 37.5%, 37.7%, 37.3% and 37.7%
# random: margins of 0.38, 0.47, 0.16 and 0.31. Half the smallest. The test runs on seed 11, which
# no measurement used. (With 24 sessions of 3 participants the held-out one was beaten on 4 of 5
# seeds and not on the fifth, 36.4% against 38.6%: two participants to learn from are too few.)
MARGIN = 0.08
TEST_SEED = 11


@pytest.mark.slow
def test_the_drqn_beats_the_random_policy_on_a_held_out_participant(tmp_path):
    """What it measures: the DRQN, trained on four participants' sessions, chooses the demonstrator's
    next action at more of the fifth participant's decision points than the random policy over the
    same allowed actions, by at least MARGIN (learning happened, not the paper's accuracy)."""
    from learning.policies.drqn.loo import leave_one_participant_out

    data = tmp_path / "data"
    generate_greeting(data, 40, participants=5, seed=TEST_SEED, width=64, height=48, max_prompts=2, depth=True,
                      workers=2, progress=False)
    untrained_model(tmp_path / "m", max_prompts=2)
    # The LOO trains with the paper's network; one torch thread, as measured.
    DrqnConfig(epochs=8, threads=1).save(tmp_path / "m" / "config.json")
    metrics = leave_one_participant_out(tmp_path / "m", data, folds=1, progress=False)
    fold = metrics["folds"][0]
    assert fold["accuracy"] >= fold["random_accuracy"] + MARGIN
