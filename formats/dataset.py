"""The dataset format (``tlfd-dataset``, version 2): declared once, written by ``sim``, read by ``learning``.

Layout::

    DIR/dataset.json                   {"format": "tlfd-dataset", "version": 2, "task", "labels",
                                        "actors", "fps", "width", "height", "cameras", "render_preset",
                                        "seed", "episodes", "group_by", "generator", ...task's own keys}
    DIR/episodes/000000/segments.json  [{"label", "actor", "start_s", "end_s",
                                         "start_frame", "end_frame"}, ...]  (end exclusive, sorted by start)
    DIR/episodes/000000/meta.json      {"seed", "success", "duration_s", "frames", ...task's own keys}
    DIR/episodes/000000/video.mp4      the demonstration camera (H.264, yuv444p)

Everything a reader needs to know about a task is in ``dataset.json``: its ``labels``, which actor
(``robot`` or ``human``) performs each, and ``group_by``, the ``meta.json`` key whose value groups
episodes for a held-out split (``"participant"`` in the greeting: a held-out participant is never
seen in training), or null when every episode is its own group. Version 1 had no ``group_by``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formats import jsonfile
from formats.errors import DatasetError

FORMAT = "tlfd-dataset"
VERSION = 2
GENERATOR = "temporal-lfd 0.1.0"
ACTORS = ("robot", "human")


@dataclass(frozen=True)
class Segment:
    """One labelled interval of an episode, in seconds; frames are ``[start_frame, end_frame)``."""

    label: str
    actor: str
    start_s: float
    end_s: float
    start_frame: int
    end_frame: int

    @staticmethod
    def from_times(label: str, actor: str, start_s: float, end_s: float, fps: float) -> "Segment":
        """A segment whose frame bounds are the frames whose timestamps fall inside it."""
        return Segment(label, actor, round(start_s, 6), round(end_s, 6),
                       int(np.ceil(start_s * fps - 1e-9)), int(np.ceil(end_s * fps - 1e-9)))

    @property
    def interval(self) -> tuple[float, float]:
        return (self.start_s, self.end_s)

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class DatasetHeader:
    """What ``dataset.json`` says of the whole dataset (the writer's side)."""

    task: str
    labels: tuple[str, ...]
    actors: dict[str, str]
    fps: int
    width: int
    height: int
    cameras: tuple[str, ...]
    render_preset: str
    seed: int
    episodes: int
    group_by: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "version": VERSION, "task": self.task, "labels": list(self.labels),
            "actors": self.actors, "fps": self.fps, "width": self.width, "height": self.height,
            "cameras": list(self.cameras), "render_preset": self.render_preset, "seed": self.seed,
            "episodes": self.episodes, "group_by": self.group_by, "generator": GENERATOR, **self.extra,
        }


@dataclass(frozen=True)
class Episode:
    """One demonstration: its labelled segments, its meta record and its split group."""

    index: int
    path: Path
    segments: tuple[Segment, ...]
    meta: dict[str, Any]
    group: str | None = None  # meta[group_by]; None when the dataset groups by episode

    @property
    def success(self) -> bool:
        """Whether the demonstration did what it was meant to (``meta.success``; true when absent)."""
        return bool(self.meta.get("success", True))


@dataclass(frozen=True)
class Dataset:
    """A dataset's header and its episodes."""

    root: Path
    task: str
    labels: tuple[str, ...]
    actors: dict[str, str]
    fps: float
    group_by: str | None
    episodes: tuple[Episode, ...]
    header: dict[str, Any]


def episode_dir(root: Path, index: int) -> Path:
    """The folder of episode ``index``."""
    return Path(root) / "episodes" / f"{index:06d}"


def read_json(path: Path, error: type[Exception] = DatasetError) -> Any:
    """The JSON in ``path``, or ``error`` (a DatasetError) naming the file."""
    return jsonfile.read_json(path, error)


def require_field(record: dict[str, Any], name: str, kinds: type | tuple[type, ...], where: str,
                  error: type[Exception] = DatasetError) -> Any:
    """``record[name]``, checked to be of ``kinds`` (a bool is never a number), or ``error``."""
    if name not in record:
        raise error(f"{where}: missing field '{name}'")
    value = record[name]
    allowed = kinds if isinstance(kinds, tuple) else (kinds,)
    if (isinstance(value, bool) and bool not in allowed) or not isinstance(value, allowed):
        raise error(f"{where}: field '{name}' must be {_kind_names(allowed)}, got {value!r}")
    return value


