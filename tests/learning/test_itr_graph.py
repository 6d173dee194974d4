"""The tea features' events, ITR graphs and erasure ranking (learning.perception.itr_graph, modeling_itr)."""

from __future__ import annotations

import numpy as np
import pytest

from learning.intervals import INVERSE, relation
from learning.perception.itr_graph import (RELATION_TYPES, Events, expression, extract_events, feature_thresholds,
                                           graph_of, itr_edges)
from learning.perception.modeling_itr import erase, erasure_scores, map_scores, ranking, temporal_scores


def runs_map(frames: int, runs: dict[int, list[tuple[int, int]]], features: int) -> np.ndarray:
    """A (frames, features) map, 1 + f / 10 on each feature's runs [start, end) and 0 elsewhere."""
    reduced = np.zeros((frames, features))
    for f, spans in runs.items():
        for start, end in spans:
            reduced[start:end, f] = 1.0 + f / 10
    return reduced


def events_of(events: Events) -> list[tuple[int, int, int]]:
    return list(zip(events.feature.tolist(), events.start.tolist(), events.end.tolist()))


def test_closing_fills_a_one_frame_gap_and_opening_removes_a_one_frame_blip():
    reduced = runs_map(16, {0: [(2, 6), (7, 10)], 1: [(12, 13)], 2: [(0, 3)], 3: [(13, 16)], 4: [(3, 6), (9, 12)]}, 5)
    reduced[8, 0] = 5.0  # the peak of feature 0's event
    events = extract_events(reduced, np.full(5, 0.5), closing=3, opening=3)
    # Feature 0's gap at frame 6 is filled; feature 1's blip is gone; runs at the clip's ends stay
    # whole; feature 4's three-frame gap is more than a closing of 3 fills (it fills gaps of up to
    # two frames, as an opening of 3 removes runs of up to two).
    assert events_of(events) == [(0, 2, 10), (2, 0, 3), (3, 13, 16), (4, 3, 6), (4, 9, 12)]
    assert events.peak.tolist() == pytest.approx([5.0, 1.2, 1.3, 1.4, 1.4])
    # Without the morphology every run is an event, end exclusive.
    raw = extract_events(reduced, np.full(5, 0.5), closing=1, opening=1)
    assert events_of(raw) == [(0, 2, 6), (0, 7, 10), (1, 12, 13), (2, 0, 3), (3, 13, 16), (4, 3, 6), (4, 9, 12)]


def test_a_feature_is_expressed_above_its_threshold_the_mean_of_its_expression():
    maps = [np.array([[0.0, 2.0], [1.0, 2.0]]), np.array([[3.0, 2.0], [0.0, 6.0]])]
    thresholds = feature_thresholds(maps)
    assert thresholds.tolist() == [1.0, 3.0]
    active = expression(maps[1], thresholds, closing=1, opening=1)
    assert active.tolist() == [[True, False], [False, True]]
    with pytest.raises(ValueError, match="reduced map"):
        expression(np.zeros((4, 3)), thresholds)


def test_the_itr_graph_of_a_hand_made_map_has_the_edges_worked_out_by_hand():
    runs = {0: [(0, 4), (8, 14)], 1: [(2, 6)], 2: [(0, 4)], 3: [(6, 8)], 4: [(9, 12)], 5: [(8, 10)], 6: [(11, 14)]}
    graph = graph_of(extract_events(runs_map(16, runs, 7), np.full(7, 0.5), closing=1, opening=1))
    # Nodes sorted by feature, then start: 0 f0[0,4), 1 f0[8,14), 2 f1[2,6), 3 f2[0,4), 4 f3[6,8),
    # 5 f4[9,12), 6 f5[8,10), 7 f6[11,14).
    assert events_of(graph.events) == [(0, 0, 4), (0, 8, 14), (1, 2, 6), (2, 0, 4), (3, 6, 8), (4, 9, 12),
                                       (5, 8, 10), (6, 11, 14)]
    edges = {(int(s), int(t), RELATION_TYPES[r]) for s, t, r in zip(graph.source, graph.target, graph.relation)}
    assert edges == {
        (0, 1, "b"),  # before, between two events of feature 0 only
        (0, 2, "o"), (3, 2, "o"), (6, 5, "o"), (5, 7, "o"),
        (0, 3, "e"),
        (4, 1, "m"), (2, 4, "m"), (4, 6, "m"),
        (5, 1, "d"), (6, 1, "s"), (7, 1, "f"),
    }
    assert len(graph.source) == len(edges)  # no pair twice


