"""Events and interval temporal relationship (ITR) graphs from reduced activation maps (the MSS paper, III-A.1).

A *reduced activation map* is a ``(T, B)`` array: for each of T frames, each of B features' largest
activation over the image. A feature is *expressed* at a frame when its value is above its
threshold (the mean of its expression over the training set). Each feature's binary expression is
closed, then opened (:mod:`scipy.ndimage`), so that a one-frame gap inside an event does not split
it and a one-frame blip is not an event; each remaining run of frames ``[start, end)`` (end
exclusive, like the dataset's frame ranges) is an *event* of that feature, with its peak
activation.

The ITR graph has one node per event and one directed edge per pair of events, labelled with the
paper's seven relations (Allen's, without the inverses): ``b`` before, ``m`` meets, ``o`` overlaps,
``d`` during, ``f`` finishes, ``s`` starts, ``e`` equals. A pair whose relation is an inverse
(``bi``, ``mi``, ...) becomes the edge the other way with the base relation, so no pair is counted
twice; two equal events get one edge, from the lower node to the higher. ``before`` joins only
events of the same feature (a feature's later expression after its earlier one): between
different features it would join almost every pair and says little (the paper's choice).

Written here because no library builds these graphs; the relation of every pair comes from
:func:`learning.intervals.relation_indices` in one vectorised pass.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from learning.intervals import INVERSE, RELATIONS, relation_indices

# The paper's seven relation types, in the order of the R-GCN's relation index.
RELATION_TYPES: tuple[str, ...] = ("b", "m", "o", "d", "f", "s", "e")
TYPE_INDEX: dict[str, int] = {code: index for index, code in enumerate(RELATION_TYPES)}
# For each of Allen's 13 relations (RELATIONS' order): the edge's type, and whether it runs from
# the second interval to the first (an inverse relation read from the other side).
_EDGE_TYPE = np.array([TYPE_INDEX[code if code in TYPE_INDEX else INVERSE[code]] for code in RELATIONS])
_EDGE_FLIPPED = np.array([code not in TYPE_INDEX for code in RELATIONS])


@dataclass(frozen=True)
class Events:
    """The events of one reduced map: parallel arrays, sorted by feature, then start."""

    feature: np.ndarray  # (n,) int: the feature expressed
    start: np.ndarray  # (n,) int: first frame
    end: np.ndarray  # (n,) int: one past the last frame
    peak: np.ndarray  # (n,) float: the feature's largest value over the event

    def __len__(self) -> int:
        return len(self.feature)

    def without(self, features: Iterable[int]) -> "Events":
        """These events less those of ``features`` (erasure)."""
        keep = ~np.isin(self.feature, np.asarray(list(features), dtype=int))
        return Events(self.feature[keep], self.start[keep], self.end[keep], self.peak[keep])


@dataclass(frozen=True)
class ItrGraph:
    """An ITR graph: its events (the nodes) and its typed edges."""

    events: Events
    source: np.ndarray  # (m,) int: node index
    target: np.ndarray  # (m,) int
    relation: np.ndarray  # (m,) int: index into RELATION_TYPES


def feature_thresholds(maps: Iterable[np.ndarray]) -> np.ndarray:
    """Each feature's threshold: the mean of its expression over every frame of ``maps`` (``(T, B)`` each)."""
    stacked = np.concatenate([np.asarray(m, dtype=np.float64).reshape(-1, np.shape(m)[-1]) for m in maps])
    if len(stacked) == 0:
        raise ValueError("thresholds need at least one frame")
    return stacked.mean(axis=0)


def expression(reduced: np.ndarray, thresholds: np.ndarray, closing: int = 3, opening: int = 3) -> np.ndarray:
    """The ``(T, B)`` boolean expression of each feature: above its threshold, closed then opened in time.

    ``closing`` and ``opening`` are the lengths of the structuring elements in frames (1: none);
    a closing of k fills gaps of up to k - 1 frames, an opening of k removes runs of up to k - 1
    frames (3: a one- or two-frame gap is filled, a one- or two-frame blip removed). The map is padded with its first and
    last rows so that the morphology does not eat events that touch the ends of the clip.
    """
    reduced = np.asarray(reduced, dtype=np.float64)
    if reduced.ndim != 2 or reduced.shape[1] != len(thresholds):
        raise ValueError(f"a reduced map must be (T, {len(thresholds)}), got {reduced.shape}")
    active = reduced > np.asarray(thresholds)[None, :]
    pad = max(closing, opening)
    padded = np.pad(active, ((pad, pad), (0, 0)), mode="edge")
    if closing > 1:
        padded = ndimage.binary_closing(padded, structure=np.ones((closing, 1), dtype=bool))
    if opening > 1:
        padded = ndimage.binary_opening(padded, structure=np.ones((opening, 1), dtype=bool))
    return padded[pad:pad + len(reduced)]


def extract_events(reduced: np.ndarray, thresholds: np.ndarray, closing: int = 3, opening: int = 3) -> Events:
    """Every event of a reduced map (see the module's docstring)."""
    reduced = np.asarray(reduced, dtype=np.float64)
    active = expression(reduced, thresholds, closing, opening)
    frames, features = active.shape
    # One row per feature, framed by False, so that every run has a rising and a falling edge.
    rows = np.zeros((features, frames + 2), dtype=np.int8)
    rows[:, 1:-1] = active.T
    steps = np.diff(rows, axis=1)
    feature, start = np.nonzero(steps == 1)
    _, end = np.nonzero(steps == -1)  # the same order: row by row, left to right, one fall per rise
    if len(feature) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return Events(empty, empty, empty, np.zeros(0))
    # Peak of each run: maxima over [start, end) of the feature-major flattened map; the starts and
    # ends interleaved, every other reduceat result is a run's maximum.
    flat = np.append(reduced.T.ravel(), 0.0)
    bounds = np.stack([feature * frames + start, feature * frames + end], axis=1).ravel()
    peak = np.maximum.reduceat(flat, bounds)[::2]
    return Events(feature.astype(np.int64), start.astype(np.int64), end.astype(np.int64), peak)


def itr_edges(events: Events) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The typed edges (source, target, relation type) between ``events``, all pairs in one pass."""
    n = len(events)
    if n < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, empty
    first, second = np.triu_indices(n, 1)
    allen = relation_indices(events.start[first], events.end[first], events.start[second], events.end[second])
    kind = _EDGE_TYPE[allen]
    flipped = _EDGE_FLIPPED[allen]
    source = np.where(flipped, second, first)
    target = np.where(flipped, first, second)
    keep = (kind != TYPE_INDEX["b"]) | (events.feature[first] == events.feature[second])
    return source[keep].astype(np.int64), target[keep].astype(np.int64), kind[keep].astype(np.int64)


def itr_graph(reduced: np.ndarray, thresholds: np.ndarray, closing: int = 3, opening: int = 3) -> ItrGraph:
    """The ITR graph of a reduced map."""
    events = extract_events(reduced, thresholds, closing, opening)
    return graph_of(events)


def graph_of(events: Events) -> ItrGraph:
    """The ITR graph of a set of events."""
    source, target, relation = itr_edges(events)
    return ItrGraph(events, source, target, relation)
