"""The input of every observer: what a robot's camera and microphone recorded, and when.

There is no field for the simulator's ground truth: a learned observer cannot read it. (The
oracle observer gets the truth through an argument of its own; see ``execution.observers``.)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PerceptionWindow:
    """The recent perception: ``frames[i]`` was filmed at ``frame_times[i]``; the window spans
    ``[start_s, end_s)``, one frame period past its last frame."""

    start_s: float
    end_s: float
    frame_times: np.ndarray  # (N,) seconds
    frames: np.ndarray  # (N, H, W, 3) uint8, or (0, 0, 0, 3) when the loop does not render
    audio: np.ndarray | None = None  # mono float32 samples over [start_s, end_s) (the greeting's microphone)
    audio_rate: int | None = None


@dataclass(frozen=True)
class DepthPerceptionWindow(PerceptionWindow):
    """A perception window that also holds the depth camera's frames and the head's box in each
    head-camera frame (what a policy with ``perception_streams`` asks the loop for)."""

    depth: np.ndarray | None = field(default=None, repr=False)  # (N, H, W) uint16 millimetres
    head_boxes: tuple | None = None  # (left, top, right, bottom) or None per frame
