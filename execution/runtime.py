"""The closed loop every task shares: simulate, perceive in windows, decide, execute.

A *session* (one per task, in :mod:`execution.tasks`) steps its simulated world and films it at the
task's perception rate; every ``stride_frames`` frames it hands out a
:class:`~learning.perception.window.PerceptionWindow` of the last ``window_frames`` frames (and the
sound over them), and separately the simulator's :class:`~execution.observers.GroundTruth` so far.
:func:`run_closed_loop` passes each window to the observer (the truth only to a ground-truth
observer), the observation to the policy, and the action the policy picks to the session's
executor, which starts it at once while the loop goes on observing. The executor reports when its
action ended: a robot knows when its own motion stopped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from learning.perception.window import PerceptionWindow
from learning.policies.pretrained import Decision, ObservationWindow, Policy, PolicySnapshot
from execution.observers import AnyObserver, GroundTruth, ObserverOptions, build_observer, observe
from execution.observers.oracle import OracleObserver


class Session(Protocol):
    """A simulated episode the loop drives, filmed at ``fps`` frames a second; each frame goes to
    every ``frame_sinks(t, frame)`` (frame None when not rendering)."""

    fps: float
    frame_sinks: list[Callable[[float, np.ndarray | None], None]]
    last_frame: np.ndarray | None
    labelled_human_kinds: frozenset[str]  # the person's events the task's demonstrations label

    @property
    def done(self) -> bool:
        """The episode is over: it ended (and its tail was filmed), failed or ran out of time."""

    @property
    def ended_at(self) -> float | None:
        """When the task's terminal action ended, once it has."""

    @property
    def timed_out(self) -> bool:
        """The time limit passed before the terminal action ended."""

    @property
    def robot_busy(self) -> bool:
        """A robot action is running."""

    def next_window(self) -> PerceptionWindow:
        """Simulate and film up to the end of the next perception window."""

    def truth(self) -> GroundTruth:
        """The simulator's ground truth up to now (for ground-truth observers and the loop's yardstick)."""

    def pop_ended_actions(self) -> list[float]:
        """End times of the robot's actions that ended since the last call."""

    def start_action(self, label: str) -> None:
        """Start the robot action ``label`` now."""

    def outcome(self) -> str:
        """Why the episode failed the task; empty when it succeeded."""

    def close(self) -> None:
        """Free the renderer."""


class FrameWindows:
    """Frames as they are filmed, grouped into windows of ``window_frames`` every ``stride_frames``.

    Window ``j`` holds frames ``j * stride .. j * stride + window_frames - 1`` and ends one frame
    period after its last frame, the windows of :func:`learning.evaluate.replay_session`.
    """

    def __init__(self, fps: float, window_frames: int, stride_frames: int):
        self.fps, self.window_frames, self.stride_frames = fps, window_frames, stride_frames
        self.count = 0
        self._frames: deque[np.ndarray] = deque(maxlen=window_frames)
        self._times: deque[float] = deque(maxlen=window_frames)

    def next_frame_time(self) -> float:
        return self.count / self.fps

    def window_ends_before_next_frame(self) -> bool:
        """Whether the frames so far close a window (its end is the next frame's time)."""
        k = self.count
        return k >= self.window_frames and (k - self.window_frames) % self.stride_frames == 0

    def add(self, frame: np.ndarray | None) -> None:
        self._frames.append(frame if frame is not None else np.zeros((0, 0, 3), np.uint8))
        self._times.append(self.next_frame_time())
        self.count += 1

    def window(self, audio: np.ndarray | None = None, audio_rate: int | None = None) -> PerceptionWindow:
        times = np.array(self._times)
        frames = np.stack(self._frames) if self._frames[0].size else np.zeros((0, 0, 0, 3), np.uint8)
        return PerceptionWindow(float(times[0]), self.next_frame_time(), times, frames, audio, audio_rate)


