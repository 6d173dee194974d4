"""Video files of rendered frames, through PyAV (H.264 in MP4)."""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from fractions import Fraction
from pathlib import Path
from typing import Iterable

import av
import numpy as np


_ENCODER: ThreadPoolExecutor | None = None
_MAX_QUEUED_FRAMES = 16  # a writer waits for the encoder beyond this many frames (bounded memory)


def _encoder_thread() -> ThreadPoolExecutor:
    """The process's one encoding thread, started by the first writer and shared by all of them.

    x264 runs there, so that a frame is encoded while the next one renders. (The bytes do not
    depend on which thread encodes: see :class:`VideoWriter` on MB-tree.)
    """
    global _ENCODER
    if _ENCODER is None:
        _ENCODER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="video-encoder")
        _ENCODER.submit(lambda: None).result()  # start the thread now
    return _ENCODER


class VideoWriter:
    """Writes RGB frames to an MP4 under a temporary name, renamed into place on close.

    An interrupted write leaves no file at ``path``; only a finished video appears there.
    """

    def __init__(self, path: str | Path, fps: int, width: int, height: int, crf: int = 18):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self._container = av.open(str(self._tmp), mode="w", format="mp4")
        self._time_base = Fraction(1, fps)
        self._stream = self._container.add_stream("libx264", rate=Fraction(fps))
        self._stream.time_base = self._time_base
        self._stream.width, self._stream.height = width, height
        # yuv444p keeps colours exact enough for perception; crf 18 is visually lossless.
        self._stream.pix_fmt = "yuv444p"
        # MB-tree off: x264's macroblock-tree rate control reads memory it never wrote, so with it
        # the same frames encode to different bytes depending on what the heap held before
        # (measured: an arena filled with 0xff before encoding changed the file and its decoded
        # frames; tests/sim/test_video.py). Without it the file depends on the frames alone.
        self._stream.options = {"crf": str(crf), "preset": "veryfast", "x264-params": "mbtree=0"}
        # One encoder thread: x264's frame threading makes the bytes depend on the thread count,
        # which defaults to the machine's cores; one thread gives the same file on any machine.
        self._stream.codec_context.thread_count = 1
        # Frames are encoded in order on the process's encoding thread (see _encoder_thread).
        self._encoder = _encoder_thread()
        self._pending: deque[Future] = deque()
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        packet_frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")  # a copy
        packet_frame.pts = self.frames
        packet_frame.time_base = self._time_base
        self._collect(block=len(self._pending) >= _MAX_QUEUED_FRAMES)
        self._pending.append(self._encoder.submit(self._encode, packet_frame))
        self.frames += 1

    def _encode(self, frame: av.VideoFrame | None) -> None:
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def _collect(self, block: bool) -> None:
        """Raise an encoding error as soon as it is known; with ``block``, wait for every frame."""
        while self._pending and (block or self._pending[0].done()):
            self._pending.popleft().result()

    def close(self) -> Path:
        self._pending.append(self._encoder.submit(self._encode, None))  # flush
        self._collect(block=True)
        self._container.close()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        for future in self._pending:
            future.cancel()
            if not future.cancelled():
                future.exception()  # wait for the one running; its error does not matter now
        self._pending.clear()
        self._container.close()
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, *rest) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: int, crf: int = 18) -> Path:
    """Encode ``frames`` (H, W, 3 uint8; at least one) as an MP4 at ``path``; ``crf`` 0 is lossless in YUV."""
    frames = iter(frames)
    first = next(frames)
    with VideoWriter(path, fps, first.shape[1], first.shape[0], crf=crf) as writer:
        writer.write(first)
        for frame in frames:
            writer.write(frame)
    return writer.path


def read_video(path: str | Path) -> np.ndarray:
    """All frames of a video as an ``(N, H, W, 3)`` uint8 array."""
    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])
