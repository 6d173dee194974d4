"""The contract every segmentation method keeps, and what the methods share: the robot's action log,
frame-wise labels to segments under the dataset's label rules, and a sticky Viterbi decoding.

A method is told which episodes it may read labels of (``labelled``); every other episode's
``segments`` it must not read, except the robot's own actions where the robot keeps an action log
(:func:`logged_labels`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from formats.dataset import Dataset, Episode, Segment
from learning.segmentation.features import FrameFeatures
from learning.segmentation.metrics import label_streams, runs

FeaturesOf = Callable[[Episode], FrameFeatures]


@dataclass(frozen=True)
class Setting:
    """What a method is given: the dataset, the episodes whose labels it may read, a seed."""

    dataset: Dataset
    labelled: tuple[int, ...]  # episode indices whose segments.json the method may read
    seed: int = 0


class Segmenter:
    """A segmentation method: ``fit`` once on the dataset, then ``segment`` each episode."""

    name = ""
    needs_features = True

    def fit(self, setting: Setting, features_of: FeaturesOf) -> None:
        """Learn what the method needs from the labelled episodes (none for some methods)."""

    def segment(self, episode: Episode, features: FrameFeatures | None) -> list[Segment]:
        raise NotImplementedError


def logged_labels(dataset: Dataset) -> tuple[str, ...]:
    """The labels the robot's own action log records, so no method needs to find them.

    In an interaction (a dataset with a human actor's label: the greeting) the robot acts for itself,
    and a real robot logs what it did and when; its actions' segments are that log. Where every label
    is the robot's (tea), the robot's actions are the demonstration being learned, and nothing is logged.
    """
    if "human" not in dataset.actors.values():
        return ()
    return tuple(label for label in dataset.labels if dataset.actors[label] == "robot")


def streams_to_find(dataset: Dataset) -> tuple[tuple[str, ...], ...]:
    """The label streams (:func:`learning.segmentation.metrics.label_streams`) less the logged labels."""
    logged = set(logged_labels(dataset))
    streams = label_streams(dataset.labels, dataset.header.get("may_overlap", []))
    return tuple(s for s in (tuple(x for x in stream if x not in logged) for stream in streams) if s)


def log_of(episode: Episode, dataset: Dataset) -> list[Segment]:
    """The robot's action log of an episode: its segments of the logged labels."""
    logged = set(logged_labels(dataset))
    return [s for s in episode.segments if s.label in logged]


def to_segments(sequence: np.ndarray, labels: Sequence[str], dataset: Dataset, episode: Episode,
                min_frames: int = 1) -> list[Segment]:
    """Frame-wise labels of one stream (indices into ``labels``) as segments that keep the dataset's
    rules: runs shorter than ``min_frames`` are dropped, and of a label that may not repeat only the
    longest run is kept; times end at the episode's end (``meta.duration_s``)."""
    fps = dataset.fps
    repeatable = set(dataset.header.get("may_repeat", []))
    found = [r for r in runs(sequence) if r[2] - r[1] >= min_frames]
    kept = []
    for index, label in enumerate(labels):
        mine = [r for r in found if r[0] == index]
        kept += mine if label in repeatable else sorted(mine, key=lambda r: r[1] - r[2])[:1]
    duration = float(episode.meta.get("duration_s", len(sequence) / fps))
    segments = []
    for index, start, end in sorted(kept, key=lambda r: r[1]):
        start_s, end_s = frame_time(start, fps), min(frame_time(end, fps), duration)
        if end_s > start_s:
            label = labels[index]
            segments.append(Segment.from_times(label, dataset.actors[label], start_s, end_s, fps))
    return segments


def frame_time(frame: int, fps: float) -> float:
    """The time of ``frame`` in microseconds, rounded down: the format keeps 6 decimals, and a time
    rounded up past ``frame / fps`` would leave that frame out of a segment that starts there."""
    return math.floor(frame / fps * 1e6) / 1e6


def sticky_viterbi(log_likelihood: np.ndarray, stay: float) -> np.ndarray:
    """The most likely state path of an HMM whose states stay with probability ``stay`` a frame and
    otherwise move to any other state alike, given per-frame state log-likelihoods ``(N, S)``."""
    frames, states = log_likelihood.shape
    if states == 1:
        return np.zeros(frames, dtype=np.int64)
    log_stay, log_move = np.log(stay), np.log((1.0 - stay) / (states - 1))
    transition = np.full((states, states), log_move)
    np.fill_diagonal(transition, log_stay)
    score = log_likelihood[0] - np.log(states)
    back = np.zeros((frames, states), dtype=np.int64)
    for t in range(1, frames):
        candidates = score[:, None] + transition
        back[t] = np.argmax(candidates, axis=0)
        score = candidates[back[t], np.arange(states)] + log_likelihood[t]
    path = np.empty(frames, dtype=np.int64)
    path[-1] = int(np.argmax(score))
    for t in range(frames - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path

