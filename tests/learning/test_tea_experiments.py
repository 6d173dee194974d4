"""The MSS experiments' sweep on decisions whose informative features are known: Fig. 4a with fewer
demonstrations tells a ranking that puts them first from one that puts them last, and its top
column is Fig. 4b's point (the same subsets)."""

from __future__ import annotations

import numpy as np

from learning.policies.feature_state import Decisions
from learning.policies.feature_experiments import run_sweep

B, CLASSES, STEPS = 32, 4, 4


def _decisions(episodes: list[int], rng: np.random.Generator) -> Decisions:
    """Each episode chooses sub-tasks 0..3 in turn; feature k of the recent half is high before
    sub-task k is chosen (features 0..3 tell the action, the other 28 are noise)."""
    n = len(episodes) * STEPS
    actions = np.tile(np.arange(STEPS), len(episodes))
    recent = rng.uniform(0.0, 1.0, size=(n, B))
    recent[np.arange(n), actions] += 1.0  # in [1, 2] against [0, 1]: separable, yet BC stops early
    return Decisions(recent, rng.uniform(0.0, 1.0, size=(n, B)), actions,
                     np.repeat(np.asarray(episodes), STEPS))


def test_fig4a_by_demonstrations_separates_the_rankings_and_shares_fig4b_subsets():
    rng = np.random.default_rng(3)
    train_ids, test_ids = list(range(8)), list(range(8, 12))
    train, test = _decisions(train_ids, rng), _decisions(test_ids, rng)
    informative_first = list(range(B))
    informative_last = list(range(B - 1, -1, -1))  # 31..0: features 0..3 come 29th to 32nd
    rankings = {"temporal": informative_first, "spatial": informative_last}
    results = run_sweep(train, test, train_ids, rankings, CLASSES, top=30, bottleneck=B, draws=2, seed=0)

    assert list(results["fig4a_demos"]) == ["3", "5"]  # the sizes below the 8 demonstrations
    for size, by_kind in results["fig4a_demos"].items():
        assert list(by_kind["temporal"]) == ["5", "10", "15", "20", "25", "30"]
        for kind in rankings:
            assert by_kind[kind]["30"] == results["fig4b"][kind][size]
        # Five features that tell the action apart against five of noise (chance is 0.25).
        assert by_kind["temporal"]["5"] >= 0.9
        assert by_kind["spatial"]["5"] <= 0.5
    # The full-data Fig. 4a and the sizes of 4b and 5.
    assert results["fig4a"]["temporal"]["5"] >= 0.9 > results["fig4a"]["spatial"]["5"]
    assert list(results["fig4b"]["temporal"]) == ["3", "5", "8"] == list(results["fig5"]["bc"])
    assert results["fig5"]["maxent"] == results["fig4b"]["temporal"]  # the same fits


def test_the_papers_state_is_the_last_clips_features_alone():
    """*done* that names the next sub-task carries the full state; the paper's state (the recent
    features, noise here) does not have it."""
    rng = np.random.default_rng(5)
    train_ids, test_ids = list(range(6)), list(range(6, 9))
    train, test = (_decisions(ids, rng) for ids in (train_ids, test_ids))
    for decisions in (train, test):
        decisions.recent[:] = rng.uniform(0.0, 1.0, size=decisions.recent.shape)
        decisions.done = np.eye(CLASSES)[decisions.actions]
    paper = train.paper_state()
    assert np.array_equal(paper.states([3, 1]), train.recent[:, [3, 1]])
    assert paper.of([0, 1]).recent_only and len(paper.of([0, 1])) == 2 * STEPS
    assert train.states([3, 1]).shape == (len(train), 2 + 2 + CLASSES)
    rankings = {"temporal": list(range(B)), "spatial": list(range(B - 1, -1, -1))}
    full = run_sweep(train, test, train_ids, rankings, CLASSES, top=30, bottleneck=B, draws=1, policies=("maxent",))
    alone = run_sweep(paper, test.paper_state(), train_ids, rankings, CLASSES, top=30, bottleneck=B, draws=1,
                      policies=("maxent",))
    assert min(full["fig4a"]["temporal"].values()) == 1.0
    assert max(alone["fig4a"]["temporal"].values()) <= 0.6  # chance is 0.25
