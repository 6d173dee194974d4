"""Tea rollouts: the ITBN learned from sub-task intervals chooses the next sub-task; mink performs it.

The model is trained from labelled demonstrations in the task's allowed orders with the skills'
durations (a real tea demonstration takes about a minute to simulate); the rollouts run the real
skills in the simulator. A whole rollout simulates about two minutes, so those are ``slow``.
"""

from pathlib import Path

import numpy as np
import pytest

from execution.rollout import rollout, rollout_seeds
from execution.runtime import ObserverSpec
from execution.tasks.tea import TERMINAL_SUBTASKS, run_tea_episode
from learning.policies.itbn.configuration_itbn import paper_like_confusion
from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel
from learning.train import train_model
from formats.atomic import write_json_atomic as write_json
from formats.dataset import DatasetHeader, Segment
from sim.tasks.tea.task import ACTORS, SUBTASKS, is_allowed, sample_order

# Seconds each skill takes at the keyframes' speed (measured in TeaWorld).
SKILL_S = {"turn_on_oven": 12.8, "add_water": 20.5, "add_teabag": 12.8, "add_sugar": 20.3, "add_milk": 18.1,
           "stir": 21.3, "turn_off_oven": 12.8}


def write_tea_labels(root: Path, episodes: int = 16, seed: int = 0) -> Path:
    """Labelled tea demonstrations in allowed orders, with the demonstrators' speeds and pauses."""
    rng = np.random.default_rng(seed)
    header = DatasetHeader("tea", SUBTASKS, ACTORS, 10, 64, 64, ("demo",), "fast", seed, episodes)
    (root / "episodes").mkdir(parents=True)
    write_json(root / "dataset.json", header.to_json())
    for i in range(episodes):
        t, segments = rng.uniform(0.3, 1.5), []
        for label in sample_order(rng, "varied"):
            duration = SKILL_S[label] / rng.uniform(0.85, 1.15)
            segments.append(Segment.from_times(label, "robot", t, t + duration, 10).to_json())
            t += duration + rng.uniform(0.3, 2.5)
        folder = root / "episodes" / f"{i:06d}"
        folder.mkdir()
        write_json(folder / "segments.json", segments)
        write_json(folder / "meta.json", {"seed": i, "success": True, "duration_s": t, "frames": int(t * 10)})
    return root


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    data = write_tea_labels(tmp_path_factory.mktemp("tea") / "data")
    return train_model("tea", data, tmp_path_factory.mktemp("models") / "tea")


@pytest.fixture(scope="module")
def policy(model_dir):
    return ItbnPolicy(ItbnReasoningModel.load(model_dir), action_end="reported")


def test_turn_off_oven_ends_every_allowed_order():
    assert TERMINAL_SUBTASKS == {"turn_off_oven"}


def test_the_first_sub_task_is_chosen_and_performed(policy):
    """The loop's first steps: the start node at the first window, performed by the mink tracker."""
    record = run_tea_episode(policy, 0, rollout_seeds(0, 1)[0], ObserverSpec("oracle", paper_like_confusion()),
                             width=32, height=32, max_duration_s=16.0)
    assert record["decisions"][0] == {"t": 2.0, "action": "turn_on_oven", "posterior": 1.0}
    assert record["actions"] == ["turn_on_oven"]
    assert record["task_state"]["turn_on_oven"] and not any(
        done for label, done in record["task_state"].items() if label != "turn_on_oven")
    assert record["failure"] == "no turn_off_oven within 16 s" and not record["success"]
    (_, start, end), = record["action_times_s"]
    assert start == pytest.approx(2.0) and start < record["effect_times_s"]["turn_on_oven"] <= end
    assert record["tracking_error_m"]["max"] < 0.05
    assert record["windows_misread"] == 0


@pytest.mark.slow
def test_tea_is_made_from_several_random_placements(model_dir, tmp_path):
    from rerun.chunk import RrdReader

    path = tmp_path / "tea.rrd"
    info = rollout("tea", model_dir, 3, tmp_path / "out", rerun_path=path, progress=False)
    for record in info["per_episode"]:
        assert record["success"], record["failure"]
        assert is_allowed(record["actions"]) and record["effects_order"] == record["actions"]
    placements = [record["object_poses"]["cup"][:2] for record in info["per_episode"]]
    assert len({tuple(np.round(p, 4)) for p in placements}) == 3
    entities = set(RrdReader(path).store().schema().entity_paths())
    root = "/episodes/000000"
    for name in ("camera/demo", "timeline/robot", "timeline/effects/stir", "policy/candidates/add_water",
                 "policy/state", "policy/decisions", "world/left_gripper/target", "world/right_gripper/actual"):
        assert f"{root}/{name}" in entities, name
