"""Hyper-parameters of the tea's feature-constrained max-entropy policy (the MSS paper, section III-B).

The features (the backbone, the ITR graphs and their rankings) are the ``features/`` folder that
``tlfd train tea --features`` writes (:class:`learning.perception.configuration_itr.ItrConfig`);
these fields say which of them the policy reads and how the loop feeds it.
"""

from __future__ import annotations

from dataclasses import dataclass

from learning.perception.labels import WindowSpec
from learning.configuration import ConfigFile


@dataclass
class FeaturePolicyConfig(ConfigFile):
    """What the max-entropy policy and the BC baseline share (their ``type`` differs)."""

    type: str = "maxent"
    # The top-N features of the ranking (the paper: 30 temporal features).
    top_features: int = 30
    ranking: str = "temporal"  # "temporal" (the R-GCN's erasure ranking) or "spatial"
    # ours: the loop hands the policy the camera's frames in chunks of 10 (1 s at 10 fps), each
    # frame once; an idle robot asks for a decision at the end of each chunk.
    window_frames: int = 10
    stride_frames: int = 10
    fps: float = 10.0
    # ours: how the policy judges whether the sub-task it chose got done. "seen": the completion
    # check learned from the demonstrations' frames (learning/policies/completion.py) gives it at
    # least completion_threshold; "timed" (the ablation, issue 33): its frames span at least
    # attempt_share of the shortest time the training demonstrations took for it; "none": always.
    attempt_check: str = "seen"
    completion_threshold: float = 0.5
    attempt_share: float = 0.9
    # Unused by the policy (its split is the features'); kept for the training command's split.
    test_fraction: float = 0.25
    split_seed: int = 0

    def __post_init__(self) -> None:
        checks = [
            (self.type == self.expected_type(), f"type must be {self.expected_type()!r}, got {self.type!r}"),
            (self.top_features > 0, "top_features must be > 0"),
            (self.ranking in ("temporal", "spatial"), f"ranking must be 'temporal' or 'spatial', got {self.ranking!r}"),
            (self.window_frames > 0 and self.stride_frames == self.window_frames,
             "window_frames must be > 0 and stride_frames equal to it (each frame seen once)"),
            (self.fps > 0, "fps must be > 0"),
            (self.attempt_check in ("seen", "timed", "none"),
             f"attempt_check must be 'seen', 'timed' or 'none', got {self.attempt_check!r}"),
            (0.0 < self.completion_threshold < 1.0, "completion_threshold must be in (0, 1)"),
            (0.0 <= self.attempt_share <= 1.0, "attempt_share must be in [0, 1]"),
            (0.0 < self.test_fraction < 1.0, "test_fraction must be in (0, 1)"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"{type(self).__name__}: {message}")

    @classmethod
    def expected_type(cls) -> str:
        return "maxent"

    @property
    def windows(self) -> WindowSpec:
        return WindowSpec(self.window_frames, self.stride_frames, max(1, self.window_frames // 2))


@dataclass
class MaxEntConfig(FeaturePolicyConfig):
    """The max-entropy policy: the lambdas' L2 weight is the features' (``policies.json``, 1e-2)."""

    type: str = "maxent"
