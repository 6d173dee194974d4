"""ITBN structure learning: the same network whatever the string hash, and edges for a task whose
events all occur in every demonstration (tea), in whatever order the demonstrations put them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from learning.demonstrations import Episode, Segment
from learning.itbn import Itbn
from learning.itbn_tables import TemporalStatistics, episode_table, relation_node
from learning.itbn_fit import learn_structure
from learning.policies.itbn.configuration_itbn import ItbnConfig

ROOT = Path(__file__).resolve().parents[2]
TEA = ["turn_on_oven", "add_water", "add_teabag", "add_sugar", "add_milk", "stir", "turn_off_oven"]
TEA_ACTORS = {label: "robot" for label in TEA}
# The tea's partial order: water first (after the oven); teabag, sugar and milk in any order;
# stir after sugar and milk; the teabag before or after stirring; the oven off last. These are
# its 8 orders of the middle of the task.
TEA_MIDDLES = [
    ("add_teabag", "add_sugar", "add_milk", "stir"), ("add_teabag", "add_milk", "add_sugar", "stir"),
    ("add_sugar", "add_teabag", "add_milk", "stir"), ("add_milk", "add_teabag", "add_sugar", "stir"),
    ("add_sugar", "add_milk", "add_teabag", "stir"), ("add_milk", "add_sugar", "add_teabag", "stir"),
    ("add_sugar", "add_milk", "stir", "add_teabag"), ("add_milk", "add_sugar", "stir", "add_teabag"),
]
# Its transitive reduction: the links an ITBN of the demonstrated order should have.
TEA_REDUCTION = {
    ("turn_on_oven", "add_water"), ("add_water", "add_teabag"), ("add_water", "add_sugar"),
    ("add_water", "add_milk"), ("add_sugar", "stir"), ("add_milk", "stir"), ("stir", "turn_off_oven"),
    ("add_teabag", "turn_off_oven"),
}


def tea_episodes(middles: list[tuple[str, ...]], repeats: int = 3, seed: int = 0) -> list[Episode]:
    """Tea demonstrations, ``repeats`` of each middle order, with seeded durations and pauses."""
    rng = np.random.default_rng(seed)
    episodes = []
    for index in range(repeats * len(middles)):
        order = [TEA[0], TEA[1], *middles[index % len(middles)], TEA[-1]]
        t, segments = rng.uniform(0.3, 1.0), []
        for label in order:
            end = t + rng.uniform(2, 5)
            segments.append(Segment.from_times(label, "robot", t, end, 15))
            t = end + rng.uniform(0.3, 0.8)
        episodes.append(Episode(index, Path("."), tuple(segments), {}))
    return episodes


def tie_episodes() -> tuple[list[Episode], dict[str, str], list[str]]:
    """Sessions in which ``left`` and ``right`` start and end together, listed in either order:
    ``left -> right`` and ``right -> left`` score the same, and only a tie-break tells them apart."""
    def segment(label: str, start: float, end: float) -> Segment:
        return Segment.from_times(label, "robot", start, end, 15)

    episodes = []
    for index in range(12):
        segments = [segment("go", 0, 1)]
        if index % 2 == 0:
            pair = [segment("left", 2, 3), segment("right", 2, 3)]
            segments += pair if index % 4 == 0 else pair[::-1]
        segments.append(segment("end", 4, 5))
        episodes.append(Episode(index, Path("."), tuple(segments), {}))
    labels = ["go", "left", "right", "end"]
    return episodes, {label: "robot" for label in labels}, labels


def test_the_structure_is_the_same_whatever_the_hash_seed():
    episodes, actors, labels = tie_episodes()
    candidates = TemporalStatistics.from_episodes(episodes, actors, labels, eps=0.1).candidate_edges()
    assert {("left", "right"), ("right", "left")} <= set(candidates)  # a tie to break
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [subprocess.Popen([sys.executable, __file__], cwd=ROOT, env={**env, "PYTHONHASHSEED": seed},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for seed in ("0", "12345")]
    outputs = []
    for run in runs:
        stdout, stderr = run.communicate(timeout=120)
        assert run.returncode == 0, stderr
        outputs.append(stdout)
    first, second = (json.loads(output) for output in outputs)
    assert first["edges"] == second["edges"]
    assert outputs[0] == outputs[1]  # the whole model JSON, key order and all
    # Exactly one of the two directions, the one the events' order puts first.
    assert ["left", "right"] in first["edges"] and ["right", "left"] not in first["edges"]


def test_tea_edges_follow_the_demonstrated_partial_order():
    episodes = tea_episodes(TEA_MIDDLES)
    assert all(sorted(s.label for s in e.segments) == sorted(TEA) for e in episodes)  # every event, always
    itbn = Itbn.learn(episodes, TEA_ACTORS, TEA, ItbnConfig())
    assert set(itbn.edges) == TEA_REDUCTION
    assert set(itbn.precedence_reduction()) == TEA_REDUCTION
    for x, y in itbn.edges:
        assert itbn.stats.relation_set(x, y) <= {"b", "m"}  # x ends before y starts, in every demonstration
        assert set(itbn.states(relation_node(x, y))) <= {"b", "m", "none"}
    assert "style=dashed" not in itbn.to_dot()  # every precedence is an edge
    # Unordered sub-tasks stay unlinked.
    for x, y in [("add_teabag", "add_sugar"), ("add_sugar", "add_milk"), ("add_teabag", "stir")]:
        assert (x, y) not in itbn.edges and (y, x) not in itbn.edges
    # The demonstrations alone (no null sessions, the old behaviour): constant event columns, no edges.
    candidates = itbn.stats.candidate_edges()
    table, names = episode_table(episodes, itbn.stats, candidates, eps=ItbnConfig().eps)
    assert learn_structure(table, names, itbn.events, candidates) == []
    # The parameters are the demonstrations' own: every sub-task always occurs.
    assert itbn.network.get_cpds("turn_on_oven").get_values().ravel().tolist() == [0.0, 1.0]


def robot_actions(policy, windows: int = 300) -> list[str]:
    """The actions ``policy`` takes when nobody else is in the scene: ROBOT windows while its action
    runs, else NULL."""
    from learning.policies.itbn.modeling_itbn import ObservationWindow

    config = policy.config
    actions, robot_until = [], -1
    for j in range(windows):
        start = j * config.stride_frames / config.fps
        action = policy.step(ObservationWindow(start, start + config.window_s, "ROBOT" if j <= robot_until else "NULL"))
        if action is not None:
            actions.append(action)
            robot_until = j + 4
        if policy.finished:
            break
    return actions


def test_a_policy_from_varied_orders_need_not_follow_the_label_order():
    from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel

    # Milk always before sugar, against the labels' order; teabag anywhere.
    middles = [m for m in TEA_MIDDLES if m.index("add_milk") < m.index("add_sugar")]
    episodes = tea_episodes(middles)
    model = ItbnReasoningModel.learn("tea", episodes, TEA_ACTORS, TEA, ItbnConfig())
    assert ("add_milk", "add_sugar") in model.itbn.edges
    actions = robot_actions(ItbnPolicy(model))
    assert actions != TEA
    assert tuple(actions[2:-1]) in middles  # one of the demonstrated orders


def test_among_unordered_sub_tasks_the_policy_follows_the_demonstrators_habit():
    from learning.policies.itbn.modeling_itbn import ItbnPolicy, ItbnReasoningModel

    # Teabag before milk always; sugar mostly right after the water (4 of 6), which the label
    # order (teabag first) would not choose.
    middles = [("add_sugar", "add_teabag", "add_milk", "stir")] * 2 + [("add_teabag", "add_milk", "add_sugar", "stir")]
    model = ItbnReasoningModel.learn("tea", tea_episodes(middles, repeats=2), TEA_ACTORS, TEA, ItbnConfig())
    actions = robot_actions(ItbnPolicy(model))
    assert actions == [TEA[0], TEA[1], "add_sugar", "add_teabag", "add_milk", "stir", TEA[-1]]


def test_a_task_whose_demonstrations_show_absences_gets_no_null_sessions():
    from learning.itbn_tables import needs_null_sessions

    episodes = tea_episodes(TEA_MIDDLES)
    stats = TemporalStatistics.from_episodes(episodes, TEA_ACTORS, TEA, ItbnConfig().eps)
    assert needs_null_sessions(stats, "auto") and needs_null_sessions(stats, "always")
    shorter = [Episode(e.index, e.path, e.segments[:-1], {}) if e.index % 2 else e for e in episodes]
    stats = TemporalStatistics.from_episodes(shorter, TEA_ACTORS, TEA, ItbnConfig().eps)
    assert not needs_null_sessions(stats, "auto") and not needs_null_sessions(stats, "never")


def print_tie_model() -> None:
    """Print the tie sessions' learned edges and model JSON: what a run under one hash seed gives."""
    episodes, actors, labels = tie_episodes()
    itbn = Itbn.learn(episodes, actors, labels, ItbnConfig())
    print(json.dumps({"edges": [list(edge) for edge in itbn.edges], "model": itbn.to_json()}))


if __name__ == "__main__":  # the hash-seed test runs this file in subprocesses
    print_tie_model()


def test_repeated_sub_tasks_are_instances_with_their_own_order():
    # Two sugars, each stirred in (the two_sugars recipe's middle), in two orders of the milk.
    middles = [("add_sugar", "stir", "add_milk", "add_sugar", "stir"), ("add_milk", "add_sugar", "stir", "add_sugar", "stir")]
    episodes = tea_episodes(middles)
    itbn = Itbn.learn(episodes, TEA_ACTORS, TEA, ItbnConfig())
    # The k-th occurrence of a label is its own event (the first keeps the bare name).
    assert {"add_sugar", "add_sugar#2", "stir", "stir#2"} <= set(itbn.events)
    before = set(itbn.precedence_reduction())
    assert {("add_sugar", "stir"), ("stir", "add_sugar#2"), ("add_sugar#2", "stir#2")} <= before
    assert itbn.stats.relation_set("add_sugar", "add_sugar#2") <= {"b", "m"}
