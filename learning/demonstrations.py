"""Datasets as learning sees them: the contract's reader, the ITBN's event names, held-out splits.

The format itself (``tlfd-dataset``) and its validation are declared once, in
:mod:`formats.dataset`; this module adds what learning makes of an episode.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from formats.dataset import Dataset, Episode, Segment, read_dataset
from formats.errors import DatasetError
from formats.states import EpisodeStates, read_states

__all__ = ["Dataset", "Episode", "Segment", "load_dataset", "event_name", "event_label", "episode_events",
           "split_key", "split_groups", "successful_episodes", "episode_states"]


def load_dataset(path: str | Path, task: str | None = None) -> Dataset:
    """Read and validate a dataset's successful demonstrations (:func:`formats.dataset.read_dataset`).

    Failed demonstrations are left out before their segments are read (a failed one stops where
    it failed: it shows no task to learn); their indices are in ``left_out``, for the reports."""
    return read_dataset(path, task, leave_out_failed=True)


def episode_states(dataset: Dataset, episode: Episode) -> EpisodeStates:
    """The robot's joint positions, velocities, commanded targets and end-effector poses at each of
    ``episode``'s frames (:mod:`formats.states`); a DatasetError for a dataset without states
    (version 2), which every other reader still reads."""
    return read_states(episode.path, dataset.header, episode.meta)


def event_name(label: str, occurrence: int) -> str:
    """The ITBN event of a label's ``occurrence``-th segment in an episode (1-based)."""
    return label if occurrence == 1 else f"{label}#{occurrence}"


def event_label(event: str) -> str:
    """The label (the action a robot performs) of an ITBN event."""
    return event.split("#", 1)[0]


def episode_events(episode: Episode) -> list[tuple[str, Segment]]:
    """The episode's segments named as events: a label's k-th occurrence (k >= 2) is ``label#k``."""
    seen: dict[str, int] = {}
    named = []
    for segment in episode.segments:
        seen[segment.label] = seen.get(segment.label, 0) + 1
        named.append((event_name(segment.label, seen[segment.label]), segment))
    return named


def successful_episodes(episodes: tuple[Episode, ...] | list[Episode]) -> list[Episode]:
    """The demonstrations that succeeded (``meta.success`` not false): only these are learned from."""
    return [e for e in episodes if e.success]


def split_key(episode: Episode) -> str:
    """What a train/test split keeps together: the episode's group (its participant), else the episode."""
    return episode.group if episode.group is not None else f"episode-{episode.index:06d}"


def split_groups(keys: list[str], test_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Split group keys into (train, test): a seeded shuffle of the sorted keys, the last
    ``floor(test_fraction * n + 0.5)`` (at least one, at most n - 1) held out for testing."""
    unique = sorted(set(keys))
    if len(unique) < 2:
        raise DatasetError(f"need at least 2 groups (participants or episodes) to split, got {len(unique)}")
    order = np.random.default_rng(seed).permutation(len(unique))
    shuffled = [unique[i] for i in order]
    n_test = min(len(unique) - 1, max(1, math.floor(test_fraction * len(unique) + 0.5)))
    return sorted(shuffled[:-n_test]), sorted(shuffled[-n_test:])
