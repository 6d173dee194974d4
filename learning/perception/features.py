"""The inputs of TR-LfD's window classifiers: dense optical flow of the camera, a mel spectrogram of the microphone.

Both are computed from one window at a time (the frames and the sound a
:class:`~learning.perception.window.PerceptionWindow` holds), the same way offline and live, so
that what a classifier learned from a dataset is what it sees in the loop:

- **video**: each frame is cropped to its centre square (the head camera looks at the
  participant's face), converted to grayscale and resized to ``size x size``; dense optical flow
  (opencv's Farneback) between consecutive frames gives ``frames - 1`` two-channel flow images.
- **audio**: spectral subtraction against the window's own noise floor (the lowest decile of
  each frequency's power over the window: the room's hum is there whatever speaks), then a
  ``mel_bins``-band mel spectrogram (log power), cut into ``columns_per_frame`` columns for each
  video frame, as TR-LfD's audio CNN read it.

The mel filterbank is written here (about fifteen lines) rather than taken from librosa or
torchaudio: neither is a dependency, and scipy's STFT does the rest.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class FeatureSpec:
    """The geometry of the classifiers' inputs (saved with the model)."""

    size: int = 64  # flow images are size x size (TR-LfD: 64x64 grayscale)
    mel_bins: int = 128  # TR-LfD: 128-bin mel spectrogram
    columns_per_frame: int = 8  # spectrogram columns per video frame (slices of 128 x 8)
    n_fft: int = 512
    fps: float = 15.0
    sample_rate: int = 16_000


def gray_square(frame: np.ndarray, size: int) -> np.ndarray:
    """The centre square of an RGB frame, in grayscale, resized to ``size x size`` (uint8)."""
    import cv2

    height, width = frame.shape[:2]
    side = min(height, width)
    top, left = (height - side) // 2, (width - side) // 2
    square = frame[top:top + side, left:left + side]
    gray = cv2.cvtColor(np.ascontiguousarray(square), cv2.COLOR_RGB2GRAY)
    return cv2.resize(gray, (size, size), interpolation=cv2.INTER_AREA)


def _pair_flow(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 2, 9, 3, 5, 1.1, 0)


class FlowCache:
    """The flows of the last ``pairs`` frame pairs, keyed by the two grayscale images' bytes.

    Live windows overlap (20 frames, a stride of 7: each pair is in about three windows), and
    Farneback's flow depends on the two images only, so a pair seen before gives the same flow
    without computing it again: the answer is the same, byte for byte, with or without the cache."""

    def __init__(self, pairs: int = 64):
        self.pairs = pairs
        self._flows: dict[tuple[bytes, bytes], np.ndarray] = {}
        self.hits = self.misses = 0

    def flow(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        key = (hashlib.blake2b(a.tobytes(), digest_size=16).digest(),
               hashlib.blake2b(b.tobytes(), digest_size=16).digest())
        found = self._flows.pop(key, None)
        if found is None:
            self.misses += 1
            found = _pair_flow(a, b)
        else:
            self.hits += 1
        self._flows[key] = found  # the newest last: the oldest goes first
        while len(self._flows) > self.pairs:
            del self._flows[next(iter(self._flows))]
        return found


def window_flow(frames: np.ndarray, size: int, cache: FlowCache | None = None) -> np.ndarray:
    """Dense optical flow between consecutive frames: ``(len(frames) - 1, 2, size, size)`` float32.

    ``cache`` (a :class:`FlowCache`) reuses the flows of pairs met in earlier windows."""
    grays = [gray_square(frame, size) for frame in frames]
    pair = cache.flow if cache is not None else _pair_flow
    flows = [pair(a, b) for a, b in zip(grays, grays[1:])]
    if not flows:
        return np.zeros((0, 2, size, size), np.float32)
    return np.stack(flows).transpose(0, 3, 1, 2).astype(np.float32)


@lru_cache(maxsize=8)
def mel_filterbank(sample_rate: int, n_fft: int, bins: int) -> np.ndarray:
    """Triangular filters evenly spaced on the mel scale, ``(bins, n_fft // 2 + 1)``."""
    def to_mel(hz):
        return 2595.0 * np.log10(1.0 + np.asarray(hz) / 700.0)

    def to_hz(mel):
        return 700.0 * (10.0 ** (np.asarray(mel) / 2595.0) - 1.0)

    frequencies = np.linspace(0.0, sample_rate / 2, n_fft // 2 + 1)
    edges = to_hz(np.linspace(to_mel(0.0), to_mel(sample_rate / 2), bins + 2))
    bank = np.zeros((bins, len(frequencies)))
    for k in range(bins):
        low, centre, high = edges[k], edges[k + 1], edges[k + 2]
        rising = (frequencies - low) / max(centre - low, 1e-9)
        falling = (high - frequencies) / max(high - centre, 1e-9)
        bank[k] = np.clip(np.minimum(rising, falling), 0.0, None)
    return bank


def window_spectrogram(audio: np.ndarray, frames: int, spec: FeatureSpec) -> np.ndarray:
    """The window's log-mel spectrogram after spectral subtraction: ``(frames, mel_bins, columns_per_frame)``."""
    from scipy.signal import stft

    columns = frames * spec.columns_per_frame
    hop = max(1, int(round(spec.sample_rate / spec.fps / spec.columns_per_frame)))
    samples = np.zeros(columns * hop, np.float32)
    audio = np.asarray(audio, np.float32)[: len(samples)]
    samples[: len(audio)] = audio
    _, _, z = stft(samples, fs=spec.sample_rate, nperseg=spec.n_fft, noverlap=spec.n_fft - hop, boundary="even",
                   padded=True)
    power = np.abs(z[:, :columns]) ** 2
    if power.shape[1] < columns:
        power = np.pad(power, ((0, 0), (0, columns - power.shape[1])))
    noise = np.quantile(power, 0.1, axis=1, keepdims=True)
    clean = np.maximum(power - noise, 1e-10)
    mel = mel_filterbank(spec.sample_rate, spec.n_fft, spec.mel_bins) @ clean
    logmel = np.log10(mel + 1e-10).astype(np.float32)
    return logmel.reshape(spec.mel_bins, frames, spec.columns_per_frame).transpose(1, 0, 2)
