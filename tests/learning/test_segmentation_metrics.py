"""The segmentation scores against cases worked by hand (MS-TCN eval.py's conventions)."""

import numpy as np
import pytest

from formats.dataset import Segment
from learning.segmentation.metrics import (BACKGROUND, episode_streams, label_streams, match_clusters, relabel,
                                           runs, score)

A, B, C, _ = 0, 1, 2, BACKGROUND


def scored(predicted, truth):
    return score([(np.array(predicted), np.array(truth))])


def test_an_off_by_one_boundary_costs_one_frame_and_no_segment():
    result = scored([A, A, A, B, B, B, B, B], [A, A, A, A, B, B, B, B])
    assert result.mof == pytest.approx(100 * 7 / 8)
    assert result.edit == pytest.approx(100.0)
    # IoU of A: 3/4, of B: 4/5: both true positives at every threshold.
    assert result.f1 == {0.10: 100.0, 0.25: 100.0, 0.50: 100.0}


def test_an_over_segmentation_costs_edit_and_false_positives():
    # Truth: one A of 10 frames. Predicted: A [0,4), B [4,5), A [5,10).
    result = scored([A] * 4 + [B] + [A] * 5, [A] * 10)
    assert result.mof == pytest.approx(90.0)
    assert result.edit == pytest.approx(100 / 3)  # Levenshtein([A, B, A], [A]) = 2, over 3
    # @10 and @25: the first A (IoU 0.4) matches; the second A (IoU 0.5) finds it matched: FP; B: FP.
    assert result.counts[0.10] == (1, 2, 0) and result.counts[0.25] == (1, 2, 0)
    # @50: the first A is under 0.5 (FP), the second matches (TP).
    assert result.counts[0.50] == (1, 2, 0)
    assert result.f1[0.50] == pytest.approx(50.0)  # P = 1/3, R = 1


def test_a_missed_segment_is_a_false_negative():
    result = scored([A, A, _, _, C, C], [A, A, B, B, C, C])
    assert result.mof == pytest.approx(100 * 4 / 6)
    assert result.edit == pytest.approx(100 * 2 / 3)
    assert result.counts[0.50] == (2, 0, 1)
    assert result.f1[0.50] == pytest.approx(80.0)  # P = 1, R = 2/3


def test_swapped_labels_score_nothing_until_clusters_are_matched():
    predicted, truth = np.array([B, B, B, A, A, A]), np.array([A, A, A, B, B, B])
    swapped = score([(predicted, truth)])
    assert (swapped.mof, swapped.edit, swapped.f1[0.10]) == (0.0, 0.0, 0.0)
    mapping = match_clusters([predicted], [truth])
    assert mapping == {A: B, B: A}
    matched = score([(relabel(predicted, mapping), truth)])
    assert (matched.mof, matched.edit, matched.f1[0.50]) == (100.0, 100.0, 100.0)


def test_clusters_beyond_the_labels_are_never_correct():
    predicted, truth = np.array([0, 0, 0, 1, 2, 2]), np.array([A, A, A, A, B, B])
    mapping = match_clusters([predicted], [truth])
    assert mapping[0] == A and mapping[2] == B and mapping[1] < BACKGROUND
    assert score([(relabel(predicted, mapping), truth)]).mof == pytest.approx(100 * 5 / 6)


def test_f1_counts_are_summed_over_videos_and_edit_averaged():
    perfect = (np.array([A, A, B, B]), np.array([A, A, B, B]))
    missed = (np.array([A, A, A, A]), np.array([A, A, B, B]))  # A's IoU 0.5: TP at 50; B missed
    result = score([perfect, missed])
    assert result.counts[0.50] == (3, 0, 1)
    assert result.f1[0.50] == pytest.approx(2 * 1 * 0.75 / 1.75 * 100)
    assert result.edit == pytest.approx((100 + 50) / 2)
    assert result.mof == pytest.approx(100 * 6 / 8)


def test_background_runs_are_no_segments_and_two_empty_videos_agree():
    assert runs(np.array([_, A, A, _, _, B])) == [(A, 1, 3), (B, 5, 6)]
    result = scored([_, _, _], [_, _, _])
    assert (result.mof, result.edit, result.counts[0.10]) == (100.0, 100.0, (0, 0, 0))


def test_labels_that_may_overlap_go_to_separate_streams():
    labels = ["sd", "prompt", "reward", "abort", "response"]
    greeting = label_streams(labels, [("response", x) for x in labels[:4]])
    assert greeting == (("sd", "prompt", "reward", "abort"), ("response",))
    # Two arms: the left arm's two sub-tasks may overlap either of the right arm's, never each other.
    arms = label_streams(["l1", "r1", "l2", "r2"], [("l1", "r1"), ("l1", "r2"), ("l2", "r1"), ("l2", "r2")])
    assert arms == (("l1", "l2"), ("r1", "r2"))
    assert label_streams(["a", "b", "c"], []) == (("a", "b", "c"),)


def test_an_overlapping_response_is_scored_in_its_own_stream():
    fps = 10
    truth = [Segment.from_times("sd", "robot", 0.0, 0.6, fps), Segment.from_times("response", "human", 0.4, 1.0, fps)]
    predicted = [Segment.from_times("sd", "robot", 0.0, 0.6, fps),
                 Segment.from_times("response", "human", 0.5, 1.0, fps)]
    streams = label_streams(["sd", "response"], [("sd", "response")])
    pairs = episode_streams(predicted, truth, 10, streams)
    assert [list(y) for _, y in pairs] == [[0] * 6 + [_] * 4, [_] * 4 + [0] * 6]
    result = score(pairs)
    assert result.videos == 2 and result.mof == pytest.approx(100 * 19 / 20)
    assert result.counts[0.50] == (2, 0, 0)
