"""The closed loop every task shares: simulate, perceive in windows, decide, execute.

A *session* (one per task, in :mod:`execution.tasks`) steps its simulated world and films it at the
task's perception rate; every ``stride_frames`` frames it hands out a
:class:`~learning.perception.window.PerceptionWindow` of the last ``window_frames`` frames (and the
sound over them), and separately the simulator's :class:`~execution.observers.GroundTruth` so far.
:func:`run_closed_loop` passes each window to the observer (the truth only to a ground-truth
observer), the observation to the policy, and the action the policy picks to the session's
executor, which starts it at once while the loop goes on observing. The executor reports when its
action ended: a robot knows when its own motion stopped.

A :class:`~learning.policies.pretrained.VisualPolicy` (the tea's feature policies) is its own
perception: the loop hands it each window's frames as
:class:`~learning.policies.pretrained.CameraFrames` and nothing else (no observer class, no
executor report), and asks it for an action only while the robot is idle: the times of those
questions tell it when its own motion stopped, never whether the sub-task worked.

``frame_drop`` (:class:`FrameDrop`) loses each filmed frame with a probability before perception
sees it: a visual policy never gets a lost frame; a window observer, whose classifiers take windows
of a fixed length, gets the last frame that arrived in its place (a video pipeline's frame hold).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from learning.perception.window import PerceptionWindow
from learning.policies.pretrained import (CameraFrames, Decision, ObservationWindow, PolicySnapshot, PretrainedPolicy,
                                          VisualPolicy)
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
    frames_filmed: int | None = None  # with frame drop: frames filmed and lost
    frames_lost: int | None = None
    decisions: list[dict[str, Any]] = field(default_factory=list)  # {"t", "action", "posterior"}


@dataclass(frozen=True)
class ObserverSpec:
    """Which observer a rollout uses, and its configuration (picklable, for worker processes)."""

    name: str = "oracle"
    confusion: dict[str, dict[str, float]] | None = None
    model: str | None = None  # a learned observer's model folder
    frame_drop: float = 0.0  # the probability that a filmed frame is lost before perception sees it


class FrameDrop:
    """Loses each filmed frame with probability ``p`` (one draw per frame, in filming order, however
    many windows hold it); see the module docstring for what perception gets instead."""

    def __init__(self, p: float, rng: np.random.Generator):
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"frame drop must be in [0, 1], got {p}")
        self.p, self.rng = p, rng
        self._kept: dict[float, bool] = {}
        self._arrived: dict[float, dict[str, Any]] = {}  # recent frames that arrived, by time
        self.filmed = self.lost = 0

    def kept(self, times: np.ndarray) -> np.ndarray:
        mask = np.empty(len(times), dtype=bool)
        for i, t in enumerate(np.round(np.asarray(times, dtype=np.float64), 6)):
            if t not in self._kept:
                self._kept[t] = bool(self.rng.random() >= self.p)
                self.filmed += 1
                self.lost += not self._kept[t]
            mask[i] = self._kept[t]
        return mask

    def frames(self, window: PerceptionWindow) -> CameraFrames:
        """The frames of ``window`` that arrived (a visual policy's input)."""
        mask = self.kept(window.frame_times)
        return CameraFrames(np.asarray(window.frame_times)[mask], window.frames[mask])

    def held(self, window: PerceptionWindow) -> PerceptionWindow:
        """``window`` with each lost frame (and its depth, head box) replaced by the last one filmed
        before it that arrived (black when none has)."""
        times = np.round(np.asarray(window.frame_times, dtype=np.float64), 6)
        mask = self.kept(times)
        n = len(mask)
        per_frame = [f.name for f in dataclasses.fields(window)
                     if f.name != "frame_times" and _per_frame(getattr(window, f.name), n)]
        values = {name: list(getattr(window, name)) for name in per_frame}
        for i in range(n):
            if mask[i]:
                self._arrived[float(times[i])] = {name: values[name][i] for name in per_frame}
        for i in np.nonzero(~mask)[0]:
            earlier = [t for t in self._arrived if t < times[i]]
            source = self._arrived[max(earlier)] if earlier else None
            for name in per_frame:
                if source is not None and name in source:
                    values[name][i] = source[name]
                elif name == "frames":
                    values[name][i] = np.zeros_like(values[name][i])
        if n:  # windows come in order: keep what later windows may still need
            older = [t for t in self._arrived if t < times[0]]
            for t in older[:-1] if len(older) > 1 else []:
                del self._arrived[t]
        replaced = {name: (np.stack(v) if isinstance(getattr(window, name), np.ndarray) else tuple(v))
                    for name, v in values.items()}
        return dataclasses.replace(window, **replaced)


def _per_frame(value: Any, n: int) -> bool:
    return n > 0 and isinstance(value, (np.ndarray, tuple)) and len(value) == n and \
        not (isinstance(value, np.ndarray) and value.size == 0)


def camera_frames(window: PerceptionWindow) -> CameraFrames:
    """All of ``window``'s frames, as a visual policy receives them."""
    return CameraFrames(np.asarray(window.frame_times, dtype=np.float64), window.frames)


def _loop_start(session: Session, policy: PretrainedPolicy, hooks: Sequence[EpisodeHook]):
    """What both loops do first: reset the policy, attach the hooks; (yardstick, trace, snapshots)."""
    policy.reset()
    min_overlap_s = policy.windows.min_overlap_frames / session.fps
    yardstick = OracleObserver(min_overlap_s, session.labelled_human_kinds)
    for hook in hooks:
        hook.attach(session)
    return yardstick, LoopTrace(), any(hook.wants_policy_state for hook in hooks)


def _start_action(session: Session, policy: PretrainedPolicy, trace: LoopTrace, action: str, t: float) -> None:
    """Record the policy's decision of ``action`` at ``t`` and start it in the simulator."""
    posterior = policy.decisions[-1].posterior
    trace.decisions.append({"t": round(t, 6), "action": action, "posterior": round(posterior, 6)})
    session.start_action(action)


def run_closed_loop(session: Session, policy: PretrainedPolicy, observer: AnyObserver,
                    hooks: Sequence[EpisodeHook] = (), frame_drop: FrameDrop | None = None) -> LoopTrace:
    """Drive ``session`` with ``policy`` until the session is done; the policy is reset first.

    Calls every hook's ``attach`` first and ``finish`` last. ``windows_misread`` counts the
    windows whose observed class differs from the oracle's (the yardstick of every observer); a
    visual policy has no observer, and its windows are not counted as misread."""
    if policy.inputs == "frames":
        return _run_visual_loop(session, policy, hooks, frame_drop)
    observer.reset()
    yardstick, trace, snapshots = _loop_start(session, policy, hooks)
    while not session.done:
        window = session.next_window()
        truth = session.truth()
        for end_s in session.pop_ended_actions():
            policy.action_finished(end_s)
        seen = frame_drop.held(window) if frame_drop is not None else window
        observed = observe(observer, seen, truth)
        true_class = yardstick.observe(window, truth)
        trace.windows += 1
        trace.windows_misread += observed != true_class
        before = policy.snapshot(window.end_s) if snapshots else None
        taken = len(policy.decisions)
        action = policy.step(ObservationWindow(window.start_s, window.end_s, observed, seen))
        scores = observer.scores() if hooks and hasattr(observer, "scores") else {}
        for hook in hooks:
            hook.window(window, observed, true_class, before, policy.decisions[taken:])
            if scores:
                hook.observer_scores(window, scores)
        if action is not None:
            _start_action(session, policy, trace, action, window.end_s)
    for hook in hooks:
        hook.finish(session)
    return trace


def _run_visual_loop(session: Session, policy: VisualPolicy, hooks: Sequence[EpisodeHook],
                     frame_drop: FrameDrop | None) -> LoopTrace:
    """The loop of a visual policy: every window's frames to :meth:`VisualPolicy.see`, and
    :meth:`VisualPolicy.decide` while the robot is idle; the executor's reports go to no one."""
    yardstick, trace, snapshots = _loop_start(session, policy, hooks)
    while not session.done:
        window = session.next_window()
        session.pop_ended_actions()  # the robot's own bookkeeping: a visual policy is not told
        true_class = yardstick.observe(window, session.truth()) if hooks else None
        trace.windows += 1
        policy.see(frame_drop.frames(window) if frame_drop is not None else camera_frames(window))
        before = policy.snapshot(window.end_s) if snapshots else None
        taken = len(policy.decisions)
        # Asked while the robot is idle and the task's terminal action has not ended (its tail is filmed).
        idle = not session.robot_busy and session.ended_at is None
        action = policy.decide(float(window.end_s)) if idle else None
        if snapshots and action is not None:
            before = policy.snapshot(window.end_s)  # the state it decided on: what it saw, every probability
        for hook in hooks:
            hook.window(window, "", true_class, before, policy.decisions[taken:])
        if action is not None:
            _start_action(session, policy, trace, action, window.end_s)
    for hook in hooks:
        hook.finish(session)
    return trace


def run_episode(session: Session, policy: PretrainedPolicy, observer: ObserverSpec, observer_rng: np.random.Generator,
                hooks: Sequence[EpisodeHook] = ()) -> tuple[LoopTrace, str]:
    """Run ``session`` to its end under ``policy`` with the named observer, then close it.

    Returns the loop's trace and :meth:`Session.outcome` (empty when the episode succeeded)."""
    try:
        options = ObserverOptions(
            min_overlap_s=policy.windows.min_overlap_frames / session.fps, rng=observer_rng,
            confusion=observer.confusion or {}, labelled_human_kinds=session.labelled_human_kinds,
            model=None if observer.model is None else Path(observer.model))
        # Drawn only when frames are lost, so that a run without losses leaves the observer's
        # generator untouched: its draws are those of a loop that has no frame drop at all.
        drop = FrameDrop(observer.frame_drop, np.random.default_rng(observer_rng.integers(2 ** 63))) \
            if observer.frame_drop > 0 else None
        built = None if policy.inputs == "frames" else build_observer(observer.name, options)
        trace = run_closed_loop(session, policy, built, hooks, drop)
        if drop is not None:
            trace.frames_filmed, trace.frames_lost = drop.filmed, drop.lost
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
        **({"frames_lost": trace.frames_lost, "frames_filmed": trace.frames_filmed}
           if trace.frames_filmed is not None else {}),
        "duration_s": round(duration_s, 6),
    }
