"""Rerun recordings of rollouts: what the robot saw, believed and did, on the simulation timeline.

Each episode logs under ``episodes/<index>/``::

    camera/<name>              the perception camera's frames
    perception/observed        the observer's class of each window (a state lane), and
    perception/truth           the true class of the same window
    policy/candidates/<event>  the posterior of each open robot action, were it taken now
    policy/<scalar>            the policy's own figures (the ITBN-RM's wait_left_s: the wait left
                               before the robot's turn)
    policy/state               the policy's state in words (the ITBN-RM's S_t: open list, event
                               times, last event, wait; a feature policy's feature state)
    policy/seen/clip           a visual policy's frames at each decision (a strip of its clip);
                               its candidates are then the probability of every sub-task
    policy/decisions           each action taken and each person's event detected, with posteriors
    timeline/...               the task's own lanes (its recorder in execution/tasks/): the robot's
                               actions, the participant's response (greeting), when each sub-task's
                               effect was reached (tea)
    world/...                  the task's own 3D entities (tea: each gripper's target and actual pose)

The blueprint gives each episode a tab: the camera beside the lanes, the posteriors and the wait,
the policy's state and its decisions.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from learning.perception.window import PerceptionWindow
from learning.policies.pretrained import Decision, PolicySnapshot
from execution.runtime import EpisodeHook, Session

if TYPE_CHECKING:
    import rerun.blueprint as rrb

APPLICATION_ID = "temporal-lfd"


def episode_prefix(index: int) -> str:
    return f"episodes/{index:06d}"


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
        from sim.recording import EpisodeRecorder  # rerun, imported when a recording is asked for

        self.recorder = EpisodeRecorder(path, APPLICATION_ID, recording_id, episode_prefix(index), jpeg_quality=90)
        self.camera = camera
        self.session: Session | None = None

    def attach(self, session: Session) -> None:
        self.session = session
        session.frame_sinks.append(self.frame)

    def frame(self, t: float, image: np.ndarray | None) -> None:
        if image is not None:
            self.recorder.image(t, f"camera/{self.camera}", image)

    def window(self, window: PerceptionWindow, observed: str, truth: str | None, before: PolicySnapshot | None,
               decisions: list[Decision]) -> None:
        rec, t = self.recorder, window.end_s
        if observed:  # a visual policy has no observer
            rec.state(t, "perception/observed", observed)
        if truth is not None:
            rec.state(t, "perception/truth", truth)
        if before is not None:
            for event, posterior in before.candidates.items():
                rec.scalar(t, f"policy/candidates/{event}", posterior)
            for name, value in before.scalars.items():
                rec.scalar(t, f"policy/{name}", value)
            rec.document(t, "policy/state", before.text)
            if decisions:  # what the policy saw when it decided (a visual policy's clip)
                for name, image in before.images.items():
                    rec.image(t, f"policy/seen/{name}", image)
        for decision in decisions:
            rec.text(decision.time_s, "policy/decisions", format_decision(decision, before))

    def lane(self, name: str, intervals: list[tuple[str, float, float]]) -> None:
        """A state lane of labelled intervals (a gap between them)."""
        for label, start, end in sorted(intervals, key=lambda x: x[1]):
            self.recorder.state(start, name, label)
            self.recorder.state(end, name, "")  # an empty state is a gap (None logs nothing)

    def close(self) -> Path:
        return self.recorder.close()


def episode_tab(index: int, title: str, extra_views: Callable[[str], list[Any]]) -> "rrb.Container":
    """One episode's layout: the camera and the lanes on the left (with the task's ``extra_views`` of
    the episode's root), the policy on the right."""
    import rerun.blueprint as rrb

    root = f"/{episode_prefix(index)}"
    left = [
        rrb.Spatial2DView(origin=f"{root}/camera", name="camera"),
        rrb.StateTimelineView(origin=root, contents=[f"{root}/timeline/**", f"{root}/perception/**"],
                              name="actions · observations (observed vs truth)"),
    ]
    left[1:1] = extra_views(root)
    right = [
        rrb.TimeSeriesView(origin=f"{root}/policy/candidates", name="posterior of each robot action"),
        rrb.TimeSeriesView(origin=f"{root}/policy", contents=[f"+ {root}/policy/**", f"- {root}/policy/candidates/**",
                                                              f"- {root}/policy/seen/**"],
                           name="the policy's figures (ITBN-RM: wait left, s)"),
        rrb.TextDocumentView(origin=f"{root}/policy/state", name="policy state"),
        rrb.Spatial2DView(origin=f"{root}/policy/seen", name="what the policy saw at its last decision"),
        rrb.TextLogView(origin=f"{root}/policy/decisions", name="decisions"),
    ]
    return rrb.Horizontal(rrb.Vertical(*left), rrb.Vertical(*right), name=title)


def rollout_blueprint(extra_views: Callable[[str], list[Any]], tabs: list[tuple[int, str]]) -> "rrb.Blueprint":
    """A tab per recorded episode, named by ``tabs`` (index, title); ``extra_views`` is the task's
    (:meth:`execution.tasks.base.TaskRuntime.extra_views`)."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Tabs(*(episode_tab(index, title, extra_views) for index, title in tabs)), collapse_panels=True)
