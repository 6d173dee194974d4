"""Learned perception of the greeting (TR-LfD's SRL), trained on sessions the simulator generated."""

from __future__ import annotations


import numpy as np
import pytest

from execution.cli import main
from formats.errors import ModelError
from learning.demonstrations import load_dataset
from learning.perception.configuration_srl import SrlConfig
from learning.perception.modeling_srl import SrlPerception, concatenate, episode_windows, train_perception
from sim.tasks.greeting.dataset import generate_greeting


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("perception")
    generate_greeting(root / "data", episodes=12, participants=4, seed=21, width=96, height=72, workers=2,
                      progress=False)
    dataset = load_dataset(root / "data", "greeting")
    fit = [e for e in dataset.episodes if e.group in ("p00", "p01")]
    validation = [e for e in dataset.episodes if e.group == "p02"]  # early stopping and the fusion's choice
    held_out = [e for e in dataset.episodes if e.group == "p03"]  # seen by nothing in training
    config = SrlConfig(epochs=5, patience=5)
    perception = train_perception(fit, validation, dataset.fps, config)
    folder = perception.save(root / "perception")
    return dataset, perception, folder, held_out


# Chosen from other seeds than the test's (21): with this fixture's setup (12 sessions of 4
# participants at 96x72; fitted on two, validated on the third, scored on the fourth), dataset seeds
# 22, 23 and 24 gave a balanced accuracy of 0.733, 0.531 and 0.531 (chance 1/3), and an accuracy of
# 0.735, 0.652 and 0.526 against majority shares of 0.529, 0.515 and 0.500 (measured on the videos
# as encoded without x264's MB-tree, sim/video.py): two participants of three sessions each are too
# few to beat the majority class on a participant nobody looked at every time, so only the balanced
# accuracy is asserted, halfway between chance and the lowest measured.
BALANCED_FLOOR = (1 / 3 + 0.531) / 2


def test_the_classifiers_beat_chance_on_a_participant_unseen_in_training_and_selection(trained):
    dataset, perception, _, held_out = trained
    windows = concatenate([episode_windows(e, dataset.fps, perception.config) for e in held_out])
    fused = perception.fuse(*perception.probabilities(windows.flow, windows.spectrogram))
    balanced = np.mean([np.mean(fused[windows.labels == k] == k) for k in range(3) if np.any(windows.labels == k)])
    assert balanced > BALANCED_FLOOR


def test_a_checkpoint_round_trips(trained):
    dataset, perception, folder, held_out = trained
    loaded = SrlPerception.load(folder)
    windows = episode_windows(held_out[0], dataset.fps, perception.config)
    for a, b in zip(perception.probabilities(windows.flow, windows.spectrogram),
                    loaded.probabilities(windows.flow, windows.spectrogram)):
        np.testing.assert_allclose(a, b, atol=1e-6)
    assert loaded.fusion == perception.fusion


@pytest.mark.parametrize("damage", ["truncate", "swap"])
def test_a_damaged_checkpoint_is_refused_in_one_line_naming_it(trained, tmp_path, damage):
    import shutil

    _, _, folder, _ = trained
    copy = tmp_path / "perception"
    shutil.copytree(folder, copy)
    weights = copy / "video.pt"
    if damage == "truncate":
        weights.write_bytes(weights.read_bytes()[:1000])
    else:
        shutil.copy(copy / "audio.pt", weights)  # another network's weights
    with pytest.raises(ModelError, match="video.pt: not a checkpoint of this network") as error:
        SrlPerception.load(copy)
    assert "\n" not in str(error.value)


@pytest.fixture(scope="module")
def model(trained, tmp_path_factory):
    """An ITBN-RM of the fixture's dataset with the fixture's perception in its folder."""
    import shutil

    dataset, _, folder, _ = trained
    model = tmp_path_factory.mktemp("learned") / "model"
    assert main(["train", "greeting", "--data", str(dataset.root), "--out", str(model)]) == 0
    shutil.copytree(folder, model / "perception")
    return model


def test_the_learned_observer_in_the_loop_leaves_a_gaze_only_participant_unrewarded(model):
    from execution.rollout import rollout_seeds
    from execution.runtime import ObserverSpec
    from execution.tasks.greeting import TABLE_I_RESPONSES, run_greeting_episode
    from learning.policies.factory import make_policy

    policy = make_policy(model, action_end="reported")
    index = TABLE_I_RESPONSES.index(("gaze",))  # Table I's last row: a participant who only looks
    record = run_greeting_episode(policy, index, rollout_seeds(3, index + 1)[index],
                                  ObserverSpec("learned", model=str(model)), 96, 72)
    assert record["response"] == "gaze" and "reward" not in record["actions"], record["actions"]
    assert record["windows"] > 10


def test_the_recording_shows_each_modality_beside_the_fused_observation(model, tmp_path):
    """Per window: the video's and the audio's probability of each class, the fused class, the truth."""
    from rerun.chunk import RrdReader

    from execution.rollout import rollout

    path = tmp_path / "learned.rrd"
    info = rollout("greeting", model, 1, tmp_path / "out", observer="learned", rerun_path=path, progress=False,
                   width=96, height=72)
    store = RrdReader(path).store()
    root = "/episodes/000000/perception"
    entities = set(store.schema().entity_paths())
    for name in ("observed", "truth", *(f"{m}/{c}" for m in ("video", "audio") for c in ("ROBOT", "HUMAN", "NULL"))):
        assert f"{root}/{name}" in entities, name
    # One value per window for each class, and each modality's three add up to one.
    values: dict[str, list[tuple[int, float]]] = {}
    for chunk in store.stream():
        name = str(chunk.entity_path)
        if name.startswith((f"{root}/video/", f"{root}/audio/")):
            batch = chunk.to_record_batch()
            times = batch.column("sim_time").cast("int64").to_pylist()
            values.setdefault(name, []).extend(zip(times, (row[0] for row in batch.column("Scalars:scalars").to_pylist())))
    values = {name: [v for _, v in sorted(pairs)] for name, pairs in values.items()}
    windows = info["per_episode"][0]["windows"]
    assert all(len(v) == windows for v in values.values()), {k: len(v) for k, v in values.items()}
    for modality in ("video", "audio"):
        sums = np.sum([values[f"{root}/{modality}/{c}"] for c in ("ROBOT", "HUMAN", "NULL")], axis=0)
        np.testing.assert_allclose(sums, 1.0, atol=1e-4)
