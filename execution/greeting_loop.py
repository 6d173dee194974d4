"""Greeting rollouts: the learned policy runs the intervention with a simulated participant.

The world is the demonstrations' :class:`~sim.tasks.greeting_session.GreetingWorld`; here the
ITBN-RM takes the operator's place. The participant is new (an identity drawn from a stream no
dataset uses) and reacts to what the robot does: it answers ``sd`` or a ``prompt`` as its session
plan says, or never does. Episode ``i`` shows the ``i``-th response combination of the study's
Table I in turn (the six valid combinations of gaze, gesture and speech, then no response and gaze
alone), so that every row of the table fills evenly.

A rollout succeeds when the robot's actions are the protocol's for what the participant did, as
TR-LfD's section VI-B counts it: ``sd``, a ``prompt`` after each unanswered wait up to the limit,
then ``reward`` if a valid response came (and only once it had begun) or ``abort`` if none did.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from learning.dataset import event_label
from learning.itbn_policy import ItbnPolicy, ItbnReasoningModel
from execution.observers import Window
from execution.runtime import EpisodeHook, FrameWindows, episode_record, run_episode
from sim.tasks.greeting import (
    INVALID_COMBINATIONS, VALID_COMBINATIONS, Participant, SessionPlan, is_valid_response, sample_participants,
)
from sim.tasks.greeting_audio import SAMPLE_RATE
from sim.tasks.greeting_session import GreetingConfig, GreetingWorld, RobotAction

PERCEPTION_FPS = 15  # the NAO head camera's rate in the study
TERMINAL_ACTIONS = ("reward", "abort")
# The rows of Table I: every combination of gaze, gesture and speech, valid ones first.
TABLE_I_RESPONSES: tuple[tuple[str, ...], ...] = VALID_COMBINATIONS + INVALID_COMBINATIONS
NON_COMPLIANT_STYLES = ("look_away", "fidget", "silent")


def response_name(modalities: tuple[str, ...] | list[str]) -> str:
    """A Table I row's name: the modalities joined by ``+``, or ``none``."""
    return "+".join(modalities) if modalities else "none"


@dataclass(frozen=True)
class GreetingScenario:
    """Who the robot meets in one rollout and what they will do."""

    participant: Participant
    plan: SessionPlan
    max_prompts: int

    @staticmethod
    def draw(index: int, identity_rng: np.random.Generator, max_prompts: int) -> "GreetingScenario":
        """Episode ``index``'s participant (a fresh identity) and the plan of its Table I row."""
        person = sample_participants(1, identity_rng)[0]
        person = dataclasses.replace(person, participant_id=f"rollout-{index:06d}")
        modalities = TABLE_I_RESPONSES[index % len(TABLE_I_RESPONSES)]
        if is_valid_response(modalities):
            plan = SessionPlan(True, modalities, int(identity_rng.integers(0, max_prompts + 1)), "")
        else:
            plan = SessionPlan(False, modalities, -1, str(identity_rng.choice(NON_COMPLIANT_STYLES)))
        return GreetingScenario(person, plan, max_prompts)

    def expected_actions(self) -> list[str]:
        """The protocol's robot actions for this participant."""
        plan = self.plan
        if plan.compliant and is_valid_response(plan.modalities) and plan.respond_to <= self.max_prompts:
            return ["sd"] + ["prompt"] * plan.respond_to + ["reward"]
        return ["sd"] + ["prompt"] * self.max_prompts + ["abort"]

    def judge(self, actions: list[RobotAction], response_start: float | None, timed_out: bool) -> str:
        """Why the robot's actions break the protocol; empty when they follow it."""
        taken, expected = [a.label for a in actions], self.expected_actions()
        if taken != expected:
            ran_out = " and ran out of time" if timed_out else ""
            return f"took {' '.join(taken) or 'nothing'}{ran_out}; the protocol wants {' '.join(expected)}"
        if taken[-1] == "reward" and (response_start is None or actions[-1].start_s < response_start):
            return "rewarded before the participant began to respond"
        return ""


def max_prompts_of(model: ItbnReasoningModel) -> int:
    """How many prompts the demonstrations allowed: the model's prompt events (prompt, prompt#2, ...)."""
    return sum(event_label(e) == "prompt" for e in model.itbn.events)


