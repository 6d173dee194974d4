"""Video files of rendered frames, through PyAV (H.264 in MP4)."""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path
from typing import Iterable

import av
import numpy as np


class VideoWriter:
    """Writes RGB frames to an MP4 under a temporary name, renamed into place on close.

    An interrupted write leaves no file at ``path``; only a finished video appears there.
    """

    def __init__(self, path: str | Path, fps: int, width: int, height: int, crf: int = 18):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self._container = av.open(str(self._tmp), mode="w", format="mp4")
        self._stream = self._container.add_stream("libx264", rate=Fraction(fps))
        self._stream.width, self._stream.height = width, height
        # yuv444p keeps colours exact enough for perception; crf 18 is visually lossless.
        self._stream.pix_fmt = "yuv444p"
        self._stream.options = {"crf": str(crf), "preset": "veryfast"}
        # One encoder thread: x264's frame threading makes the bytes depend on the thread count,
        # which defaults to the machine's cores; one thread gives the same file on any machine.
        self._stream.codec_context.thread_count = 1
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        packet_frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
        for packet in self._stream.encode(packet_frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> Path:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        self._container.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, *rest) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: int) -> Path:
    frames = iter(frames)
    first = next(frames)
    with VideoWriter(path, fps, first.shape[1], first.shape[0]) as writer:
        writer.write(first)
        for frame in frames:
            writer.write(frame)
    return writer.path


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video as an ``(N, H, W, 3)`` uint8 array."""
    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])
