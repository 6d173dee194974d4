"""Depth videos written frame by frame: ``depth.npz`` without holding the episode in memory.

:class:`DepthWriter` appends each uint16 frame to a raw file beside ``path`` as it comes; on
:meth:`~DepthWriter.close` it writes a standard ``.npz`` (a zip holding ``depth_mm.npy``,
deflate-compressed, as :func:`numpy.savez_compressed` writes it) by streaming that raw file into
the zip member after the ``.npy`` header, then removes it. ``np.load(path)["depth_mm"]`` is the
``(N, height, width)`` uint16 array that ``np.stack`` of the frames would be; memory stays at
one frame plus one copy chunk whatever the number of frames.

Like :class:`sim.video.VideoWriter`, the file appears at ``path`` only once complete; a writer
left by an exception (or :meth:`~DepthWriter.abort`) leaves no file behind.
"""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["DepthWriter"]

DTYPE = np.dtype(np.uint16)
_CHUNK = 1 << 18  # bytes copied from the raw file into the zip member at a time


class DepthWriter:
    """Writes ``(height, width)`` uint16 depth frames (millimetres) to ``path`` as one ``.npz``."""

    def __init__(self, path: str | Path, width: int, height: int, key: str = "depth_mm"):
        if width < 1 or height < 1:
            raise ValueError(f"depth frames must be at least 1x1, got {width}x{height}")
        self.path = Path(path)
        self.width, self.height, self.key = int(width), int(height), key
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._raw_path = self.path.with_name(f".{self.path.name}.raw.tmp")
        self._zip_path = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self._raw = open(self._raw_path, "wb")
        self._closed = False

    def write(self, frame: np.ndarray) -> None:
        """Append one frame; it must be uint16 of shape ``(height, width)``."""
        if self._closed:
            raise ValueError(f"{self.path}: write to a closed DepthWriter")
        frame = np.asarray(frame)
        if frame.dtype != DTYPE:
            raise TypeError(f"depth frames must be uint16 (millimetres), got {frame.dtype}")
        if frame.shape != (self.height, self.width):
            raise ValueError(f"depth frame of shape {frame.shape}, expected {(self.height, self.width)}")
        self._raw.write(np.ascontiguousarray(frame).data)
        self.frames += 1

    def close(self) -> Path:
        """Write ``path`` from the frames written so far (possibly none) and return it."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            self._raw.close()
            header = {"descr": np.lib.format.dtype_to_descr(DTYPE), "fortran_order": False,
                      "shape": (self.frames, self.height, self.width)}
            # As numpy.savez_compressed writes it: a deflated zip member, zip64 so that any size fits.
            with zipfile.ZipFile(self._zip_path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as archive:
                with archive.open(f"{self.key}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array_header_1_0(member, header)
                    with open(self._raw_path, "rb") as raw:
                        shutil.copyfileobj(raw, member, _CHUNK)
            os.replace(self._zip_path, self.path)
        except BaseException:
            self._remove(self._zip_path)
            raise
        finally:
            self._remove(self._raw_path)
        return self.path

    def abort(self) -> None:
        """Discard the frames: no file is written and the temporary file is removed."""
        if self._closed:
            return
        self._closed = True
        self._raw.close()
        self._remove(self._raw_path)

    @staticmethod
    def _remove(path: Path) -> None:
        try:
            path.unlink()
        except FileNotFoundError:
            pass

    def __enter__(self) -> "DepthWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
