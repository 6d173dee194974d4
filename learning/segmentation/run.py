"""``tlfd segment``: predicted segments for every episode of a dataset, into a new segments folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from formats.dataset import Dataset, Episode, read_dataset
from formats.errors import DatasetError, ParameterError
from learning.segmentation.features import FrameFeatures, episode_features
from learning.segmentation.few_shot import FewShotSegmenter
from learning.segmentation.io import (FORMAT, VERSION, dataset_fingerprint, episode_file, open_folder, refuse_other,
                                      write_episode)
from learning.segmentation.label_free import LabelFreeSegmenter
from learning.segmentation.oracle import OracleSegmenter
from learning.segmentation.segmenter import Segmenter, Setting, logged_labels

SEGMENTERS: dict[str, type[Segmenter]] = {"oracle": OracleSegmenter, "few-shot": FewShotSegmenter,
                                          "label-free": LabelFreeSegmenter}
LIBRARY_EPISODES = 1  # label-free: the skill library is filmed from this many episodes' clips


def choose_labelled(dataset: Dataset, count: int, seed: int) -> tuple[int, ...]:
    """``count`` successful episodes to label, as a person would choose them: one at a time, the one
    that shows the most labels not shown yet (the first such in a ``seed``-shuffled order)."""
    candidates = sorted((e for e in dataset.episodes if e.success), key=lambda e: e.index)
    if count > len(candidates):
        raise ParameterError("labelled", f"asks for {count} labelled episodes; the dataset has {len(candidates)} "
                                         "successful ones")
    order = [candidates[i] for i in np.random.default_rng(seed).permutation(len(candidates))]
    chosen: list[Episode] = []
    shown: set[str] = set()
    while len(chosen) < count:
        rest = [e for e in order if e not in chosen]
        episode = max(rest, key=lambda e: len({s.label for s in e.segments} - shown))  # the first of the best
        chosen.append(episode)
        shown |= {s.label for s in episode.segments}
    return tuple(sorted(e.index for e in chosen))


def segment_dataset(task: str, data_dir: str | Path, out_dir: str | Path, method: str = "few-shot",
                    labelled: int | None = None, seed: int = 0,
                    report: Callable[[str], None] | None = None) -> Path:
    """Write ``method``'s segments of every episode of ``data_dir`` into the segments folder ``out_dir``.

    ``labelled``: few-shot, the K episodes whose labels it reads (default 3). The labelled episodes
    (few-shot) or library episodes (label-free) are a ``seed``-shuffled choice of successful ones,
    named in the folder's header. A rerun with the same arguments makes only the episodes missing."""
    if method not in SEGMENTERS:
        raise ParameterError("method", f"must be one of {', '.join(SEGMENTERS)}, got {method!r}")
    if labelled is not None and method != "few-shot":
        raise ParameterError("labelled", f"is the few-shot method's K; {method} reads no labelled episode")
    if method == "few-shot":
        labelled = 3 if labelled is None else labelled
        if labelled < 1:
            raise ParameterError("labelled", f"must be at least 1, got {labelled}")
    dataset = read_dataset(data_dir, task)
    segmenter = SEGMENTERS[method]()
    if method == "few-shot":
        chosen = choose_labelled(dataset, labelled, seed)
    elif method == "label-free":
        chosen = choose_labelled(dataset, LIBRARY_EPISODES, seed)
    else:
        chosen = tuple(e.index for e in dataset.episodes)
    cache: dict[int, FrameFeatures] = {}

    def features_of(episode: Episode) -> FrameFeatures:
        if episode.index not in cache:
            cache[episode.index] = episode_features(episode, dataset.fps)
        return cache[episode.index]

    header = {
        "format": FORMAT, "version": VERSION, "task": dataset.task, "method": method,
        "labelled": labelled, "labelled_episodes": list(chosen) if method == "few-shot" else [],
        "seed": seed, "logged_labels": list(logged_labels(dataset)) if method != "oracle" else [],
        "dataset": {"path": str(Path(data_dir).resolve()), "fingerprint": dataset_fingerprint(dataset.root)},
    }
    out = Path(out_dir)
    refuse_other(out, header)  # before any video is decoded
    segmenter.fit(Setting(dataset, chosen, seed), features_of)
    if isinstance(segmenter, LabelFreeSegmenter):
        header["library"] = segmenter.library_episodes()
    open_folder(out, header)
    made = 0
    for episode in dataset.episodes:
        if episode_file(out, episode.index).is_file():
            continue
        features = features_of(episode) if segmenter.needs_features else None
        try:
            write_episode(out, dataset, episode, segmenter.segment(episode, features))
        except DatasetError as error:
            raise DatasetError(f"{method} predicted segments that break the dataset's rules: {error}") from None
        cache.pop(episode.index, None)
        made += 1
    if report is not None:
        report(f"segment {task} ({method}{f', K={labelled}' if labelled else ''}): {made} episodes written, "
               f"{len(dataset.episodes) - made} already there, into {out}")
    return out