def slow_edges(events: Events) -> set[tuple[int, int, str]]:
    """The reference: every pair, one at a time, with learning.intervals.relation."""
    edges = set()
    for i in range(len(events)):
        for j in range(i + 1, len(events)):
            code = relation((events.start[i], events.end[i]), (events.start[j], events.end[j]))
            source, target = (i, j) if code in RELATION_TYPES else (j, i)
            base = code if code in RELATION_TYPES else INVERSE[code]
            if base == "b" and events.feature[i] != events.feature[j]:
                continue
            edges.add((source, target, base))
    return edges


@pytest.mark.parametrize("seed", range(20))
def test_the_vectorised_builder_agrees_with_a_slow_reference_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    reduced = rng.gamma(1.0, size=(int(rng.integers(8, 64)), int(rng.integers(1, 12))))
    events = extract_events(reduced, feature_thresholds([reduced]), closing=int(rng.integers(1, 4)),
                            opening=int(rng.integers(1, 4)))
    source, target, kind = itr_edges(events)
    fast = {(int(s), int(t), RELATION_TYPES[k]) for s, t, k in zip(source, target, kind)}
    assert len(fast) == len(source)
    assert fast == slow_edges(events)
    # Each event's peak is its feature's largest value over the event.
    for f, start, end, peak in zip(events.feature, events.start, events.end, events.peak):
        assert peak == reduced[start:end, f].max()


def test_erasing_a_feature_removes_its_nodes_and_every_edge_that_touches_them():
    runs = {0: [(0, 4), (8, 14)], 1: [(2, 6)], 2: [(0, 4)]}
    graph = graph_of(extract_events(runs_map(16, runs, 3), np.full(3, 0.5), closing=1, opening=1))
    pruned = erase(graph, [0])
    assert events_of(pruned.events) == [(1, 2, 6), (2, 0, 4)]
    assert [(int(s), int(t), RELATION_TYPES[r]) for s, t, r in zip(pruned.source, pruned.target, pruned.relation)] \
        == [(1, 0, "o")]


def test_erasure_ranking_puts_first_the_one_feature_a_model_reads():
    rng = np.random.default_rng(0)
    features, classes = 6, 3
    graphs, labels = [], []
    for k in range(30):
        reduced = rng.gamma(1.0, size=(32, features))
        graphs.append(graph_of(extract_events(reduced, np.full(features, 1.0))))
        labels.append(k % classes)
    labels = np.array(labels)

    def reads_feature_4(batch):
        # Class c's logit: the summed peaks of feature 4's events, times c + 1 (less 100 for class 2: negative,
        # so that the sign of the normalisation matters).
        strength = np.array([g.events.peak[g.events.feature == 4].sum() for g in batch])
        return np.stack([strength, 2 * strength, 3 * strength - 100], axis=1)

    scores = temporal_scores(reads_feature_4, graphs, labels, features, classes, floor=1e-3)
    result = ranking(scores, labels, ["a", "b", "c"])
    assert result["overall"][0] == 4
    assert all(order[0] == 4 for order in result["per_class"].values())
    # Erasing feature 4 lowers every logit: a positive drop for every class, the negative one included.
    assert (scores[4] > 0).all() and np.allclose(np.delete(scores, 4, axis=0), 0)


def test_the_spatial_ranking_zeroes_one_feature_at_a_time():
    rng = np.random.default_rng(1)
    maps = rng.uniform(0.5, 1.5, size=(12, 8, 5))
    labels = np.arange(12) % 2
    weights = np.zeros((8, 5))
    weights[:, 2] = 1.0  # only feature 2 moves the logits

    def linear(batch):
        score = (batch * weights).sum(axis=(1, 2))
        return np.stack([score, score + 1], axis=1)

    scores = map_scores(linear, maps, labels, classes=2, floor=1e-3)
    assert np.argmax(scores.sum(axis=1)) == 2
    assert np.allclose(np.delete(scores, 2, axis=0), 0)
    # The drop of each example's logit over that logit: summed per class.
    own = linear(maps)[np.arange(12), labels]
    dropped = linear(np.where(np.arange(5) == 2, 0.0, maps))[np.arange(12), labels]
    assert scores[2, 0] == pytest.approx(((own - dropped) / own)[labels == 0].sum())


def test_the_normalisation_keeps_the_sign_of_a_drop_when_the_logit_is_negative():
    labels = np.array([0, 0])
    intact = np.array([[-2.0], [4.0]])
    erased = np.array([[-3.0], [2.0]])  # both examples' logits fall when the feature goes
    scores = erasure_scores(lambda f: intact if f is None else erased, labels, features=1, classes=1, floor=1e-3)
    assert scores[0, 0] == pytest.approx(1 / 2 + 2 / 4)
