"""Rerun recordings of simulated episodes, on a simulation-time timeline.

Each episode logs under ``episodes/<index>/`` into a part file of its own (so worker
processes never share a stream); :func:`merge_parts` then sends every part's chunks, in
episode order, into the one ``.rrd`` the user asked for, with a blueprint.

An :class:`EpisodeRecorder` keeps what it is given and writes it when it closes, one
``rr.send_columns`` call per entity and kind (rerun's columnar API for time series): one chunk
each, where a ``rr.log`` per frame, pose and scalar would make a chunk of its own for most of them,
many times the lower bound that ``rerun rrd stats`` reports.
Camera frames are JPEG-encoded as they come, so an episode's memory is its compressed frames.
"""

from __future__ import annotations

import io
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

TIMELINE = "sim_time"
AXIS_LENGTH = 0.05  # m, the drawn axes of a pose


class EpisodeRecorder:
    """Logs one episode: camera frames, the sub-task timeline, gripper poses, scalars, text."""

    def __init__(self, path: str | Path, application_id: str, recording_id: str, prefix: str,
                 jpeg_quality: int = 85):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.tmp")
        self.stream = rr.RecordingStream(application_id, recording_id=recording_id)
        self.stream.save(self._tmp)
        self.prefix = prefix.rstrip("/")
        self.jpeg_quality = jpeg_quality
        # (entity, kind) -> (times, rows): each row a dict of one log call's fields.
        self._series: dict[tuple[str, str], tuple[list[float], list[dict[str, Any]]]] = defaultdict(lambda: ([], []))

    def at(self, t: float) -> None:
        """Set the stream's time, for a caller that logs on :attr:`stream` directly."""
        self.stream.set_time(TIMELINE, duration=float(t))

    def _add(self, t: float, name: str, kind: str, **row: Any) -> None:
        times, rows = self._series[(f"{self.prefix}/{name}", kind)]
        times.append(float(t))
        rows.append(row)

    def image(self, t: float, name: str, image: np.ndarray) -> None:
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(np.asarray(image)).save(buffer, format="JPEG", quality=self.jpeg_quality)
        self._add(t, name, "image", blob=buffer.getvalue())

    def state(self, t: float, name: str, state: str) -> None:
        """A lane of the state timeline: ``state`` from ``t`` on."""
        self._add(t, name, "state", state=state)

    def scalar(self, t: float, name: str, value: float) -> None:
        self._add(t, name, "scalar", scalars=float(value))

    def text(self, t: float, name: str, text: str, level: str = "INFO") -> None:
        self._add(t, name, "text", text=text, level=level)

    def document(self, t: float, name: str, text: str, media_type: str = "text/markdown") -> None:
        """A text document (shown whole, as of the time cursor)."""
        self._add(t, name, "document", text=text, media_type=media_type)

    def pose(self, t: float, name: str, position: np.ndarray, quaternion_wxyz: np.ndarray) -> None:
        """A coordinate frame in the world (MuJoCo's w, x, y, z quaternion order)."""
        w, x, y, z = (float(v) for v in quaternion_wxyz)
        self._add(t, name, "pose", translation=np.asarray(position, float), quaternion=[x, y, z, w])

    def pose_matrix(self, t: float, name: str, transform: np.ndarray) -> None:
        """A coordinate frame given as a 4x4 homogeneous transform."""
        transform = np.asarray(transform, float)
        self._add(t, name, "pose_matrix", translation=transform[:3, 3].copy(), mat3x3=transform[:3, :3].copy())

    def points(self, t: float, name: str, positions: np.ndarray, colors=None, radii: float = 0.01) -> None:
        positions = np.asarray(positions, float).reshape(-1, 3)
        colors = None if colors is None else np.broadcast_to(np.asarray(colors), (len(positions), np.shape(colors)[-1]))
        self._add(t, name, "points", positions=positions, colors=colors, radii=np.full(len(positions), float(radii)))

    def close(self) -> Path:
        for (entity, kind), (times, rows) in self._series.items():
            order = np.argsort(times, kind="stable")  # columns in time order; ties keep the logging order
            rows = [rows[i] for i in order]
            self.stream.send_columns(entity, [rr.TimeColumn(TIMELINE, duration=np.asarray(times)[order])],
                                     _columns(kind, rows))
        self._series.clear()
        self.stream.flush()
        self.stream.disconnect()
        os.replace(self._tmp, self.path)
        return self.path


def _columns(kind: str, rows: list[dict[str, Any]]) -> Any:
    """The component columns of one entity's rows of ``kind`` (one row per time)."""
    def field(name: str) -> list[Any]:
        return [row[name] for row in rows]

    if kind == "image":
        return rr.EncodedImage.columns(blob=field("blob"), media_type=["image/jpeg"] * len(rows))
    if kind == "state":
        return rr.StateChange.columns(state=field("state"))
    if kind == "scalar":
        return rr.Scalars.columns(scalars=field("scalars"))
    if kind == "text":
        return rr.TextLog.columns(text=field("text"), level=field("level"))
    if kind == "document":
        return rr.TextDocument.columns(text=field("text"), media_type=field("media_type"))
    axes = rr.TransformAxes3D.columns(axis_length=[AXIS_LENGTH] * len(rows))
    if kind == "pose":
        return [*rr.Transform3D.columns(translation=np.stack(field("translation")),
                                        quaternion=np.array(field("quaternion"))), *axes]
    if kind == "pose_matrix":
        return [*rr.Transform3D.columns(translation=np.stack(field("translation")), mat3x3=np.stack(field("mat3x3"))),
                *axes]
    if kind == "points":
        lengths = [len(p) for p in field("positions")]
        colors = None if any(row["colors"] is None for row in rows) else np.concatenate(field("colors"))
        return rr.Points3D.columns(positions=np.concatenate(field("positions")), colors=colors,
                                   radii=np.concatenate(field("radii"))).partition(lengths)
    raise ValueError(f"unknown kind {kind!r}")


def merge_parts(parts: list[Path], out: str | Path, application_id: str, recording_id: str,
                blueprint: rrb.Blueprint | None = None) -> Path:
    """Write one ``.rrd`` holding every part's data (written under a temporary name, renamed)."""
    from rerun.chunk import RrdReader

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    stream = rr.RecordingStream(application_id, recording_id=recording_id)
    stream.save(tmp, default_blueprint=blueprint)
    for part in parts:
        stream.send_chunks(RrdReader(part).store().stream())
    stream.flush()
    stream.disconnect()
    os.replace(tmp, out)
    return out
