"""A segments folder (``tlfd-segments``, version 1): predicted segments of every episode of a dataset.

Layout, mirroring the dataset's::

    S/segments.json                    {"format": "tlfd-segments", "version": 1, "task", "method",
                                        "labelled", "labelled_episodes", "seed", "logged_labels",
                                        "dataset": {"path", "fingerprint"}, ...the method's own keys}
    S/episodes/000000/segments.json    the episode's segments, in the dataset's own shape and rules

The fingerprint (:func:`dataset_fingerprint`) ties the folder to the dataset it was made from: a
reader refuses to apply it to another. Every file is written atomically (a temporary name, then a
rename), so a rerun finds each episode complete or absent and makes only the absent ones.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

from formats.atomic import write_json_atomic
from formats.dataset import Dataset, Episode, Problems, Segment, check_segments, episode_dir, read_json, read_segments
from formats.errors import DatasetError, UserError

FORMAT = "tlfd-segments"
VERSION = 1
HEADER = "segments.json"


def dataset_fingerprint(root: Path) -> str:
    """sha256 over ``dataset.json`` and every episode's ``meta.json`` (name and bytes, in index order)."""
    root = Path(root)
    digest = hashlib.sha256()
    files = [root / "dataset.json"] + sorted((root / "episodes").glob("[0-9]*/meta.json"))
    for path in files:
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def episode_file(folder: Path, index: int) -> Path:
    """Where a segments folder keeps episode ``index``'s segments."""
    return episode_dir(folder, index) / "segments.json"


def read_header(folder: Path) -> dict[str, Any]:
    """``S/segments.json``, checked to be a segments folder's header (a UserError naming it otherwise)."""
    path = Path(folder) / HEADER
    if not path.is_file():
        raise UserError(f"{folder}: not a segments folder (no {HEADER}; write one with tlfd segment)")
    header = read_json(path)
    if not isinstance(header, dict) or header.get("format") != FORMAT or header.get("version") != VERSION:
        raise UserError(f"{path}: not a {FORMAT} version {VERSION} header")
    for name in ("task", "method", "dataset"):
        if name not in header:
            raise UserError(f"{path}: missing field '{name}'")
    if not isinstance(header["dataset"], dict) or not isinstance(header["dataset"].get("fingerprint"), str):
        raise UserError(f"{path}: field 'dataset' must hold the source dataset's 'fingerprint'")
    return header


def refuse_other(folder: Path, header: dict[str, Any]) -> bool:
    """Whether ``folder`` already holds this run's segments (a rerun resumes it); refused (a
    UserError): a folder that holds something other than a segments folder, or segments of another
    method, setting or dataset."""
    folder = Path(folder)
    if folder.exists() and any(folder.iterdir()):
        there = read_header(folder)
        keys = ("task", "method", "labelled", "labelled_episodes", "seed")
        if there["dataset"]["fingerprint"] != header["dataset"]["fingerprint"]:
            raise UserError(f"{folder}: holds segments of another dataset ({there['dataset'].get('path')}); "
                            "choose a new --out")
        differs = [k for k in keys if there.get(k) != header.get(k)]
        if differs:
            raise UserError(f"{folder}: holds segments by {there['method']} with other settings "
                            f"({', '.join(f'{k}={there.get(k)!r}' for k in differs)}); choose a new --out")
        return True
    return False


def open_folder(folder: Path, header: dict[str, Any]) -> None:
    """Start or resume a segments folder: write ``header``, or check that the one there is the same run's."""
    if not refuse_other(folder, header):
        write_json_atomic(Path(folder) / HEADER, header)


def write_episode(folder: Path, dataset: Dataset, episode: Episode, segments: list[Segment]) -> Path:
    """Check an episode's predicted segments with the dataset's own rules (as hand-made ones are), then
    write them atomically; a DatasetError names the first problem."""
    path = episode_file(folder, episode.index)
    records = [s.to_json() for s in segments]
    problems = Problems()
    check_segments(records, dataset.header, episode.meta, path, problems)
    problems.raise_first(Path(folder))
    return write_json_atomic(path, records)


def with_segments(dataset: Dataset, folder: str | Path) -> Dataset:
    """``dataset`` with every episode's segments read from the segments folder ``folder`` instead.

    The folder must come from this dataset (the same fingerprint) and be complete for its episodes;
    each file is checked against the dataset's rules, as the dataset's own are."""
    folder = Path(folder)
    header = read_header(folder)
    if header["dataset"]["fingerprint"] != dataset_fingerprint(dataset.root):
        raise UserError(f"{folder}: its segments are of another dataset ({header['dataset'].get('path')}), "
                        f"not of {dataset.root} (the fingerprints differ)")
    if header["task"] != dataset.task:
        raise UserError(f"{folder}: segments of a {header['task']!r} dataset, not {dataset.task!r}")
    episodes = []
    for episode in dataset.episodes:
        path = episode_file(folder, episode.index)
        if not path.is_file():
            raise DatasetError(f"{path}: missing (rerun tlfd segment with the same options to complete {folder})")
        episodes.append(dataclasses.replace(episode, segments=read_segments(path, dataset.header, episode.meta)))
    return dataclasses.replace(dataset, episodes=tuple(episodes))
