"""Checking an episode's media files against its ``meta.json``: the video's frames, the sound's
length, the depth array's shape, the states' shapes and values. PyAV is imported here only, when a
dataset is read."""

from __future__ import annotations

import wave
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from formats.errors import DatasetError
from formats.states import StateSchema, check_states


def check_media(folder: Path, header: dict[str, Any], meta: dict[str, Any], add: Callable[[str], None],
                decode: bool = False) -> None:
    """Report (through ``add``) every media file of ``folder`` that is missing, unreadable, or
    disagrees with ``meta.json``: the video's frame count, the audio's rate and length, the depth
    array's shape, the states' shapes against ``dataset.json``'s ``states`` (and that their values
    are finite). ``decode`` decodes every video frame instead of counting packets."""
    frames = meta.get("frames")
    if isinstance(meta.get("video"), str):
        _check_video(folder / meta["video"], frames, decode, add)
    audio = meta.get("audio")
    if isinstance(audio, dict) and isinstance(audio.get("file"), str):
        _check_audio(folder / audio["file"], audio.get("sample_rate"), meta.get("duration_s"), add)
    if isinstance(meta.get("depth"), str):
        _check_depth(folder / meta["depth"], frames, (header.get("height"), header.get("width")), add)
    if "states" in header:
        if not isinstance(meta.get("states"), str):
            add(f"{folder / 'meta.json'}: missing field 'states' (dataset.json declares per-frame states)")
            return
        try:
            schema = StateSchema.from_json(header["states"], "dataset.json")
        except DatasetError:
            return  # the header's own check reports it
        check_states(folder / meta["states"], schema, frames, add)


def _check_video(path: Path, frames: Any, decode: bool, add: Callable[[str], None]) -> None:
    import av

    if not path.is_file():
        add(f"{path}: missing (meta.json names it)")
        return
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            if decode:
                count = sum(1 for _ in container.decode(stream))
            else:
                count = sum(1 for packet in container.demux(stream) if packet.size)
    except (av.error.FFmpegError, IndexError, OSError) as error:
        add(f"{path}: not a readable video ({type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''})")
        return
    if isinstance(frames, int) and count != frames:
        add(f"{path}: holds {count} frames, meta.json says {frames} (truncated or from another episode?)")


def _check_audio(path: Path, rate: Any, duration_s: Any, add: Callable[[str], None]) -> None:
    if not path.is_file():
        add(f"{path}: missing (meta.json names it)")
        return
    try:
        with wave.open(str(path), "rb") as wav:
            # The samples actually there, not the header's count: a cut file keeps its header.
            actual_rate, width = wav.getframerate(), wav.getsampwidth() * wav.getnchannels()
            samples = len(wav.readframes(wav.getnframes())) // max(1, width)
    except (wave.Error, EOFError, OSError) as error:
        add(f"{path}: not a readable WAV file ({error})")
        return
    if isinstance(rate, int) and actual_rate != rate:
        add(f"{path}: sampled at {actual_rate} Hz, meta.json says {rate}")
    if isinstance(duration_s, (int, float)) and abs(samples / actual_rate - duration_s) > 0.05:
        add(f"{path}: lasts {samples / actual_rate:.3f} s, meta.json's duration_s is {duration_s}")


def _check_depth(path: Path, frames: Any, size: tuple[Any, Any], add: Callable[[str], None]) -> None:
    if not path.is_file():
        add(f"{path}: missing (meta.json names it)")
        return
    try:
        with zipfile.ZipFile(path) as archive, archive.open("depth_mm.npy") as member:
            major, _ = np.lib.format.read_magic(member)
            read_header = np.lib.format.read_array_header_1_0 if major == 1 else np.lib.format.read_array_header_2_0
            shape, _, dtype = read_header(member)  # the header only, not the frames
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as error:
        add(f"{path}: not a readable depth archive with depth_mm ({error})")
        return
    expected = (frames, *size)
    if tuple(shape) != expected or dtype != np.uint16:
        add(f"{path}: depth_mm is {dtype}{list(shape)}, expected uint16{list(expected)}")
