"""Hyper-parameters of the reactive policy: the ablation of TR-LfD's temporal reasoning.

TR-LfD argues that reasoning over intervals (how long a response lasts, what it must follow,
how long to wait) absorbs perception's errors. The reactive policy keeps everything else (the
same windows, the same observer) and drops that reasoning: it acts on the first window its
observer calls HUMAN and otherwise waits a fixed time after its own action, the way TR-LfD's own
code hard-codes its waits. Its table of what to do next is learned from the demonstrations.
"""

from __future__ import annotations

from dataclasses import dataclass

from learning.configuration import ConfigFile
from learning.perception.labels import WindowSpec



@dataclass
class ReactiveConfig(ConfigFile):
    """Every hyper-parameter of the reactive policy."""

    type: str = "reactive"
    # The same windows as the ITBN-RM's (TR-LfD code: 20 frames every 7); fps comes from the data.
    window_frames: int = 20
    stride_frames: int = 7
    fps: float = 15.0
    window_min_overlap_frames: int = 5
    # The fixed wait after the robot's action before it acts without a response (TR-LfD code:
    # 70 frames after a robot action at 15 fps).
    wait_after_action_s: float = 70 / 15
    # The same held-out participants as the ITBN-RM's, so that both are evaluated on the same ones.
    test_fraction: float = 0.25
    split_seed: int = 0

    def __post_init__(self) -> None:
        checks = [
            (self.type == "reactive", f"type must be 'reactive', got {self.type!r}"),
            (self.window_frames > 0 and self.stride_frames > 0, "window_frames and stride_frames must be > 0"),
            (self.fps > 0, "fps must be > 0"),
            (0 < self.window_min_overlap_frames <= self.window_frames,
             "window_min_overlap_frames must be in 1..window_frames"),
            (self.wait_after_action_s >= 0, "wait_after_action_s must be >= 0"),
            (0.0 < self.test_fraction < 1.0, "test_fraction must be in (0, 1)"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"ReactiveConfig: {message}")

    @property
    def windows(self) -> WindowSpec:
        return WindowSpec(self.window_frames, self.stride_frames, self.window_min_overlap_frames)