class EpisodeHook:
    """Watches an episode (a rerun recording, a video); every method may be left as it is.

    ``attach`` sees the session before the loop starts (to add frame sinks), ``window`` every window
    with the policy's state before it and the decisions taken on it, ``finish`` the session at the end.
    """

    wants_policy_state = False  # whether ``window`` needs the policy's snapshot (it costs queries)

    def attach(self, session: Session) -> None:
        pass

    def window(self, window: PerceptionWindow, observed: str, truth: str | None, before: PolicySnapshot | None,
               decisions: list[Decision]) -> None:
        pass

    def observer_scores(self, window: PerceptionWindow, scores: dict[str, float]) -> None:
        """The figures behind the observer's class of ``window`` (:meth:`Observer.scores`), when it has any."""

    def finish(self, session: Session) -> None:
        pass


@dataclass
class LoopTrace:
    """What the loop saw and did, window by window."""

    windows: int = 0
    windows_misread: int = 0
    decisions: list[dict[str, Any]] = field(default_factory=list)  # {"t", "action", "posterior"}


@dataclass(frozen=True)
class ObserverSpec:
    """Which observer a rollout uses, and its configuration (picklable, for worker processes)."""

    name: str = "oracle"
    confusion: dict[str, dict[str, float]] | None = None
    model: str | None = None  # a learned observer's model folder


def run_closed_loop(session: Session, policy: Policy, observer: AnyObserver,
                    hooks: Sequence[EpisodeHook] = ()) -> LoopTrace:
    """Drive ``session`` with ``policy`` until the session is done; the policy is reset first.

    Calls every hook's ``attach`` first and ``finish`` last. ``windows_misread`` counts the
    windows whose observed class differs from the oracle's (the yardstick of every observer)."""
    policy.reset()
    observer.reset()
    min_overlap_s = policy.windows.min_overlap_frames / session.fps
    yardstick = OracleObserver(min_overlap_s, session.labelled_human_kinds)
    trace = LoopTrace()
    for hook in hooks:
        hook.attach(session)
    snapshots = any(hook.wants_policy_state for hook in hooks)
    while not session.done:
        window = session.next_window()
        truth = session.truth()
        for end_s in session.pop_ended_actions():
            policy.action_finished(end_s)
        observed = observe(observer, window, truth)
        true_class = yardstick.observe(window, truth)
        trace.windows += 1
        trace.windows_misread += observed != true_class
        before = policy.snapshot(window.end_s) if snapshots else None
        taken = len(policy.decisions)
        action = policy.step(ObservationWindow(window.start_s, window.end_s, observed, window))
        scores = observer.scores() if hooks and hasattr(observer, "scores") else {}
        for hook in hooks:
            hook.window(window, observed, true_class, before, policy.decisions[taken:])
            if scores:
                hook.observer_scores(window, scores)
        if action is not None:
            posterior = policy.decisions[-1].posterior
            trace.decisions.append({"t": round(window.end_s, 6), "action": action, "posterior": round(posterior, 6)})
            session.start_action(action)
    for hook in hooks:
        hook.finish(session)
    return trace


def run_episode(session: Session, policy: Policy, observer: ObserverSpec, observer_rng: np.random.Generator,
                hooks: Sequence[EpisodeHook] = ()) -> tuple[LoopTrace, str]:
    """Run ``session`` to its end under ``policy`` with the named observer, then close it.

    Returns the loop's trace and :meth:`Session.outcome` (empty when the episode succeeded)."""
    try:
        options = ObserverOptions(
            min_overlap_s=policy.windows.min_overlap_frames / session.fps, rng=observer_rng,
            confusion=observer.confusion or {}, labelled_human_kinds=session.labelled_human_kinds,
            model=None if observer.model is None else Path(observer.model))
        trace = run_closed_loop(session, policy, build_observer(observer.name, options), hooks)
        failure = session.outcome()
    finally:
        session.close()
    return trace, failure


def episode_record(index: int, seed_seq: np.random.SeedSequence, failure: str, trace: LoopTrace, duration_s: float,
                   fields: dict[str, Any]) -> dict[str, Any]:
    """One ``per_episode`` entry of eval_info.json: LeRobot's keys, the task's ``fields``, the loop's counts."""
    success = not failure
    return {
        "episode_ix": index,
        "seed": int(seed_seq.generate_state(1)[0]),
        "success": success,
        "sum_reward": float(success),
        "max_reward": float(success),
        **fields,
        "decisions": trace.decisions,
        "windows": trace.windows,
        "windows_misread": trace.windows_misread,
        "duration_s": round(duration_s, 6),
    }
