"""Rerun recordings of rollouts: what the robot saw, believed and did, on the simulation timeline.

Each episode logs under ``episodes/<index>/``::

    camera/<name>              the perception camera's frames
    perception/observed        the observer's class of each window (a state lane), and
    perception/truth           the true class of the same window
    policy/candidates/<event>  the posterior of each open robot action, were it taken now
    policy/wait_left_s         the wait left before the robot's turn
    policy/state               the ITBN-RM state S_t: open list, event times, last event, wait
    policy/decisions           each action taken and each person's event detected, with posteriors
    timeline/robot             the robot's actions (greeting) or sub-tasks (tea) as they ran
    timeline/participant       the participant's response (greeting)
    timeline/effects/<label>   when each sub-task's effect was reached (tea)
    world/<arm>_gripper/{target,actual}   each gripper's target and actual pose (tea)

The blueprint gives each episode a tab: the camera beside the lanes, the posteriors and the wait,
the policy's state and its decisions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from learning.itbn_policy import Decision
from execution.observers import Window
from execution.runtime import EpisodeHook, PolicySnapshot, Session
from sim.recording import EpisodeRecorder

APPLICATION_ID = "temporal-lfd"


def episode_prefix(index: int) -> str:
    return f"episodes/{index:06d}"


def format_state(snapshot: PolicySnapshot) -> str:
    """The ITBN-RM state as a short markdown document."""
    times = ", ".join(f"{event} [{start:.2f}, {end:.2f}]" for event, (start, end) in snapshot.event_times.items())
    wait = "robot busy" if snapshot.wait_left_s is None else f"{snapshot.wait_left_s:.2f} s"
    return (f"**t = {snapshot.t:.2f} s**\n\n"
            f"- open list O_a: {', '.join(snapshot.open_events) or '(empty)'}\n"
            f"- event times T_a: {times or '(none yet)'}\n"
            f"- last event a_t-1: {snapshot.last_event or '(none)'}\n"
            f"- wait left w: {wait}\n")


def format_decision(decision: Decision, snapshot: PolicySnapshot | None) -> str:
    verb = "takes" if decision.kind == "action" else "detects"
    line = f"{verb} {decision.event} (posterior {decision.posterior:.3f})"
    if decision.kind == "action" and snapshot is not None and snapshot.candidates:
        line += "; candidates: " + ", ".join(f"{event} {p:.3f}" for event, p in snapshot.candidates.items())
    return line


class RolloutRecorder(EpisodeHook):
    """Logs one rollout episode into its own part file (see the module docstring)."""

    wants_policy_state = True

    def __init__(self, path: str | Path, recording_id: str, index: int, camera: str):
        self.recorder = EpisodeRecorder(path, APPLICATION_ID, recording_id, episode_prefix(index), jpeg_quality=90)
        self.camera = camera
        self.session: Session | None = None

    def attach(self, session: Session) -> None:
        self.session = session
        session.frame_sinks.append(self.frame)

    def frame(self, t: float, image: np.ndarray | None) -> None:
        if image is not None:
            self.recorder.image(t, f"camera/{self.camera}", image)

    def window(self, window: Window, observed: str, truth: str | None, before: PolicySnapshot | None,
               decisions: list[Decision]) -> None:
        rec, t = self.recorder, window.end_s
        rec.state(t, "perception/observed", observed)
        if truth is not None:
            rec.state(t, "perception/truth", truth)
        if before is not None:
            for event, posterior in before.candidates.items():
                rec.scalar(t, f"policy/candidates/{event}", posterior)
            if before.wait_left_s is not None:
                rec.scalar(t, "policy/wait_left_s", before.wait_left_s)
            rec.at(t)
            rec.stream.log(f"{rec.prefix}/policy/state", rr.TextDocument(format_state(before), media_type="text/markdown"))
        for decision in decisions:
            rec.text(decision.time_s, "policy/decisions", format_decision(decision, before))

    def lane(self, name: str, intervals: list[tuple[str, float, float]]) -> None:
        """A state lane of labelled intervals (a gap between them)."""
        for label, start, end in sorted(intervals, key=lambda x: x[1]):
            self.recorder.state(start, name, label)
            self.recorder.state(end, name, "")  # an empty state is a gap (None logs nothing)

    def close(self) -> Path:
        return self.recorder.close()


class GreetingRecorder(RolloutRecorder):
    """A greeting rollout: adds the robot's actions and the participant's response as lanes."""

    def finish(self, session) -> None:
        self.lane("timeline/robot", [(a.label, a.start_s, a.end_s) for a in session.world.actions])
        response = session.response()
        if response is not None and response[0] < session.world.t:
            name = "+".join(session.scenario.plan.modalities)
            self.lane("timeline/participant", [(f"response ({name})", response[0], min(response[1], session.world.t))])


class TeaRecorder(RolloutRecorder):
    """A tea rollout: adds the sub-task lane, the effects and the grippers' poses at every frame."""

    def frame(self, t: float, image: np.ndarray | None) -> None:
        super().frame(t, image)
        for arm, poses in self.session.world.gripper_poses().items():
            for kind in ("target", "actual"):
                self.recorder.pose_matrix(t, f"world/{arm}_gripper/{kind}", poses[kind])

    def finish(self, session) -> None:
        self.lane("timeline/robot", [(r.label if r.success else f"{r.label} (failed)", r.start_s, r.end_s)
                                     for r in session.results])
        for label, t in session.world.task_timeline().items():
            if t is not None:
                self.recorder.state(t, f"timeline/effects/{label}", "reached")


def episode_tab(index: int, title: str, task: str) -> rrb.Container:
    """One episode's layout: the camera and the lanes on the left, the policy on the right."""
    root = f"/{episode_prefix(index)}"
    left = [
        rrb.Spatial2DView(origin=f"{root}/camera", name="camera"),
        rrb.StateTimelineView(origin=root, contents=[f"{root}/timeline/**", f"{root}/perception/**"],
                              name="actions · observations (observed vs truth)"),
    ]
    if task == "tea":
        left.insert(1, rrb.Spatial3DView(origin=f"{root}/world", name="gripper target vs actual"))
    right = [
        rrb.TimeSeriesView(origin=f"{root}/policy/candidates", name="posterior of each robot action"),
        rrb.TimeSeriesView(origin=f"{root}/policy/wait_left_s", name="wait left (s)"),
        rrb.TextDocumentView(origin=f"{root}/policy/state", name="ITBN-RM state"),
        rrb.TextLogView(origin=f"{root}/policy/decisions", name="decisions"),
    ]
    return rrb.Horizontal(rrb.Vertical(*left), rrb.Vertical(*right), name=title)


def rollout_blueprint(task: str, tabs: list[tuple[int, str]]) -> rrb.Blueprint:
    """A tab per recorded episode, named by ``tabs`` (index, title)."""
    return rrb.Blueprint(rrb.Tabs(*(episode_tab(index, title, task) for index, title in tabs)), collapse_panels=True)
