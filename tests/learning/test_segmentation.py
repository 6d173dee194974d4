"""tlfd segment's folder contract, its methods on a filmed dataset, and train --segments."""

import json

import numpy as np
import pytest

from greeting_segments import write_greeting_dataset
from execution.cli import main
from formats.dataset import Segment, read_dataset
from formats.errors import DatasetError, UserError
from learning.segmentation.evaluate import score_folder
from learning.segmentation.io import dataset_fingerprint, with_segments, write_episode
from learning.segmentation.run import choose_labelled, segment_dataset
from learning.segmentation.segmenter import logged_labels, sticky_viterbi, streams_to_find, to_segments
from learning.train import train_model


def files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.json"))}


def test_the_oracle_writes_the_labels_in_the_dataset_shape_and_a_rerun_resumes(tmp_path):
    data = write_greeting_dataset(tmp_path / "data", participants=2, sessions=3, compliant=2)
    out = segment_dataset("greeting", data, tmp_path / "s", method="oracle")
    header = json.loads((out / "segments.json").read_text())
    assert header["method"] == "oracle" and header["dataset"]["fingerprint"] == dataset_fingerprint(data)
    for episode in sorted((data / "episodes").iterdir()):
        assert json.loads((out / "episodes" / episode.name / "segments.json").read_text()) == \
            json.loads((episode / "segments.json").read_text())
    (out / "episodes" / "000002" / "segments.json").unlink()
    lines = []
    segment_dataset("greeting", data, out, method="oracle", report=lines.append)
    assert "1 episodes written, 5 already there" in lines[0]
    assert score_folder("greeting", data, out, write=False)["named"]["f1@50"] == 100.0


def test_another_method_or_dataset_into_the_same_folder_is_refused_in_one_line(tmp_path, capsys):
    data = write_greeting_dataset(tmp_path / "data", participants=2, sessions=3, compliant=2)
    other = write_greeting_dataset(tmp_path / "other", participants=2, sessions=3, compliant=2, seed=1)
    assert main(["segment", "greeting", "--data", str(data), "--out", str(tmp_path / "s"), "--method", "oracle"]) == 0
    before = files(tmp_path / "s")
    assert main(["segment", "greeting", "--data", str(other), "--out", str(tmp_path / "s"), "--method", "oracle"]) == 2
    assert "another dataset" in capsys.readouterr().err
    assert main(["segment", "greeting", "--data", str(data), "--out", str(tmp_path / "s"), "--method", "few-shot"]) == 2
    error = capsys.readouterr().err
    assert "by oracle with other settings" in error and len(error.strip().splitlines()) == 1
    assert main(["segment", "greeting", "--data", str(data), "--out", str(data)]) == 2
    assert files(tmp_path / "s") == before
    with pytest.raises(UserError, match="the fingerprints differ"):
        with_segments(read_dataset(other), tmp_path / "s")
    assert main(["train", "greeting", "--data", str(other), "--out", str(tmp_path / "m"),
                 "--segments", str(tmp_path / "s")]) == 2
    assert "fingerprints differ" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_predicted_segments_that_break_the_rules_are_refused_as_hand_made_ones_are(tmp_path):
    data = write_greeting_dataset(tmp_path / "data", participants=2, sessions=2, compliant=1)
    dataset = read_dataset(data)
    episode = dataset.episodes[0]
    twice = [Segment.from_times("sd", "robot", 0.1, 1.0, 15), Segment.from_times("sd", "robot", 0.5, 1.5, 15)]
    with pytest.raises(DatasetError, match="two 'sd' segments overlap"):
        write_episode(tmp_path / "s", dataset, episode, twice)
    late = [Segment.from_times("sd", "robot", 0.1, episode.meta["duration_s"] + 1.0, 15)]
    with pytest.raises(DatasetError, match="after the episode's end"):
        write_episode(tmp_path / "s", dataset, episode, late)
    assert not (tmp_path / "s" / "episodes").exists()


