"""The closed loop shared by both tasks: simulate, perceive in windows, decide, execute.

A *session* (:class:`execution.greeting_loop.GreetingSession`, :class:`execution.tea_loop.TeaSession`)
steps its simulated world and films it at the task's perception rate; every ``stride_frames`` frames
it hands out a :class:`~execution.observers.Window` of the last ``window_frames`` frames (and the
sound over them). :func:`run_closed_loop` passes each window to the observer, the observation to the
policy, and the action the policy picks to the session's executor, which starts it at once while
the loop goes on observing. The executor reports when its action ended (``action_end="reported"``):
a robot knows when its own motion stopped.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from learning.evaluate import window_class
from learning.itbn_policy import Decision, ItbnPolicy, ObservationWindow
from execution.observers import Observer, Window, build_observer


class Session(Protocol):
    """A simulated episode the loop drives, filmed at ``fps`` frames a second; each frame goes to
    every ``frame_sinks(t, frame)`` (frame None when not rendering)."""

    fps: float
    frame_sinks: list[Callable[[float, np.ndarray | None], None]]
    last_frame: np.ndarray | None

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

    def next_window(self) -> Window:
        """Simulate and film up to the end of the next perception window."""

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

    def window(self, audio: np.ndarray | None = None, audio_rate: int | None = None,
               truth: tuple[tuple[str, float, float], ...] | None = None) -> Window:
        times = np.array(self._times)
        frames = np.stack(self._frames) if self._frames[0].size else np.zeros((0, 0, 0, 3), np.uint8)
        return Window(float(times[0]), self.next_frame_time(), times, frames, audio, audio_rate, truth)


@dataclass
class PolicySnapshot:
    """The ITBN-RM's state before it takes a window, and what each robot action would score now."""

    t: float
    open_events: list[str]
    event_times: dict[str, tuple[float, float]]
    last_event: str | None
    wait_left_s: float | None  # None while the robot is busy or before the first event
    candidates: dict[str, float]  # open robot event -> posterior if taken now (0: ruled out)


def policy_snapshot(policy: ItbnPolicy, t: float) -> PolicySnapshot:
    """The policy's state at ``t`` and the posterior of every open robot event started at ``t``."""
    state, model = policy.state, policy.model
    occurred = frozenset(state.event_times)
    candidates = {}
    for event in state.open_events:
        if model.itbn.actors[event] != "robot":
            continue
        interval = (t, t + model.durations_s.get(event, 0.0))
        # The same admissibility and query as the policy's own choice (ItbnPolicy._act).
        relations = policy._admissible_relations(event, interval)
        candidates[event] = 0.0 if relations is None else \
            float(policy.inference.posterior(event, occurred, relations, "ROBOT"))
    wait_left = None
    if state.last_event is not None and not state.robot_busy:
        wait_left = max(0.0, (state.wait_s or 0.0) - (t - state.event_times[state.last_event][1]))
    return PolicySnapshot(t, list(state.open_events), dict(state.event_times), state.last_event, wait_left,
                          candidates)


class EpisodeHook:
    """Watches an episode (a rerun recording, a video); every method may be left as it is.

    ``attach`` sees the session before the loop starts (to add frame sinks), ``window`` every window
    with the policy's state before it and the decisions taken on it, ``finish`` the session at the end.
    """

    wants_policy_state = False  # whether ``window`` needs the PolicySnapshot (it costs queries)

    def attach(self, session: Session) -> None:
        pass

    def window(self, window: Window, observed: str, truth: str | None, before: PolicySnapshot | None,
               decisions: list[Decision]) -> None:
        pass

    def finish(self, session: Session) -> None:
        pass


@dataclass
class LoopTrace:
    """What the loop saw and did, window by window."""

    windows: int = 0
    windows_misread: int = 0
    decisions: list[dict[str, Any]] = field(default_factory=list)  # {"t", "action", "posterior"}


def run_closed_loop(session: Session, policy: ItbnPolicy, observer: Observer,
                    hooks: Sequence[EpisodeHook] = ()) -> LoopTrace:
    """Drive ``session`` with ``policy`` until the session is done; the policy is reset first.

    Calls every hook's ``attach`` first and ``finish`` last."""
    if policy.action_end != "reported":
        raise ValueError("the closed loop reports action ends; make the policy with action_end='reported'")
    policy.reset()
    min_overlap_s = policy.config.window_min_overlap_frames / session.fps
    trace = LoopTrace()
    for hook in hooks:
        hook.attach(session)
    snapshots = any(hook.wants_policy_state for hook in hooks)
    while not session.done:
        window = session.next_window()
        for end_s in session.pop_ended_actions():
            policy.action_finished(end_s)
        observed = observer.observe(window)
        truth = None if window.truth is None else window_class(window.truth, window.start_s, window.end_s,
                                                               min_overlap_s)
        trace.windows += 1
        trace.windows_misread += truth is not None and observed != truth
        before = policy_snapshot(policy, window.end_s) if snapshots else None
        taken = len(policy.decisions)
        action = policy.step(ObservationWindow(window.start_s, window.end_s, observed))
        for hook in hooks:
            hook.window(window, observed, truth, before, policy.decisions[taken:])
        if action is not None:
            posterior = policy.decisions[-1].posterior
            trace.decisions.append({"t": round(window.end_s, 6), "action": action, "posterior": round(posterior, 6)})
            session.start_action(action)
    for hook in hooks:
        hook.finish(session)
    return trace


def run_episode(session: Session, policy: ItbnPolicy, observer: str, observer_rng: np.random.Generator,
                confusion: dict[str, dict[str, float]], hooks: Sequence[EpisodeHook] = ()) -> tuple[LoopTrace, str]:
    """Run ``session`` to its end under ``policy`` with the named observer, then close it.

    Returns the loop's trace and :meth:`Session.outcome` (empty when the episode succeeded)."""
    try:
        perceive = build_observer(observer, policy.config.window_min_overlap_frames / session.fps, observer_rng,
                                  confusion)
        trace = run_closed_loop(session, policy, perceive, hooks)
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
