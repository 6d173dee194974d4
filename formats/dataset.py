"""The dataset format (``tlfd-dataset``, version 3): declared once, written by ``sim``, read by ``learning``.

Layout::

    DIR/dataset.json                   {"format": "tlfd-dataset", "version": 2, "task", "labels",
                                        "actors", "fps", "width", "height", "cameras", "render_preset",
                                        "seed", "episodes", ["successful",] "group_by", "generator",
                                        ["states",] ...task's own keys, ["failed_episodes"]}
    DIR/episodes/000000/segments.json  [{"label", "actor", "start_s", "end_s",
                                         "start_frame", "end_frame"}, ...]  (end exclusive, sorted by start)
    DIR/episodes/000000/meta.json      {"seed", "success", "duration_s", "frames", ...task's own keys}
    DIR/episodes/000000/video.mp4      the demonstration camera (H.264, yuv444p)
    DIR/episodes/000000/states.npz     the robot's joints, commands and end effectors at each frame
                                       (version 3, where dataset.json has ``states``: formats.states)
    DIR/.lock                          held by the run writing the dataset (parallel.locking)

Everything a reader needs to know about a task is in ``dataset.json``: its ``labels``, which actor
(``robot`` or ``human``) performs each, and ``group_by``, the ``meta.json`` key whose value groups
episodes for a held-out split (``"participant"`` in the greeting: a held-out participant is never
seen in training), or null when every episode is its own group. Version 1 had no ``group_by``.
Version 3 added ``states`` (:class:`formats.states.StateSchema`) and each episode's ``states.npz``;
a version 2 dataset, without them, is read as before by everything that does not need states.

Failed demonstrations (``meta.success`` false) are part of a dataset, and every rule below holds
for them as for the others. A failed episode's segments are what was performed up to the
failure: each sub-task that started has its segment, the one that failed while it ran included
(from its start to the moment it stopped, so possibly shorter than the sub-task); a sub-task that
failed before it started (a precondition, a pose out of reach) has none, so a failed episode may
have no segment at all, where a successful one has at least one. ``meta.failure``, where the task
writes it, names the sub-task and why. Readers that learn leave failed episodes out before they
read their segments (:func:`read_dataset` with ``leave_out_failed``).

Two keys of ``dataset.json`` are written only where they say something, so that a dataset of
successful demonstrations reads as it always has: ``failed_episodes``, the sorted indices of the
failed episodes (absent: none failed, or a writer older than the key), written when the run ends;
and ``successful``, the number of successful demonstrations asked for (``tlfd generate
--successful N``): the run then made the first ``episodes`` episodes of its seed, as many as it
took for N of them to succeed, and at most :data:`ATTEMPTS_PER_SUCCESSFUL` times N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formats import jsonfile
from formats.errors import DatasetError
from formats.states import StateSchema

FORMAT = "tlfd-dataset"
VERSION = 3
READABLE_VERSIONS = (2, 3)  # version 2: no per-frame states
GENERATOR = "temporal-lfd 0.1.0"
ACTORS = ("robot", "human")
ATTEMPTS_PER_SUCCESSFUL = 10  # a run asked for N successful demonstrations makes at most 10 N episodes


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
    may_repeat: tuple[str, ...] = ()  # labels that may occur more than once in an episode
    may_overlap: tuple[tuple[str, str], ...] = ()  # pairs of labels whose segments may overlap
    extra: dict[str, Any] = field(default_factory=dict)
    successful: int | None = None  # the successful demonstrations asked for; ``episodes`` then grows to them
    states: StateSchema | None = None  # the per-frame robot states each episode's states.npz holds

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "version": VERSION, "task": self.task, "labels": list(self.labels),
            "actors": self.actors, "fps": self.fps, "width": self.width, "height": self.height,
            "cameras": list(self.cameras), "render_preset": self.render_preset, "seed": self.seed,
            "episodes": self.episodes, **({"successful": self.successful} if self.successful is not None else {}),
            "group_by": self.group_by, "may_repeat": list(self.may_repeat),
            "may_overlap": [list(pair) for pair in self.may_overlap], "generator": GENERATOR,
            **({"states": self.states.to_json()} if self.states is not None else {}), **self.extra,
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
    left_out: tuple[int, ...] = ()  # the failed episodes a reader left out unread (``leave_out_failed``)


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
    if set(kinds) >= {int, float}:
        kinds = tuple(k for k in kinds if k is not int)
    names = {str: "a string", int: "an integer", float: "a number", list: "a list", dict: "an object",
             bool: "true/false", type(None): "null"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


class Problems:
    """Every problem found in a dataset, each naming its file, field or line and what was expected."""

    def __init__(self) -> None:
        self.found: list[str] = []

    def add(self, message: str) -> None:
        self.found.append(message)

    def __bool__(self) -> bool:
        return bool(self.found)

    def raise_first(self, root: Path) -> None:
        """A DatasetError with the first problem (and how many more there are), if any."""
        if self.found:
            more = len(self.found) - 1
            suffix = f" (and {more} more problem{'s' if more > 1 else ''}: tlfd validate {root})" if more else ""
            raise DatasetError(self.found[0] + suffix)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_header(header: Any, path: Path, problems: Problems) -> bool:
    """Check ``dataset.json``; returns whether the episodes can be checked against it."""
    where = str(path)
    if not isinstance(header, dict):
        problems.add(f"{path}: expected a JSON object")
        return False
    try:
        fmt = require_field(header, "format", str, where)
        if fmt != FORMAT:
            raise DatasetError(f"{path}: field 'format' must be '{FORMAT}', got {fmt!r}")
        version = require_field(header, "version", int, where)
        if version not in READABLE_VERSIONS:
            raise DatasetError(f"{path}: field 'version' is {version}; this reader knows versions "
                               f"{', '.join(map(str, READABLE_VERSIONS))} (generate the dataset again)")
        if "states" in header:
            if version < 3:
                raise DatasetError(f"{path}: field 'states' needs version 3 or later, got version {version}")
            StateSchema.from_json(header["states"], where)
    except DatasetError as error:
        problems.add(str(error))
        return False
    checks: list[tuple[str, Any]] = []
    usable = True
    for name, kinds in (("task", str), ("labels", list), ("actors", dict), ("fps", (int, float)),
                        ("episodes", int), ("group_by", (str, type(None))), ("may_repeat", list),
                        ("may_overlap", list)):
        try:
            checks.append((name, require_field(header, name, kinds, where)))
        except DatasetError as error:
            problems.add(str(error))
            usable = False
    if not usable:
        return False
    values = dict(checks)
    labels = values["labels"]
    if not values["task"]:
        problems.add(f"{path}: field 'task' must be a non-empty name")
    if not labels or not all(isinstance(x, str) and x and "#" not in x for x in labels) or len(set(labels)) != len(labels):
        problems.add(f"{path}: field 'labels' must be a non-empty list of distinct names without '#'")
        return False
    actors = values["actors"]
    if set(actors) != set(labels) or not all(actor in ACTORS for actor in actors.values()):
        problems.add(f"{path}: field 'actors' must give each label one of {', '.join(ACTORS)} "
                     f"(labels: {', '.join(labels)})")
    if not (_number(values["fps"]) and values["fps"] > 0):
        problems.add(f"{path}: field 'fps' must be a number > 0, got {values['fps']!r}")
        usable = False
    if values["episodes"] < 0:
        problems.add(f"{path}: field 'episodes' must be >= 0, got {values['episodes']}")
    if values["group_by"] == "":
        problems.add(f"{path}: field 'group_by' must be a meta.json key or null")
    if not all(label in labels for label in values["may_repeat"]):
        problems.add(f"{path}: field 'may_repeat' must list labels of the dataset, got {values['may_repeat']}")
    pairs = values["may_overlap"]
    if not all(isinstance(p, list) and len(p) == 2 and all(x in labels for x in p) and p[0] != p[1] for p in pairs):
        problems.add(f"{path}: field 'may_overlap' must list pairs of two different labels, got {pairs}")
    successful = header.get("successful")
    if "successful" in header and not (isinstance(successful, int) and not isinstance(successful, bool)
                                       and successful >= 1):
        problems.add(f"{path}: field 'successful' must be an integer >= 1 (the successful demonstrations "
                     f"asked for), got {successful!r}")
    failed = header.get("failed_episodes")
    if "failed_episodes" in header and not (
            isinstance(failed, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in failed)
            and failed == sorted(set(failed)) and all(0 <= i < values["episodes"] for i in failed)):
        problems.add(f"{path}: field 'failed_episodes' must be the sorted indices of failed episodes, each "
                     f"in [0, {values['episodes']}), got {failed!r}")
    return usable


def read_header(root: Path) -> dict[str, Any]:
    """``dataset.json`` of ``root``, validated field by field (a DatasetError on the first problem)."""
    path = Path(root) / "dataset.json"
    header = read_json(path)
    problems = Problems()
    check_header(header, path, problems)
    problems.raise_first(Path(root))
    return header


def check_segments(records: Any, header: dict[str, Any], meta: dict[str, Any] | None, path: Path,
                   problems: Problems) -> tuple[Segment, ...]:
    """An episode's segments, checked against the dataset's labels, actors and label rules, their
    frames against their times, and both against the episode's duration and frame count."""
    if not isinstance(records, list):
        problems.add(f"{path}: expected a JSON list of segments")
        return ()
    if not records and (meta is None or meta.get("success", True) is not False):
        problems.add(f"{path}: no segments (a successful episode shows at least one labelled event; "
                     "only a failed one may have none)")
    labels, actors, fps = header["labels"], header["actors"], float(header["fps"])
    duration = meta.get("duration_s") if meta else None
    frames = meta.get("frames") if meta else None
    segments: list[Segment] = []
    for i, record in enumerate(records):
        where = f"{path}: segment {i}"
        if not isinstance(record, dict):
            problems.add(f"{where}: expected an object")
            continue
        try:
            label = require_field(record, "label", str, where)
            actor = require_field(record, "actor", str, where)
            start_s = require_field(record, "start_s", (int, float), where)
            end_s = require_field(record, "end_s", (int, float), where)
            start_frame = require_field(record, "start_frame", int, where)
            end_frame = require_field(record, "end_frame", int, where)
        except DatasetError as error:
            problems.add(str(error))
            continue
        if label not in labels:
            problems.add(f"{where}: field 'label' is {label!r}, not one of the dataset's labels {labels}")
            continue
        if actor != actors.get(label):
            problems.add(f"{where}: field 'actor' is {actor!r}; dataset.json says {label!r} is {actors.get(label)!r}")
        if not (_number(start_s) and _number(end_s) and 0 <= start_s < end_s):
            problems.add(f"{where}: needs finite times with 0 <= start_s < end_s, got start_s={start_s}, end_s={end_s}")
            continue
        if _number(duration) and end_s > duration + 1e-6:
            problems.add(f"{where}: ends at {end_s} s, after the episode's end ({duration} s, meta.json duration_s)")
        expected = Segment.from_times(label, actor, start_s, end_s, fps)
        if (start_frame, end_frame) != (expected.start_frame, expected.end_frame):
            problems.add(f"{where}: frames [{start_frame}, {end_frame}) disagree with its times at {fps:g} fps "
                         f"(expected [{expected.start_frame}, {expected.end_frame}))")
        if isinstance(frames, int) and not isinstance(frames, bool) and end_frame > frames:
            problems.add(f"{where}: end_frame {end_frame} is past the episode's {frames} frames")
        if segments and start_s < segments[-1].start_s:
            problems.add(f"{where}: segments must be sorted by start_s ({start_s} < {segments[-1].start_s})")
        segments.append(Segment(label, actor, float(start_s), float(end_s), start_frame, end_frame))
    _check_label_rules(segments, header, path, problems)
    return tuple(segments)


