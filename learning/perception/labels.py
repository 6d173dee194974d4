"""The window classes ROBOT, HUMAN and NULL, and the rule that labels a window from segments.

A window shows the actor of the segment overlapping it most, by at least ``min_overlap_s``
(ties go to HUMAN), else NULL. Offline, the segments are a dataset's labels, so HUMAN means a
labelled human event (in the greeting, a valid response: gesture or speech; gaze alone,
fidgeting and blinking are not labelled and give NULL); live, the oracle observer applies the
same rule to the simulator's events that the demonstrations would have labelled.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from learning.observations import ACTOR_CLASS, HUMAN, NULL


@dataclass(frozen=True)
class WindowSpec:
    """How perception cuts a stream into windows: ``window_frames`` frames every ``stride_frames``,
    and the overlap (in frames) that makes a window show a segment."""

    window_frames: int
    stride_frames: int
    min_overlap_frames: int

    def __post_init__(self) -> None:
        if self.window_frames < 1 or self.stride_frames < 1:
            raise ValueError("window_frames and stride_frames must be >= 1")
        if not 0 < self.min_overlap_frames <= self.window_frames:
            raise ValueError("min_overlap_frames must be in 1..window_frames")


def window_class(segments: Sequence[tuple[str, float, float]], start_s: float, end_s: float,
                 min_overlap_s: float) -> str:
    """The class a window ``[start_s, end_s)`` shows, given ``(actor, start_s, end_s)`` segments."""
    best, best_overlap = NULL, 0.0
    for actor, seg_start, seg_end in segments:
        overlap = min(seg_end, end_s) - max(seg_start, start_s)
        if overlap + 1e-9 < min_overlap_s:
            continue
        cls = ACTOR_CLASS[actor]
        if overlap > best_overlap + 1e-9 or (abs(overlap - best_overlap) <= 1e-9 and cls == HUMAN):
            best, best_overlap = cls, overlap
    return best