def _kind_names(kinds: tuple[type, ...]) -> str:
    names = {str: "a string", int: "an integer", float: "a number", list: "a list", dict: "an object",
             bool: "true/false", type(None): "null"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def read_header(root: Path) -> dict[str, Any]:
    """``dataset.json`` of ``root``, validated field by field."""
    path = Path(root) / "dataset.json"
    where = str(path)
    header = read_json(path)
    if not isinstance(header, dict):
        raise DatasetError(f"{path}: expected a JSON object")
    fmt = require_field(header, "format", str, where)
    if fmt != FORMAT:
        raise DatasetError(f"{path}: field 'format' must be '{FORMAT}', got {fmt!r}")
    version = require_field(header, "version", int, where)
    if version != VERSION:
        raise DatasetError(f"{path}: field 'version' is {version}; this reader knows version {VERSION} "
                           "(generate the dataset again)")
    task = require_field(header, "task", str, where)
    if not task:
        raise DatasetError(f"{path}: field 'task' must be a non-empty name")
    labels = require_field(header, "labels", list, where)
    names_ok = all(isinstance(x, str) and x and "#" not in x for x in labels)
    if not labels or not names_ok or len(set(labels)) != len(labels):
        raise DatasetError(f"{path}: field 'labels' must be a non-empty list of distinct names without '#'")
    actors = require_field(header, "actors", dict, where)
    if set(actors) != set(labels) or not all(actor in ACTORS for actor in actors.values()):
        raise DatasetError(
            f"{path}: field 'actors' must give each label one of {', '.join(ACTORS)} (labels: {', '.join(labels)})"
        )
    fps = require_field(header, "fps", (int, float), where)
    if not (math.isfinite(fps) and fps > 0):
        raise DatasetError(f"{path}: field 'fps' must be > 0, got {fps}")
    episodes = require_field(header, "episodes", int, where)
    if episodes < 0:
        raise DatasetError(f"{path}: field 'episodes' must be >= 0, got {episodes}")
    group_by = require_field(header, "group_by", (str, type(None)), where)
    if group_by is not None and not group_by:
        raise DatasetError(f"{path}: field 'group_by' must be a meta.json key or null")
    return header


def read_segments(path: Path, labels: list[str], actors: dict[str, str]) -> tuple[Segment, ...]:
    """An episode's ``segments.json``, validated against the dataset's labels and actors."""
    records = read_json(path)
    if not isinstance(records, list):
        raise DatasetError(f"{path}: expected a JSON list of segments")
    segments: list[Segment] = []
    for i, record in enumerate(records):
        where = f"{path}: segment {i}"
        if not isinstance(record, dict):
            raise DatasetError(f"{where}: expected an object")
        label = require_field(record, "label", str, where)
        if label not in labels:
            raise DatasetError(f"{where}: field 'label' is {label!r}, not one of the dataset's labels {labels}")
        actor = require_field(record, "actor", str, where)
        if actor != actors[label]:
            raise DatasetError(f"{where}: field 'actor' is {actor!r}; dataset.json says {label!r} is {actors[label]!r}")
        start_s = float(require_field(record, "start_s", (int, float), where))
        end_s = float(require_field(record, "end_s", (int, float), where))
        if not (math.isfinite(start_s) and math.isfinite(end_s) and 0 <= start_s < end_s):
            raise DatasetError(f"{where}: needs 0 <= start_s < end_s, got start_s={start_s}, end_s={end_s}")
        start_frame = require_field(record, "start_frame", int, where)
        end_frame = require_field(record, "end_frame", int, where)
        if not 0 <= start_frame <= end_frame:
            raise DatasetError(f"{where}: needs 0 <= start_frame <= end_frame, got {start_frame}, {end_frame}")
        if segments and start_s < segments[-1].start_s:
            raise DatasetError(f"{where}: segments must be sorted by start_s ({start_s} < {segments[-1].start_s})")
        segments.append(Segment(label, actor, start_s, end_s, start_frame, end_frame))
    return tuple(segments)


def read_dataset(path: str | Path, task: str | None = None) -> Dataset:
    """Read and validate a dataset's labels and metas; ``task``, when given, must be the dataset's task.

    Videos are not read: learning the temporal structure needs only the labels.
    """
    root = Path(path)
    if not root.exists():
        raise DatasetError(f"{root}: no such dataset directory")
    if not root.is_dir():
        raise DatasetError(f"{root}: not a directory")
    header = read_header(root)
    if task is not None and header["task"] != task:
        raise DatasetError(f"{root / 'dataset.json'}: this is a {header['task']!r} dataset, not {task!r}")
    labels, actors, group_by = list(header["labels"]), dict(header["actors"]), header["group_by"]
    episode_root = root / "episodes"
    folders = sorted(p for p in episode_root.iterdir() if p.is_dir() and not p.name.startswith(".")) \
        if episode_root.is_dir() else []
    if len(folders) != header["episodes"]:
        raise DatasetError(
            f"{root / 'dataset.json'}: field 'episodes' says {header['episodes']}, "
            f"but {episode_root} holds {len(folders)} episode folders"
        )
    episodes = []
    for folder in folders:
        if not folder.name.isdigit():
            raise DatasetError(f"{folder}: episode folders must be named by their index (000000, 000001, ...)")
        segments = read_segments(folder / "segments.json", labels, actors)
        meta_path = folder / "meta.json"
        meta = read_json(meta_path)
        if not isinstance(meta, dict):
            raise DatasetError(f"{meta_path}: expected a JSON object")
        if "success" in meta:
            require_field(meta, "success", bool, str(meta_path))
        group = None if group_by is None else require_field(meta, group_by, str, str(meta_path))
        episodes.append(Episode(int(folder.name), folder, segments, meta, group))
    if not episodes:
        raise DatasetError(f"{root}: the dataset has no episodes")
    return Dataset(root, header["task"], tuple(labels), actors, float(header["fps"]), group_by,
                   tuple(episodes), header)