class GreetingSession:
    """One greeting episode as the closed loop sees it: the world filmed in windows, an executor."""

    def __init__(self, scenario: GreetingScenario, behaviour_rng: np.random.Generator,
                 layout_rng: np.random.Generator, window_frames: int, stride_frames: int,
                 width: int = 64, height: int = 48, preset: str = "fast", render: bool = True,
                 max_duration_s: float = 45.0, tail_s: float = 0.8):
        self.scenario = scenario
        self.fps = PERCEPTION_FPS
        self.config = GreetingConfig(fps=PERCEPTION_FPS, width=width, height=height, preset=preset,
                                     max_prompts=scenario.max_prompts, render=render, max_duration_s=max_duration_s)
        self.world = GreetingWorld(scenario.participant, scenario.plan, behaviour_rng, self.config, layout_rng)
        self.windows = FrameWindows(PERCEPTION_FPS, window_frames, stride_frames)
        self.audio_samples = int(round(window_frames / PERCEPTION_FPS * SAMPLE_RATE))
        self.tail_s = tail_s
        self.frame_sinks: list[Callable[[float, np.ndarray | None], None]] = []
        self.last_frame: np.ndarray | None = None
        self._reported = 0

    # -- the loop's side -------------------------------------------------------------------------
    @property
    def ended_at(self) -> float | None:
        """When the terminal action (reward or abort) ended, once it has."""
        actions = self.world.actions
        if actions and actions[-1].label in TERMINAL_ACTIONS and actions[-1].end_s <= self.world.t + 1e-9:
            return actions[-1].end_s
        return None

    @property
    def timed_out(self) -> bool:
        return self.ended_at is None and self.world.t >= self.config.max_duration_s

    @property
    def done(self) -> bool:
        ended = self.ended_at
        return self.timed_out or (ended is not None and self.world.t >= ended + self.tail_s - 1e-9)

    @property
    def robot_busy(self) -> bool:
        return self.world.current_action is not None

    def next_window(self) -> Window:
        windows, world = self.windows, self.world
        while True:
            t = windows.next_frame_time()
            world.advance(max(0.0, t - world.t))
            frame = world.render() if self.config.render else None
            for sink in self.frame_sinks:
                sink(t, frame)
            self.last_frame = frame
            windows.add(frame)
            if windows.window_ends_before_next_frame():
                break
        end = windows.next_frame_time()
        world.advance(max(0.0, end - world.t))
        start = end - windows.window_frames / self.fps
        audio = np.zeros(self.audio_samples, np.float32)
        heard = world.audio.chunk(start, end)[: self.audio_samples]
        audio[: len(heard)] = heard
        return windows.window(audio, SAMPLE_RATE, self.truth())

    def pop_ended_actions(self) -> list[float]:
        ended = []
        for action in self.world.actions[self._reported:]:
            if action.end_s > self.world.t + 1e-9:
                break
            ended.append(action.end_s)
            self._reported += 1
        return ended

    def start_action(self, label: str) -> None:
        self.world.start_action(label)

    def truth(self) -> tuple[tuple[str, float, float], ...]:
        """Who acted when, up to now: the robot's actions and a valid response."""
        t = self.world.t
        events = [("robot", a.start_s, a.end_s) for a in self.world.actions]
        response = self.response()
        if response is not None and response[0] < t and is_valid_response(self.scenario.plan.modalities):
            events.append(("human", *response))
        return tuple(events)

    def response(self) -> tuple[float, float] | None:
        b = self.world.behaviour
        return None if b.response_start is None else (b.response_start, b.response_end)

    # -- the episode's record --------------------------------------------------------------------
    def outcome(self) -> str:
        """Why the episode failed the protocol; empty when it followed it."""
        response = self.response()
        started = response[0] if response is not None and response[0] < self.world.t else None
        return self.scenario.judge(self.world.actions, started, self.timed_out)

    def close(self) -> None:
        self.world.close()


def run_greeting_episode(policy: ItbnPolicy, index: int, seed_seq: np.random.SeedSequence, observer: str,
                         confusion: dict[str, dict[str, float]], width: int = 64, height: int = 48,
                         preset: str = "fast", render: bool = True,
                         hooks: Sequence[EpisodeHook] = ()) -> dict[str, Any]:
    """One greeting rollout under ``policy``; returns its ``per_episode`` record.

    ``seed_seq`` gives the participant, the world's and the observer's randomness (four streams).
    """
    identity_seq, behaviour_seq, layout_seq, observer_seq = seed_seq.spawn(4)
    scenario = GreetingScenario.draw(index, np.random.default_rng(identity_seq), max_prompts_of(policy.model))
    config = policy.config
    session = GreetingSession(scenario, np.random.default_rng(behaviour_seq), np.random.default_rng(layout_seq),
                              config.window_frames, config.stride_frames, width, height, preset, render)
    trace, failure = run_episode(session, policy, observer, np.random.default_rng(observer_seq), confusion, hooks)
    plan = scenario.plan
    return episode_record(index, seed_seq, failure, trace, session.world.t, {
        "actions": [a.label for a in session.world.actions],
        "expected_actions": scenario.expected_actions(),
        "failure": failure or None,
        "participant": scenario.participant.to_json(),
        "response": response_name(plan.modalities),
        "response_modalities": list(plan.modalities),
        "responded_to": None if not plan.compliant else ("sd" if plan.respond_to == 0 else f"prompt {plan.respond_to}"),
        "non_compliant_style": plan.non_compliant_style or None,
        "action_times_s": [[a.label, round(a.start_s, 6), round(a.end_s, 6)] for a in session.world.actions],
        "response_times_s": None if session.response() is None else [round(v, 6) for v in session.response()],
    })