def _check_label_rules(segments: list[Segment], header: dict[str, Any], path: Path, problems: Problems) -> None:
    repeatable = set(header.get("may_repeat", []))
    overlapping = {frozenset(pair) for pair in header.get("may_overlap", []) if isinstance(pair, list)}
    for i, a in enumerate(segments):
        for b in segments[i + 1:]:
            if b.start_s >= a.end_s - 1e-9:
                continue
            if a.label == b.label:
                problems.add(f"{path}: two {a.label!r} segments overlap ([{a.start_s}, {a.end_s}] and "
                             f"[{b.start_s}, {b.end_s}])")
            elif frozenset((a.label, b.label)) not in overlapping:
                problems.add(f"{path}: {a.label!r} [{a.start_s}, {a.end_s}] overlaps {b.label!r} "
                             f"[{b.start_s}, {b.end_s}]; dataset.json's may_overlap does not allow it")
    counts: dict[str, int] = {}
    for segment in segments:
        counts[segment.label] = counts.get(segment.label, 0) + 1
        if counts[segment.label] == 2 and segment.label not in repeatable:
            problems.add(f"{path}: label {segment.label!r} occurs more than once; dataset.json's may_repeat "
                         f"allows repeats of {sorted(repeatable) or 'no label'}")


def read_segments(path: Path, header: dict[str, Any], meta: dict[str, Any] | None = None) -> tuple[Segment, ...]:
    """An episode's ``segments.json``, checked (:func:`check_segments`); a DatasetError on the first problem."""
    problems = Problems()
    segments = check_segments(read_json(path), header, meta, Path(path), problems)
    problems.raise_first(Path(path).parent)
    return segments


