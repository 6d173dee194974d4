"""Temporal action segmentation scores: MoF, Edit and F1@{10,25,50}, as MS-TCN's ``eval.py`` computes them.

The conventions (Farha and Gall, MS-TCN, CVPR 2019, its published ``eval.py``):

- a video is a frame-wise label sequence; a segment is a run of equal labels, background excluded;
- **MoF**: correct frames over all frames, summed over videos (background frames count);
- **Edit**: ``(1 - Levenshtein(P, Y) / max(|P|, |Y|)) * 100`` over the two videos' segment-label
  sequences, averaged over videos (two empty sequences score 100);
- **F1@tau**: each predicted segment, in order, is matched to the ground-truth segment of the same
  label with which its IoU is largest; it is a true positive when that IoU is >= tau and that
  segment is not matched yet, else a false positive; unmatched ground-truth segments are false
  negatives. The counts are summed over videos, then ``F1 = 2 P R / (P + R) * 100``.

Overlapping labels: a frame-wise sequence holds one label a frame, and a dataset may let two labels
overlap (the greeting's ``response`` with the robot's actions; a dual-arm task's two arms). Each
episode is therefore scored as several **streams**, one frame-wise sequence each:
:func:`label_streams` puts two labels in different streams exactly when the dataset's
``may_overlap`` lets them overlap (a greedy colouring of that graph, in the dataset's label order),
so no frame of a stream ever needs two labels. Every stream of every episode is one "video" of the
definitions above: frames, F1 counts and Edit are pooled over streams and episodes alike.

Unsupervised clusters have no names: :func:`match_clusters` maps them to labels by Hungarian
matching over all frames (scipy's ``linear_sum_assignment``) before they are scored, and only to
score them; it is never used to produce segments.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from formats.dataset import Segment

BACKGROUND = -1  # the frame-wise label of a frame in no segment of the stream
OVERLAPS = (0.10, 0.25, 0.50)  # the F1@{10,25,50} thresholds


def label_streams(labels: Sequence[str], may_overlap: Iterable[Sequence[str]]) -> tuple[tuple[str, ...], ...]:
    """The labels grouped into streams: two labels share a stream only when they may not overlap."""
    overlapping = {frozenset(pair) for pair in may_overlap}
    streams: list[list[str]] = []
    for label in labels:
        for stream in streams:
            if all(frozenset((label, other)) not in overlapping for other in stream):
                stream.append(label)
                break
        else:
            streams.append([label])
    return tuple(tuple(stream) for stream in streams)


def frame_labels(segments: Iterable[Segment], labels: Sequence[str], frames: int) -> np.ndarray:
    """One stream's frame-wise labels (an index into ``labels``, or :data:`BACKGROUND`): each segment
    whose label is in ``labels`` covers its frames ``[start_frame, end_frame)``, clipped to ``frames``."""
    sequence = np.full(frames, BACKGROUND, dtype=np.int64)
    for segment in segments:
        if segment.label in labels:
            sequence[max(0, segment.start_frame):min(frames, segment.end_frame)] = labels.index(segment.label)
    return sequence


def runs(sequence: np.ndarray) -> list[tuple[int, int, int]]:
    """The segments of a frame-wise sequence: ``(label, start, end)`` with ``end`` exclusive, background left out."""
    sequence = np.asarray(sequence)
    if sequence.size == 0:
        return []
    starts = np.flatnonzero(np.r_[True, sequence[1:] != sequence[:-1]])
    ends = np.r_[starts[1:], sequence.size]
    return [(int(sequence[s]), int(s), int(e)) for s, e in zip(starts, ends) if sequence[s] != BACKGROUND]


def levenshtein(a: Sequence[int], b: Sequence[int]) -> int:
    """The edit distance between two label sequences (insertions, deletions, substitutions)."""
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        previous, row[0] = row[0], i
        for j, y in enumerate(b, 1):
            previous, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, previous + (x != y))
    return row[-1]


def edit_score(predicted: np.ndarray, truth: np.ndarray) -> float:
    """Edit of one video: ``(1 - Levenshtein / max length) * 100`` over the segment-label sequences."""
    p, y = [r[0] for r in runs(predicted)], [r[0] for r in runs(truth)]
    longest = max(len(p), len(y))
    return 100.0 if longest == 0 else (1.0 - levenshtein(p, y) / longest) * 100.0


def f1_counts(predicted: np.ndarray, truth: np.ndarray, overlap: float) -> tuple[int, int, int]:
    """``(true positives, false positives, false negatives)`` of one video at IoU threshold ``overlap``."""
    p, y = runs(predicted), runs(truth)
    hits = np.zeros(len(y), dtype=bool)
    tp = fp = 0
    for label, start, end in p:
        same = np.array([t[0] == label for t in y], dtype=bool)
        if not same.any():
            fp += 1
            continue
        y_start = np.array([t[1] for t in y])
        y_end = np.array([t[2] for t in y])
        intersection = np.minimum(end, y_end) - np.maximum(start, y_start)
        union = np.maximum(end, y_end) - np.minimum(start, y_start)
        iou = intersection / union * same
        best = int(np.argmax(iou))
        if iou[best] >= overlap and not hits[best]:
            tp += 1
            hits[best] = True
        else:
            fp += 1
    return tp, fp, len(y) - int(hits.sum())


@dataclass
class Scores:
    """The pooled scores of some videos (streams of episodes), in percent, with the counts behind them."""

    mof: float
    edit: float
    f1: dict[float, float]
    frames: int
    correct_frames: int
    videos: int
    counts: dict[float, tuple[int, int, int]] = field(default_factory=dict)  # tau -> (tp, fp, fn)

    def to_json(self) -> dict:
        return {"mof": self.mof, "edit": self.edit,
                **{f"f1@{round(tau * 100)}": value for tau, value in self.f1.items()},
                "frames": self.frames, "correct_frames": self.correct_frames, "videos": self.videos,
                "counts": {f"f1@{round(tau * 100)}": list(c) for tau, c in self.counts.items()}}


def f1_from_counts(tp: int, fp: int, fn: int) -> float:
    """``2 P R / (P + R) * 100``, 0 where it is undefined (no true positive)."""
    if tp == 0:
        return 0.0
    precision, recall = tp / (tp + fp), tp / (tp + fn)
    return 2.0 * precision * recall / (precision + recall) * 100.0


def score(pairs: Iterable[tuple[np.ndarray, np.ndarray]], overlaps: Sequence[float] = OVERLAPS) -> Scores:
    """MoF, Edit and F1@``overlaps`` of ``(predicted, truth)`` frame-wise sequences, one pair a video."""
    correct = total = videos = 0
    edit = 0.0
    counts = {tau: np.zeros(3, dtype=np.int64) for tau in overlaps}
    for predicted, truth in pairs:
        predicted, truth = np.asarray(predicted), np.asarray(truth)
        if predicted.shape != truth.shape:
            raise ValueError(f"a prediction of {predicted.shape[0]} frames for a video of {truth.shape[0]}")
        correct += int((predicted == truth).sum())
        total += truth.size
        edit += edit_score(predicted, truth)
        videos += 1
        for tau in overlaps:
            counts[tau] += f1_counts(predicted, truth, tau)
    if videos == 0:
        raise ValueError("no video to score")
    return Scores(mof=100.0 * correct / total if total else 0.0, edit=edit / videos,
                  f1={tau: f1_from_counts(*map(int, c)) for tau, c in counts.items()},
                  frames=total, correct_frames=correct, videos=videos,
                  counts={tau: tuple(int(x) for x in c) for tau, c in counts.items()})


def episode_streams(predicted: Sequence[Segment], truth: Sequence[Segment], frames: int,
                    streams: Sequence[Sequence[str]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """One episode as ``(predicted, truth)`` frame-wise sequences, one pair a stream."""
    return [(frame_labels(predicted, list(stream), frames), frame_labels(truth, list(stream), frames))
            for stream in streams]


def match_clusters(predicted: Sequence[np.ndarray], truth: Sequence[np.ndarray]) -> dict[int, int]:
    """Cluster id -> label id (background included as a label) maximising the frames they share over
    all videos: Hungarian matching, for scoring unnamed clusters only. A cluster left without a label
    (more clusters than labels) maps to an id of its own below :data:`BACKGROUND`, never correct."""
    clusters = sorted({int(c) for p in predicted for c in np.unique(p)})
    labels = sorted({int(c) for y in truth for c in np.unique(y)})
    shared = np.zeros((len(clusters), len(labels)), dtype=np.int64)
    for p, y in zip(predicted, truth):
        pairs, count = np.unique(np.stack([np.asarray(p), np.asarray(y)]), axis=1, return_counts=True)
        for (c, label), n in zip(pairs.T, count):
            shared[clusters.index(int(c)), labels.index(int(label))] += n
    rows, columns = linear_sum_assignment(shared, maximize=True)
    mapping = {clusters[r]: labels[c] for r, c in zip(rows, columns)}
    unmatched = [c for c in clusters if c not in mapping]
    mapping.update({c: BACKGROUND - 1 - k for k, c in enumerate(unmatched)})
    return mapping


def relabel(sequence: np.ndarray, mapping: dict[int, int]) -> np.ndarray:
    """A frame-wise sequence with each id replaced by ``mapping[id]``."""
    sequence = np.asarray(sequence)
    return np.array([mapping[int(x)] for x in sequence], dtype=np.int64) if sequence.size else sequence.copy()
