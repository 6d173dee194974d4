"""Hyper-parameters of the ITBN temporal reasoning model and its policy (ITBN-RM, Algorithm 1).

Defaults follow TR-LfD (Carpio, Clark-Turner, Begum, "Learning sequential human-robot interaction
tasks from demonstrations: the role of temporal reasoning", RO-MAN 2019) and its code
(AssistiveRoboticsUNH/TR-LfD) where they say; the others are marked as ours.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from learning.perception.confusion import paper_like_confusion, validate_confusion
from learning.configuration import ConfigFile
from learning.observations import OBSERVATION_CLASSES
from learning.perception.labels import WindowSpec

__all__ = ["ItbnConfig", "OBSERVATION_CLASSES", "paper_like_confusion", "validate_confusion"]




@dataclass
class ItbnConfig(ConfigFile):
    """Every hyper-parameter of learning the ITBN and of running its policy."""

    # The policy type this configuration belongs to (learning.policies.factory).
    type: str = "itbn"
    # Tolerance (s) for equal endpoints in Allen relations. Ours: the paper compares exact signs
    # (eq. 1); 0.1 s is about 1.5 frames at 15 fps, so frame-rounded labels keep their meaning.
    eps: float = 0.1
    # Observation windows of 20 frames every 7 (TR-LfD code: AUD_FRAME_SIZE = 20, AUD_STRIDE = 7).
    # fps is the demonstrations' frame rate: training sets it from the dataset (the NAO camera
    # ran at 15 fps; the tea camera at 10).
    window_frames: int = 20
    stride_frames: int = 7
    fps: float = 15.0
    # A window shows a segment's actor when they overlap by at least this many frames (ours).
    window_min_overlap_frames: int = 5
    # Consecutive HUMAN windows that make a human event (TR-LfD code: the second HUMAN window
    # confirms a response, `__response_frame_count`).
    human_detection_windows: int = 2
    # The wait after an event is this quantile of the demonstrators' gaps between that event and
    # the robot's next action (ours; TR-LfD hard-codes 70 frames after robot actions, 30 after a
    # response). A high quantile waits as long as the demonstrators did in nearly every session.
    wait_quantile: float = 0.9
    # An observed relation is read as the nearest relation the demonstrations show when it is at
    # most this many steps away in the conceptual neighbourhood graph (ours; windows blur
    # endpoints by up to a stride, which moves b to m or o).
    relation_tolerance_steps: int = 2
    # The policy takes an event when its posterior reaches this (TR-LfD: MAP prediction, i.e. 0.5).
    decision_threshold: float = 0.5
    # Null sessions (no event occurs) added to the structure search: "always" (TR-LfD's code pads
    # the data with as many all-absent rows as sessions), "never", or "auto" (ours): only when every
    # event occurs in every demonstration (tea), where without them BIC sees constant columns and
    # learns no edge; where the demonstrations show absences (the greeting), those are the contrast.
    null_sessions: str = "auto"
    # Parameter estimation: "mle" (TR-LfD) or "bdeu" (a BDeu prior, for small data).
    estimator: str = "mle"
    bdeu_equivalent_sample_size: float = 5.0
    # Participants held out for evaluation (ours; the paper held out part of its 108 sessions).
    test_fraction: float = 0.25
    split_seed: int = 0
    # The perception model of the observation nodes: P(observed | true window class).
    observation_confusion: dict[str, dict[str, float]] = field(default_factory=paper_like_confusion)

    def __post_init__(self) -> None:
        checks = [
            (self.type == "itbn", f"type must be 'itbn', got {self.type!r}"),
            (self.eps >= 0, "eps must be >= 0"),
            (self.window_frames > 0 and self.stride_frames > 0, "window_frames and stride_frames must be > 0"),
            (self.fps > 0, "fps must be > 0"),
            (0 < self.window_min_overlap_frames <= self.window_frames,
             "window_min_overlap_frames must be in 1..window_frames"),
            (self.human_detection_windows >= 1, "human_detection_windows must be >= 1"),
            (0.0 <= self.wait_quantile <= 1.0, "wait_quantile must be in [0, 1]"),
            (self.relation_tolerance_steps >= 0, "relation_tolerance_steps must be >= 0"),
            (0.0 < self.decision_threshold <= 1.0, "decision_threshold must be in (0, 1]"),
            (self.estimator in ("mle", "bdeu"), f"estimator must be 'mle' or 'bdeu', got {self.estimator!r}"),
            (self.null_sessions in ("auto", "always", "never"),
             f"null_sessions must be 'auto', 'always' or 'never', got {self.null_sessions!r}"),
            (self.bdeu_equivalent_sample_size > 0, "bdeu_equivalent_sample_size must be > 0"),
            (0.0 < self.test_fraction < 1.0, "test_fraction must be in (0, 1)"),
        ]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"ItbnConfig: {message}")
        validate_confusion(self.observation_confusion, "ItbnConfig.observation_confusion")

    @property
    def window_s(self) -> float:
        return self.window_frames / self.fps

    @property
    def windows(self) -> WindowSpec:
        return WindowSpec(self.window_frames, self.stride_frames, self.window_min_overlap_frames)