def check_meta(meta: Any, header: dict[str, Any], path: Path, problems: Problems) -> dict[str, Any] | None:
    """An episode's ``meta.json``: ``duration_s`` and ``frames`` (and the group key) of the right kinds."""
    if not isinstance(meta, dict):
        problems.add(f"{path}: expected a JSON object")
        return None
    where = str(path)
    for name, kinds in (("duration_s", (int, float)), ("frames", int)):
        try:
            value = require_field(meta, name, kinds, where)
            if not (_number(value) and value >= 0):
                problems.add(f"{where}: field '{name}' must be >= 0, got {value}")
        except DatasetError as error:
            problems.add(str(error))
    if "success" in meta and not isinstance(meta["success"], bool):
        problems.add(f"{where}: field 'success' must be true/false, got {meta['success']!r}")
    if header.get("group_by"):
        try:
            require_field(meta, header["group_by"], str, where)
        except DatasetError as error:
            problems.add(f"{error} (dataset.json groups episodes by it)")
    return meta


def inspect_dataset(path: str | Path, task: str | None = None, media: str = "headers",
                    leave_out_failed: bool = False) -> tuple[Dataset | None, list[str]]:
    """Check a whole dataset and return it (None when it cannot be read) with every problem found.

    ``media`` says how far the media files are checked against ``meta.json``: ``"none"``,
    ``"headers"`` (each video's container and frame count, the audio's rate and length, the depth
    array's shape: milliseconds an episode) or ``"decode"`` (every video frame decoded).
    ``leave_out_failed``: a failed episode's ``meta.json`` is checked, but its segments and media
    are neither read nor checked, and the episode is not among the dataset's episodes; its index
    is in ``left_out`` (the readers that learn: a failed demonstration shows no task to learn).
    """
    root = Path(path)
    problems = Problems()
    if not root.exists():
        return None, [f"{root}: no such dataset directory"]
    if not root.is_dir():
        return None, [f"{root}: not a directory"]
    header_path = root / "dataset.json"
    try:
        header = read_json(header_path)
    except DatasetError as error:
        return None, [str(error)]
    if not check_header(header, header_path, problems):
        return None, problems.found
    if task is not None and header["task"] != task:
        problems.add(f"{header_path}: this is a {header['task']!r} dataset, not {task!r}")
        return None, problems.found
    episode_root = root / "episodes"
    folders = sorted(p for p in episode_root.iterdir() if p.is_dir() and not p.name.startswith(".")) \
        if episode_root.is_dir() else []
    if len(folders) != header["episodes"]:
        problems.add(f"{header_path}: field 'episodes' says {header['episodes']}, "
                     f"but {episode_root} holds {len(folders)} episode folders")
    if not folders:
        problems.add(f"{root}: the dataset has no episodes")
    episodes, left_out, failed, succeeded = [], [], [], 0
    for folder in folders:
        if not folder.name.isdigit():
            problems.add(f"{folder}: episode folders must be named by their index (000000, 000001, ...)")
            continue
        try:
            meta = check_meta(read_json(folder / "meta.json"), header, folder / "meta.json", problems)
        except DatasetError as error:
            problems.add(str(error))
            continue
        if meta is not None and meta.get("success", True) is False:
            failed.append(int(folder.name))
            if leave_out_failed:
                left_out.append(int(folder.name))
                continue
        elif meta is not None:
            succeeded += 1
        try:
            records = read_json(folder / "segments.json")
        except DatasetError as error:
            problems.add(str(error))
            continue
        segments = check_segments(records, header, meta, folder / "segments.json", problems)
        if meta is None:
            continue
        if media != "none":
            from formats.media import check_media

            check_media(folder, header, meta, problems.add, decode=media == "decode")
        group_by = header["group_by"]
        group = meta.get(group_by) if group_by else None
        episodes.append(Episode(int(folder.name), folder, segments, meta, group if isinstance(group, str) else None))
    _check_outcome(header, header_path, failed, succeeded, problems)
    dataset = Dataset(root, header["task"], tuple(header["labels"]), dict(header["actors"]), float(header["fps"]),
                      header["group_by"], tuple(episodes), header, tuple(left_out))
    return dataset, problems.found


