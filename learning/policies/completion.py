"""The completion check: whether an attempt at a sub-task happened, judged from its frames alone.

A feature policy knows what it chose (its own decisions) and when its motion ended (it is asked
only while the robot is idle). Whether the chosen sub-task *worked* it must see. The check learns
that from the demonstrations, per sub-task, as a logistic model of an attempt's clip (the reduced
activation map of the frames from one decision to the next, sampled as the policy's clips are):

- **done**: a demonstrated segment's clip, from its start to its end;
- **not done**: an attempt broken off, as a failed skill is: the segment's first ``u`` of its frames
  (``u`` in :data:`BROKEN_OFF`), then the same frames backwards (the executor's recovery takes the
  arm back the way it came and sets down what it held where it was); and the second before the
  segment's start (the robot idle, nothing done: a skill that failed at once).

The clip's description (:func:`attempt_description`) has two halves over the B features, each over
its threshold: the most each feature reached over the clip (the motion: a stirred cup looks like
an unstirred one afterwards, but the spoon went round in it), and the end of the clip less its
start (the frames after the sub-task against those before it: a teabag in the cup, milk in the
tea). Neither half reads a duration: a clip is ``clip_frames`` frames however long the attempt took.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from formats.dataset import Episode
from learning.perception.modeling_itr import clip_indices
from learning.policies.maxent.fit import fit_maxent

# The shares of a segment after which the synthetic failed attempts break off: every skill grasps in
# its first third, where a grasp slips. Later shares would hold most of a skill's motion (the spoon
# going round), and teach the check that the motion does not mean done.
BROKEN_OFF = (0.1, 0.2, 0.3)
IDLE_FRAMES = 10  # the "nothing done" clip: the second (at 10 fps) before a segment starts
ENDS_SHARE = 8  # the clip's start and end: the first and last 1/8 of its frames


def attempt_description(rows: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """``(2 B,)`` of a clip's reduced map ``rows`` ``(T, B)``: each feature's maximum, and its mean over
    the clip's last frames less that over its first, both over the feature's threshold."""
    scaled = np.asarray(rows, dtype=np.float64) / np.maximum(np.asarray(thresholds, dtype=np.float64), 1e-6)
    k = max(1, len(scaled) // ENDS_SHARE)
    return np.concatenate([scaled.max(axis=0), scaled[-k:].mean(axis=0) - scaled[:k].mean(axis=0)])


def broken_off_indices(start: int, end: int, share: float, count: int) -> np.ndarray:
    """``count`` frame indices of an attempt at ``[start, end)`` broken off after ``share`` of it and
    taken back: its first frames forwards, then backwards."""
    cut = start + max(1, int(round((end - start) * share)))
    there = np.arange(start, cut)
    path = np.concatenate([there, there[::-1]])
    return path[clip_indices(0, len(path), count)]


@dataclass(frozen=True)
class CompletionCheck:
    """Per sub-task, the logistic model of :func:`attempt_description`: ``weights`` (labels, 2 B), ``bias``
    (labels,); the probability that an attempt at ``label`` got done is ``sigmoid(w . x + b)``."""

    labels: tuple[str, ...]
    weights: np.ndarray
    bias: np.ndarray

    def probability(self, label: str, description: np.ndarray) -> float:
        k = self.labels.index(label)
        return float(1.0 / (1.0 + np.exp(-(self.weights[k] @ description + self.bias[k]))))

    def scores(self, examples: dict[str, tuple[list[np.ndarray], list[np.ndarray]]],
               threshold: float = 0.5) -> dict[str, dict[str, list[int]]]:
        """Per sub-task, ``{"done": [judged done, of], "not_done": [judged not done, of]}`` on ``examples``."""
        return {label: {"done": [int(sum(self.probability(label, x) >= threshold for x in done)), len(done)],
                        "not_done": [int(sum(self.probability(label, x) < threshold for x in undone)), len(undone)]}
                for label, (done, undone) in examples.items()}

    def to_dict(self) -> dict:
        return {"labels": list(self.labels), "weights": self.weights.tolist(), "bias": self.bias.tolist()}

    @classmethod
    def from_dict(cls, record: dict, labels: Sequence[str], dims: int) -> "CompletionCheck":
        """The check of ``record`` (``to_dict``'s); a ``ValueError`` names what does not fit."""
        weights = np.array(record["weights"], dtype=np.float64)
        bias = np.array(record["bias"], dtype=np.float64)
        if list(record["labels"]) != list(labels) or weights.shape != (len(labels), dims) \
                or bias.shape != (len(labels),):
            raise ValueError(f"the completion check must be over {list(labels)} with {len(labels)} x {dims} weights")
        return cls(tuple(labels), weights, bias)


def episode_examples(episode: Episode, labels: Sequence[str], rows: np.ndarray, thresholds: np.ndarray,
                     clip_frames: int) -> dict[str, tuple[list[np.ndarray], list[np.ndarray]]]:
    """A demonstration's examples for the check (see the module's docstring): per sub-task, the
    descriptions of its segment (done) and of its broken-off attempts and the idle second before it
    (not done). ``rows``: the reduced map of every frame of the episode."""
    examples: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for segment in episode.segments:
        start, end = segment.start_frame, min(segment.end_frame, len(rows))
        if segment.label not in labels or end - start < 2:
            continue
        done, undone = examples.setdefault(segment.label, ([], []))
        done.append(attempt_description(rows[clip_indices(start, end, clip_frames)], thresholds))
        undone.extend(attempt_description(rows[broken_off_indices(start, end, share, clip_frames)], thresholds)
                      for share in BROKEN_OFF)
        if start > 0:
            idle = rows[clip_indices(max(0, start - IDLE_FRAMES), start, clip_frames)]
            undone.append(attempt_description(idle, thresholds))
    return examples


def fit_completion(examples: dict[str, tuple[list[np.ndarray], list[np.ndarray]]], labels: Sequence[str],
                   dims: int, l2: float = 1e-2) -> CompletionCheck:
    """The check from ``examples[label] = (done descriptions, not-done descriptions)``; a sub-task
    without both kinds keeps weights 0 and a bias of 0 (probability 0.5: taken as done)."""
    weights, bias = np.zeros((len(labels), dims)), np.zeros(len(labels))
    for k, label in enumerate(labels):
        done, undone = examples.get(label, ([], []))
        if not done or not undone:
            continue
        # Each segment gives one done example and several not done: repeating the done ones weighs the
        # two kinds alike, so that the prior does not lean towards "not done".
        done = done * max(1, round(len(undone) / len(done)))
        # fit_maxent over two actions is logistic regression: the difference of the two rows is w.
        fitted = fit_maxent(np.array(done + undone), np.array([1] * len(done) + [0] * len(undone)), 2, l2=l2)
        weights[k] = fitted.weights[1] - fitted.weights[0]
        bias[k] = fitted.bias[1] - fitted.bias[0]
    return CompletionCheck(tuple(labels), weights, bias)
