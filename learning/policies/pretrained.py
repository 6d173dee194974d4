"""The contract of a high-level policy: what the closed loop, evaluation and the recorders call.

A policy watches a stream of observation windows and picks the next robot action (a label of its
task) or nothing; the executor tells it when its action ended. Saved in a model folder whose
``config.json`` names its ``type``, it is loaded back with :func:`learning.policies.factory.make_policy`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from formats.errors import UserError
from learning.demonstrations import Dataset, Episode
from learning.observations import OBSERVATION_CLASSES
from learning.perception.labels import WindowSpec
from learning.perception.window import PerceptionWindow

ACTION_ENDS = ("observed", "reported")


@dataclass(frozen=True)
class ObservationWindow:
    """One window as a policy receives it: the observer's class of it (ROBOT, HUMAN or NULL) over
    ``[start_s, end_s]`` and, where the loop has it, the perception itself (frames and sound)."""

    start_s: float
    end_s: float
    observation: str
    perception: PerceptionWindow | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATION_CLASSES:
            raise ValueError(f"observation must be one of {', '.join(OBSERVATION_CLASSES)}, got {self.observation!r}")
        if not self.start_s <= self.end_s:
            raise ValueError(f"window start {self.start_s} is after its end {self.end_s}")


@dataclass(frozen=True)
class Decision:
    """An event the policy took: a robot action it starts, or a person's event it detected.

    ``posterior`` is the policy's confidence in it (the ITBN's posterior probability)."""

    time_s: float
    event: str
    kind: str  # "action" or "detection"
    posterior: float


@dataclass
class PolicySnapshot:
    """What a policy shows the recorders before it takes a window.

    ``candidates`` scores each robot action were it taken now (0: ruled out); ``scalars`` are
    named figures worth a plot (the ITBN-RM's ``wait_left_s``); ``text`` describes the state in
    markdown."""

    t: float
    candidates: dict[str, float]
    scalars: dict[str, float]
    text: str
    images: dict[str, np.ndarray] = field(default_factory=dict)  # named pictures (a visual policy's clip)


@dataclass(frozen=True)
class TrainingData:
    """What a policy learns from: the dataset, its training episodes, and how they were chosen
    (``info``: the split's groups and counts, saved with the model)."""

    dataset: Dataset
    train: tuple[Episode, ...]
    info: dict[str, Any]
    # The video feature model trained with the policy (learning.perception.modeling_itr.FeatureModel),
    # for the policies that declare ``needs_features``; None otherwise.
    features: Any = None


class PretrainedPolicy(ABC):
    """What every high-level policy has: its task, configuration, training record, state and files.

    A policy takes its inputs through one of two protocols, named by :attr:`inputs`: a
    :class:`Policy` takes observation windows (``step``) and the executor's reports
    (``action_finished``); a :class:`VisualPolicy` takes camera frames only (``see``) and is asked
    for an action while the robot is idle (``decide``).
    """

    type: ClassVar[str]  # the ``type`` field of config.json that selects this class
    inputs: ClassVar[str]  # "windows" (a Policy) or "frames" (a VisualPolicy)
    # What its windows' perception must carry beyond the head camera and the microphone, where the
    # task's session can film it: "depth" (the depth camera), "head_box" (the head in each frame).
    perception_streams: ClassVar[tuple[str, ...]] = ()
    # Whether it chooses from the video features (learning.perception.modeling_itr), which are then
    # trained with it from the dataset's video (train_model(..., features=True)).
    needs_features: ClassVar[bool] = False

    def __init__(self, action_end: str = "observed"):
        if action_end not in ACTION_ENDS:
            raise ValueError(f"action_end must be one of {', '.join(ACTION_ENDS)}, got {action_end!r}")
        self.action_end = action_end
        self.decisions: list[Decision] = []

    # -- what it was trained for ---------------------------------------------------------------
    @property
    @abstractmethod
    def task(self) -> str:
        """The task it was trained on (the dataset's ``task``)."""

    config: Any  # its configuration (configuration_*.py): every one carries ``windows`` and ``fps``

    @property
    def required_frame_size(self) -> tuple[int, int] | None:
        """(width, height) the camera must film at for this policy, or None when any size will do."""
        return None

    @property
    def windows(self) -> WindowSpec:
        """How its observation windows are cut from the camera stream (its configuration's)."""
        return self.config.windows

    @property
    def fps(self) -> float:
        """The frame rate of the demonstrations it learned from (its configuration's)."""
        return self.config.fps

    @property
    @abstractmethod
    def training(self) -> dict[str, Any]:
        """How it was trained: the dataset, the split's groups (``test_groups``), the counts."""

    @abstractmethod
    def demonstrated_repeats(self, label: str) -> int:
        """The most times the demonstrations performed ``label`` in one episode."""

    # -- running ---------------------------------------------------------------------------------
    @abstractmethod
    def reset(self) -> None:
        """Start a new episode."""

    @property
    @abstractmethod
    def finished(self) -> bool:
        """Whether the policy considers the episode over."""

    @abstractmethod
    def snapshot(self, t: float) -> PolicySnapshot:
        """Its state before it takes a window ending at ``t``, for the recorders."""

    # -- on disk ---------------------------------------------------------------------------------
    @classmethod
    @abstractmethod
    def from_pretrained(cls, model_dir: Path, **kwargs: Any) -> "Policy":
        """Load the policy saved in ``model_dir``; ``kwargs`` are run-time options (``action_end``)."""

    @classmethod
    def check(cls, model_dir: Path) -> list[str]:
        """Every problem of the model saved in ``model_dir`` (empty when it loads and is valid);
        a policy with a schema of its own lists all of them, not only the first."""
        try:
            cls.from_pretrained(Path(model_dir))
        except UserError as error:
            return [str(error)]
        return []

    @classmethod
    @abstractmethod
    def train(cls, data: TrainingData, out_dir: Path, config: Any | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        """Learn the policy from ``data.train`` and save it in ``out_dir`` (with ``config.json``)."""

    @classmethod
    @abstractmethod
    def default_config(cls) -> Any:
        """The policy's configuration with the paper's defaults."""

    @classmethod
    @abstractmethod
    def load_config(cls, path: Path) -> Any:
        """A configuration file of this policy (the fields of its dataclass)."""


class Policy(PretrainedPolicy):
    """A high-level policy over observation windows (see the module docstring).

    ``action_end`` says how the policy learns that its own action ended: ``"observed"`` (from
    its windows) or ``"reported"`` (the executor calls :meth:`action_finished`; a policy that
    observes its ends ignores those calls).
    """

    inputs: ClassVar[str] = "windows"

    @abstractmethod
    def step(self, window: ObservationWindow) -> str | None:
        """Take one observation window; returns the robot action to start now, or None."""

    @abstractmethod
    def action_finished(self, end_s: float) -> None:
        """The executor reports that the robot's last action ended at ``end_s``."""


@dataclass(frozen=True, slots=True)
class CameraFrames:
    """All a :class:`VisualPolicy` is ever given: camera frames and the times they were filmed.

    ``frames[i]`` (uint8 ``(H, W, 3)``) was filmed at ``times[i]`` seconds; lost frames are simply
    absent (``len(times)`` may be 0). There is no other field, and the class has slots: no task
    state, observer class or executor report can ride along.
    """

    times: np.ndarray  # (n,) seconds
    frames: np.ndarray  # (n, H, W, 3) uint8

    def __post_init__(self) -> None:
        if self.frames.ndim != 4 or self.frames.shape[-1] != 3 or len(self.frames) != len(self.times):
            raise ValueError(f"CameraFrames: frames must be (n, H, W, 3) with one time each, got "
                             f"{self.frames.shape} and {len(self.times)} times")


class VisualPolicy(PretrainedPolicy):
    """A policy whose only input is the camera (the MSS paper's robot watching the table).

    The loop hands it every frame it filmed (less those lost) through :meth:`see`, and asks
    :meth:`decide` for the next action only while the robot is idle. It has no window or
    executor-report input, and :meth:`see` accepts nothing but :class:`CameraFrames`. So what it
    knows of what has been done, it saw, and the times it was asked.
    """

    inputs: ClassVar[str] = "frames"

    @property
    @abstractmethod
    def frame_size(self) -> tuple[int, int]:
        """(width, height) of the frames it learned from: the camera size its rollouts default to."""

    def see(self, frames: CameraFrames) -> None:
        """Take the frames filmed since the last call."""
        if type(frames) is not CameraFrames:
            raise TypeError(f"a visual policy sees CameraFrames only, not {type(frames).__name__}")
        self._see(frames)

    def decide(self, t: float) -> str | None:
        """The robot is idle at ``t``: the action to start now, or None (none can be chosen yet)."""
        if not isinstance(t, float):
            raise TypeError(f"decide takes the time only (a float), not {type(t).__name__}")
        return self._decide(t)

    @abstractmethod
    def _see(self, frames: CameraFrames) -> None:
        """Keep what the policy needs of ``frames``."""

    @abstractmethod
    def _decide(self, t: float) -> str | None:
        """Choose from what was seen."""