def _check_outcome(header: dict[str, Any], path: Path, failed: list[int], succeeded: int, problems: Problems) -> None:
    """``dataset.json``'s record of the run's outcome against the episodes' ``meta.json``."""
    listed = header.get("failed_episodes")
    if isinstance(listed, list) and listed != failed:
        problems.add(f"{path}: field 'failed_episodes' says {listed}, but the episodes' meta.json say "
                     f"{failed or 'none'} failed")
    asked = header.get("successful")
    if not isinstance(asked, int) or isinstance(asked, bool):
        return
    limit = ATTEMPTS_PER_SUCCESSFUL * asked
    said = f"{path}: field 'successful' asks for {asked} successful demonstrations, but {succeeded} of the " \
           f"{header['episodes']} episodes succeeded"
    if succeeded > asked:
        problems.add(f"{said} (a run stops when {asked} have)")
    elif succeeded < asked and header["episodes"] < limit:
        problems.add(f"{said} (fewer only when the run gave up after {limit}; rerun generate with the same "
                     "options to complete it)")


def read_dataset(path: str | Path, task: str | None = None, media: str = "headers",
                 leave_out_failed: bool = False) -> Dataset:
    """Read and validate a dataset (:func:`inspect_dataset`); ``task``, when given, must be the
    dataset's task. A DatasetError names the first problem and how many more there are."""
    dataset, found = inspect_dataset(path, task, media, leave_out_failed)
    problems = Problems()
    problems.found = found
    problems.raise_first(Path(path))
    assert dataset is not None
    return dataset