def test_frame_runs_become_segments_whose_frames_agree_with_their_times(tmp_path):
    data = write_greeting_dataset(tmp_path / "data", participants=2, sessions=2, compliant=1)
    dataset = read_dataset(data)
    episode = dataset.episodes[0]
    sequence = np.full(episode.meta["frames"], -1)
    sequence[55:86] = 0  # 55 / 15 s rounds up to 3.666667 s, whose frame would be 56
    sequence[90:92] = 0  # shorter than min_frames: dropped
    segments = to_segments(sequence, ("response",), dataset, episode, min_frames=3)
    assert [(s.start_frame, s.end_frame) for s in segments] == [(55, 86)]
    write_episode(tmp_path / "s", dataset, episode, segments)  # passes check_segments


def test_the_greeting_logs_the_robot_and_searches_for_the_person(tmp_path):
    dataset = read_dataset(write_greeting_dataset(tmp_path / "data", participants=2, sessions=2, compliant=1))
    assert logged_labels(dataset) == ("sd", "prompt", "reward", "abort")
    assert streams_to_find(dataset) == (("response",),)


def test_the_labelled_episodes_show_the_most_labels_and_follow_the_seed(tmp_path):
    dataset = read_dataset(write_greeting_dataset(tmp_path / "data", participants=3, sessions=4, compliant=2))
    one = choose_labelled(dataset, 1, seed=0)
    assert {s.label for s in dataset.episodes[one[0]].segments} >= {"sd", "response", "reward"}
    assert choose_labelled(dataset, 3, seed=0) == choose_labelled(dataset, 3, seed=0)
    assert len(set(choose_labelled(dataset, 3, seed=0))) == 3


def test_a_sticky_viterbi_ignores_a_one_frame_flicker():
    likelihood = np.log(np.array([[0.9, 0.1]] * 5 + [[0.3, 0.7]] + [[0.9, 0.1]] * 5 + [[0.1, 0.9]] * 6))
    assert sticky_viterbi(likelihood, stay=0.95).tolist() == [0] * 11 + [1] * 6
    assert sticky_viterbi(likelihood, stay=0.5).tolist()[5] == 1


def test_train_reads_the_segments_folder_instead_of_the_labels(tmp_path):
    data = write_greeting_dataset(tmp_path / "data", participants=3, sessions=3, compliant=2)
    exact = train_model("greeting", data, tmp_path / "exact")
    segments = segment_dataset("greeting", data, tmp_path / "s", method="oracle")
    # Without any response, the network learned from the folder has no response node.
    for path in (segments / "episodes").glob("*/segments.json"):
        path.write_text(json.dumps([s for s in json.loads(path.read_text()) if s["label"] != "response"]))
    dropped = train_model("greeting", data, tmp_path / "dropped", segments=segments)
    assert "response" in (exact / "structure.txt").read_text()
    assert "response" not in (dropped / "structure.txt").read_text()
    assert json.loads((dropped / "model.json").read_text())["training"]["segments"]["method"] == "oracle"


def test_few_shot_and_label_free_segments_of_filmed_tea_are_valid_and_deterministic(tiny_tea, tmp_path):
    for method, labelled in (("few-shot", 1), ("label-free", None)):
        first = segment_dataset("tea", tiny_tea, tmp_path / f"{method}-a", method=method, labelled=labelled)
        again = segment_dataset("tea", tiny_tea, tmp_path / f"{method}-b", method=method, labelled=labelled)
        assert files(first) == files(again)
        predicted = with_segments(read_dataset(tiny_tea), first)  # every file passes the dataset's rules
        assert all(e.segments for e in predicted.episodes if e.success)
        scores = score_folder("tea", tiny_tea, first, write=False)
        assert scores["scored_episodes"] and 0.0 <= scores["named"]["mof"] <= 100.0
