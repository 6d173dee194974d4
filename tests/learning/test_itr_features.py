"""``tlfd train tea --features`` on generated demonstrations: the model folder, loading it, determinism,
the errors; and (slow) that the R-GCN tells held-out demonstrators' sub-tasks apart."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from execution.cli import main
from learning.demonstrations import load_dataset
from learning.perception.configuration_itr import ItrConfig
from learning.perception.modeling_itr import FeatureModel, clip_maps, concatenate, episode_clips, train_features
from learning.policies.feature_state import accuracy as tea_accuracy
from learning.policies.feature_policy import fit_policy
from learning.policies.feature_state import all_decisions
from sim.tasks.tea.dataset import generate_tea

TINY = ItrConfig(image_size=32, clip_frames=16, channels=[8, 16], bottleneck=8, epochs=2, frames_per_clip=4,
                 crop_pixels=2, gcn_hidden=16, gcn_epochs=4, spatial_epochs=4, threads=1)


# ``tiny_tea`` (tests/conftest.py): four demonstrations of the first two sub-tasks by two demonstrators, at 32x32.


def _train(data, out, capsys=None):
    config = out.parent / f"{out.name}-itr.json"
    TINY.save(config)
    return main(["train", "tea", "--features", "--features-config", str(config), "--data", str(data),
                 "--out", str(out)])


def _digest(folder):
    return {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
            for name in ("backbone.pt", "gcn.pt", "spatial.pt", "features.json")}


def test_train_tea_features_writes_a_model_that_loads_and_is_the_same_for_the_same_seed(tiny_tea, tmp_path):
    assert _train(tiny_tea, tmp_path / "m") == 0
    folder = tmp_path / "m" / "features"
    for name in ("config.json", "backbone.pt", "gcn.pt", "spatial.pt", "features.json", "activation_map.png",
                 "rankings.png"):
        assert (folder / name).is_file(), name
    record = json.loads((folder / "features.json").read_text())
    # Held out by demonstrator: one of the two, both of their demonstrations.
    split = record["split"]
    assert split["by"] == "demonstrator" and len(split["train"]) == 1 and len(split["test"]) == 1
    assert sorted(split["train_episodes"] + split["test_episodes"]) == [0, 1, 2, 3]
    dataset = load_dataset(tiny_tea, "tea")
    assert {dataset.episodes[i].meta["demonstrator"]["demonstrator_id"] for i in split["test_episodes"]} \
        == set(split["test"])
    # Both rankings order all B features, overall and per sub-task, and say how many their tops share.
    for kind in ("temporal", "spatial"):
        rank = record["rankings"][kind]
        assert sorted(rank["overall"]) == list(range(TINY.bottleneck))
        assert set(rank["per_class"]) == set(dataset.labels)
        assert rank["overall_scores"] == sorted(rank["overall_scores"], reverse=True)
    assert set(record["metrics"]["clip_accuracy"]) == {"backbone", "rgcn", "spatial", "chance"}
    assert record["metrics"]["clips"] == {"train": 4, "test": 4}

    # The saved model, loaded, gives the held-out clips the same maps and graph logits as in training.
    model = FeatureModel.load(folder)
    test = concatenate([episode_clips(dataset.episodes[i], dataset.labels, model.config)
                        for i in split["test_episodes"]])
    maps, _ = clip_maps(model.backbone, test, model.config)
    graphs = [model.graph(m) for m in maps]
    logits = model.classify_graphs(graphs)
    accuracy = float((logits.argmax(axis=1) == test.labels).mean())
    assert accuracy == pytest.approx(record["metrics"]["clip_accuracy"]["rgcn"]["test"])
    np.testing.assert_allclose(model.reduced_map(test.frames[0], test.background[0]), maps[0], rtol=1e-5, atol=1e-6)

    # One backbone pass an episode serves every frame loss: decisions from the remembered maps are
    # those read from the video again.
    rows: dict[int, np.ndarray] = {}
    for loss in (0.0, 0.3):
        remembered = all_decisions(model, dataset.episodes, loss, rows=rows)
        read_again = all_decisions(model, dataset.episodes, loss)
        for name in ("recent", "history", "actions", "episodes", "done"):
            np.testing.assert_array_equal(getattr(remembered, name), getattr(read_again, name), err_msg=name)
    assert sorted(rows) == [e.index for e in dataset.episodes]

    # The same seed gives the same model, byte for byte.
    assert _train(tiny_tea, tmp_path / "again") == 0
    first, second = _digest(folder), _digest(tmp_path / "again" / "features")
    record_again = json.loads((tmp_path / "again" / "features" / "features.json").read_text())
    for name in ("backbone.pt", "gcn.pt", "spatial.pt"):
        assert first[name] == second[name], name
    record.pop("metrics"), record_again.pop("metrics")  # the timings differ
    assert record == record_again
    assert (folder / "policies.json").read_bytes() == (tmp_path / "again" / "features" / "policies.json").read_bytes()

    # Another policy on the same features takes them from the model instead of training them again;
    # features trained with another configuration are refused.
    config = tmp_path / "m-itr.json"
    assert main(["train", "tea", "--features", "--policy", "bc", "--features-config", str(config), "--features-from",
                 str(tmp_path / "m"), "--data", str(tiny_tea), "--out", str(tmp_path / "bc")]) == 0
    taken_digest = _digest(tmp_path / "bc" / "features")
    for name in ("backbone.pt", "gcn.pt", "spatial.pt"):
        assert taken_digest[name] == first[name], name
    taken = json.loads((tmp_path / "bc" / "model.json").read_text())["training"]["features"]
    assert taken["from"] == str((tmp_path / "m").resolve()) and taken["split"] == split
    other = tmp_path / "other-itr.json"
    TINY.__class__(**{**TINY.to_dict(), "epochs": 3}).save(other)
    assert main(["train", "tea", "--features", "--features-config", str(other), "--features-from", str(tmp_path / "m"),
                 "--data", str(tiny_tea), "--out", str(tmp_path / "refused")]) == 2
    assert not (tmp_path / "refused").exists()

    # The fitted policies score the held-out demonstrator's decisions, with frames lost.
    assert main(["evaluate", "tea", "--model", str(tmp_path / "m"), "--data", str(tiny_tea),
                 "--frame-loss", "0.2"]) == 0
    metrics = json.loads((tmp_path / "m" / "eval-features" / "metrics.json").read_text())
    assert metrics["frame_loss"] == 0.2 and metrics["test_episodes"] == split["test_episodes"]
    assert metrics["decisions"] == 4  # two sub-tasks of each of the two held-out demonstrations
    assert set(metrics["accuracy"]) == {"maxent", "bc"} and all(0 <= v <= 1 for v in metrics["accuracy"].values())


def test_features_of_a_dataset_without_video_or_a_broken_model_are_one_line_errors(tmp_path, capsys):
    from greeting_segments import write_greeting_dataset

    data = write_greeting_dataset(tmp_path / "data")
    assert main(["train", "greeting", "--features", "--data", str(data), "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # Any task's dataset with video can train the features; this one holds labels only.
    assert err[-1].startswith("tlfd: error:") and "video" in err[-1]
    assert main(["evaluate", "greeting", "--model", str(tmp_path), "--data", str(data), "--frame-loss", "0.1"]) == 2
    assert "no video features" in capsys.readouterr().err.strip().splitlines()[-1]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"bottleneck": "many"}))
    assert main(["train", "tea", "--features", "--features-config", str(bad), "--data", str(data),
                 "--out", str(tmp_path / "m")]) == 2
    assert "bottleneck" in capsys.readouterr().err.strip().splitlines()[-1]
    folder = tmp_path / "broken"
    folder.mkdir()
    from formats.errors import ModelError

    with pytest.raises(ModelError, match="features.json"):
        FeatureModel.load(folder)


# Measured on this test's set-up (12 demonstrations by 3 demonstrators, all seven sub-tasks, 48x48,
# ItrConfig SMALL below; one dataset seed, 23, the only one there was time for): on the held-out
# demonstrator's 28 clips the R-GCN scored 85.7% (the backbone 57.1%) and the max-entropy policy
# 64.3% of its 28 decisions, against chance 14.3%: margins of 0.71 and 0.50. About half of each.
# 20 minutes on the 2 cores shared with other jobs (load 6-8), 18 of them generating.
SMALL = ItrConfig(image_size=48, channels=[16, 32, 64], bottleneck=16, epochs=6, frames_per_clip=8,
                  crop_pixels=4, gcn_hidden=32, gcn_epochs=30, spatial_epochs=30)
MARGIN = 0.35
POLICY_MARGIN = 0.25


@pytest.mark.slow
def test_the_rgcn_tells_held_out_demonstrators_sub_tasks_apart(tmp_path):
    data = tmp_path / "data"
    generate_tea(data, 12, seed=23, width=48, height=48, demonstrators=3, order="varied", workers=2, progress=False)
    dataset = load_dataset(data, "tea")
    model = train_features(dataset.episodes, dataset.labels, SMALL, progress=False)
    accuracy = model.record["metrics"]["clip_accuracy"]
    assert accuracy["rgcn"]["test"] >= accuracy["chance"] + MARGIN
    # The max-entropy policy on those features picks the demonstrated next sub-task above chance.
    split = model.record["split"]
    decisions = all_decisions(model, dataset.episodes)
    top = model.record["rankings"]["temporal"]["overall"][:12]
    policy = fit_policy("maxent", decisions.of(split["train_episodes"]), top, len(dataset.labels))
    assert tea_accuracy(policy, decisions.of(split["test_episodes"]), top) >= accuracy["chance"] + POLICY_MARGIN
