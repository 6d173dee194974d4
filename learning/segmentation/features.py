"""Per-frame features of an episode for segmentation: each video decoded once, with the perception
readers (:func:`learning.perception.modeling_srl.read_episode_media` where there is sound,
:func:`learning.perception.modeling_itr.read_frames` where there is none).

Cheap by design (no network): the frame on a ``grid`` x ``grid`` colour grid (area-averaged), the
absolute grey-level change from the previous frame on the same grid, and, with sound, the log RMS
energy of the sound under each frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learning.demonstrations import Episode

GRID = 16  # cells a side: 16 x 16 x 3 colours, 16 x 16 motion cells


@dataclass(frozen=True)
class FrameFeatures:
    """One episode's features, a row a frame."""

    appearance: np.ndarray  # (N, GRID * GRID * 3) in [0, 1]
    motion: np.ndarray  # (N, GRID * GRID): |grey(t) - grey(t - 1)| in [0, 1]; 0 at the first frame
    sound: np.ndarray | None  # (N,) log RMS energy of the sound under frame t; None without sound

    @property
    def frames(self) -> int:
        return len(self.appearance)

    def motion_energy(self) -> np.ndarray:
        """The mean motion of each frame."""
        return self.motion.mean(axis=1)


def episode_features(episode: Episode, fps: float, grid: int = GRID) -> FrameFeatures:
    """The features of ``episode``'s video (and sound, where it has some), its frames decoded once."""
    import cv2

    if isinstance(episode.meta.get("audio"), dict):
        from learning.perception.modeling_srl import read_episode_media

        frames, sound, rate = read_episode_media(episode)
        frames = np.stack([cv2.resize(f, (grid, grid), interpolation=cv2.INTER_AREA) for f in frames])
        energy = sound_energy(sound, rate, fps, len(frames))
    else:
        from learning.perception.modeling_itr import read_frames

        frames, energy = read_frames(episode, grid), None
    colour = frames.astype(np.float32) / 255.0
    grey = colour.mean(axis=3)
    motion = np.zeros_like(grey)
    motion[1:] = np.abs(np.diff(grey, axis=0))
    return FrameFeatures(colour.reshape(len(colour), -1), motion.reshape(len(motion), -1), energy)


def sound_energy(sound: np.ndarray, rate: int, fps: float, frames: int) -> np.ndarray:
    """The log RMS energy of the sound in ``[k / fps, (k + 1) / fps)`` for each frame ``k``."""
    energy = np.empty(frames, dtype=np.float32)
    for k in range(frames):
        part = sound[int(round(k / fps * rate)):int(round((k + 1) / fps * rate))]
        energy[k] = np.log(np.sqrt(np.mean(part.astype(np.float64) ** 2)) + 1e-4) if part.size else np.log(1e-4)
    return energy


def smooth(values: np.ndarray, width: int) -> np.ndarray:
    """A centred moving average over ``width`` frames along the first axis (edges: the nearest frame)."""
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(np.asarray(values, dtype=np.float64), size=max(1, width), axis=0, mode="nearest")
