"""Episode labels in the TR-LfD code's text format, both ways.

The format has one line per interval boundary, ``<event>_s <seconds>`` for a start and
``<event>_e <seconds>`` for an end, in time order; blank lines and ``#`` comments are
ignored. A file written by a person labelling video by hand has mistakes, so reading reports
each one with its file and line: a start without an end, an end before its start (or without
one), an unknown event, an unreadable time.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formats.atomic import write_json_atomic, write_text_atomic
from formats.dataset import Problems, Segment, check_segments, read_header, read_json, read_segments
from formats.errors import UserError

TRLFD_FILE = "labels.trlfd.txt"


class LabelError(UserError):
    """A label file that cannot be read; the message names the file and line."""


def to_trlfd(segments: list[dict]) -> str:
    boundaries = []
    for seg in segments:
        boundaries.append((seg["start_s"], 0, f"{seg['label']}_s {seg['start_s']:.6f}"))
        boundaries.append((seg["end_s"], 1, f"{seg['label']}_e {seg['end_s']:.6f}"))
    return "".join(line + "\n" for _, _, line in sorted(boundaries))


def parse_trlfd(text: str, labels: dict[str, str], fps: float, source: str = "<labels>") -> list[Segment]:
    """Read a TR-LfD label file; ``labels`` maps each known event to its actor."""
    open_starts: dict[str, tuple[float, int]] = {}
    segments: list[Segment] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source}:{number}"
        fields = line.split()
        if len(fields) != 2 or fields[0][-2:] not in ("_s", "_e"):
            raise LabelError(f"{where}: expected '<event>_s <seconds>' or '<event>_e <seconds>', got {raw.strip()!r}")
        event, kind = fields[0][:-2], fields[0][-1]
        if event not in labels:
            raise LabelError(f"{where}: unknown event {event!r}; known events: {', '.join(labels)}")
        try:
            time = float(fields[1])
        except ValueError:
            raise LabelError(f"{where}: {fields[1]!r} is not a time in seconds") from None
        if not math.isfinite(time) or time < 0:
            raise LabelError(f"{where}: {fields[1]!r} is not a time in seconds >= 0")
        if kind == "s":
            if event in open_starts:
                raise LabelError(f"{where}: {event} starts again before its start at line "
                                 f"{open_starts[event][1]} ended")
            open_starts[event] = (time, number)
        else:
            if event not in open_starts:
                raise LabelError(f"{where}: {event}_e has no {event}_s before it")
            start, _ = open_starts.pop(event)
            if time < start:
                raise LabelError(f"{where}: {event} ends at {time} s, before its start at {start} s")
            segments.append(Segment.from_times(event, labels[event], start, time, fps))
    if open_starts:
        event, (time, number) = next(iter(open_starts.items()))
        raise LabelError(f"{source}:{number}: {event}_s at {time} s has no {event}_e")
    segments.sort(key=lambda s: (s.start_s, s.label))
    return segments


def _dataset(root: Path) -> dict:
    path = root / "dataset.json"
    if not path.is_file():
        raise UserError(f"{root} is not a dataset: {path} is missing")
    return read_header(root)


def _replace_all(contents: list[tuple[Path, Any]], write: Callable[[Path, Any], Path]) -> list[Path]:
    """Write every ``(path, content)`` with ``write`` (an atomic writer), or none of them.

    Each file is first written under a hidden ``.NAME.new`` beside its target; only when all are
    written are they renamed into place. A write that fails removes the ones written and changes
    nothing.
    """
    for path, _ in contents:
        if path.exists() and not path.is_file():
            raise UserError(f"{path}: exists and is not a file; nothing was written")
    staged: list[Path] = []
    try:
        for path, content in contents:
            staged.append(write(path.with_name(f".{path.name}.new"), content))
    except BaseException as exc:
        for temporary in staged:
            temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise UserError(f"{path}: cannot write it ({exc.strerror or exc}); nothing was written") from exc
        raise
    # Renames of different files cannot be made one atomic step: were the process killed between
    # two of them, some targets would hold the new content, the others the old beside their
    # ``.NAME.new``. Every write that can fail for want of space or permission is done by now.
    for temporary, (path, _) in zip(staged, contents):
        os.replace(temporary, path)
    return [path for path, _ in contents]


def export_trlfd(root: str | Path) -> list[Path]:
    """Write each episode's ``labels.trlfd.txt`` beside its ``segments.json``.

    Every ``segments.json`` is read and checked before any label file is written, so one missing
    or malformed file writes nothing.
    """
    root = Path(root)
    header = _dataset(root)
    episodes = sorted(p for p in (root / "episodes").iterdir() if p.is_dir() and not p.name.startswith("."))
    texts = [(ep / TRLFD_FILE, to_trlfd([s.to_json() for s in read_segments(ep / "segments.json", header,
                                                                            read_json(ep / "meta.json"))]))
             for ep in episodes]  # with its meta: a failed episode's segments follow a failed episode's rules
    return _replace_all(texts, write_text_atomic)


def import_trlfd(root: str | Path) -> list[Path]:
    """Read each episode's ``labels.trlfd.txt`` and write its ``segments.json`` from it.

    Every file is checked before any ``segments.json`` is replaced, and all are replaced or none
    (see :func:`_replace_all`), so one bad file or one failed write changes nothing.
    """
    root = Path(root)
    header = _dataset(root)
    episodes = sorted(p for p in (root / "episodes").iterdir() if (p / TRLFD_FILE).is_file())
    if not episodes:
        raise UserError(f"no {TRLFD_FILE} files under {root / 'episodes'}")
    records = []
    for episode in episodes:
        source = episode / TRLFD_FILE
        segments = [s.to_json() for s in parse_trlfd(source.read_text(), header["actors"], header["fps"], str(source))]
        # The labels a person typed must keep the dataset's rules, as generated ones do: no overlap
        # the task forbids, no repeat it forbids, nothing past the episode's end.
        problems = Problems()
        meta = read_json(episode / "meta.json") if (episode / "meta.json").is_file() else None
        check_segments(segments, header, meta if isinstance(meta, dict) else None, source, problems)
        if problems:
            raise LabelError(problems.found[0])
        records.append((episode / "segments.json", segments))
    return _replace_all(records, write_json_atomic)
