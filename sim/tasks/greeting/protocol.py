"""The greeting intervention: its protocol, the simulated participants, and the operator.

An ABA-style session teaching a child to answer a greeting (the TR-LfD study): the robot
gives the discriminative stimulus ``sd`` ("Hello, <name>" with a wave); a valid response (a
wave, or speech, or both; gaze alone is not valid) is followed after a short pause by
``reward`` ("Great job!"); no valid response within the wait leads to ``prompt`` ("<name>,
say hello to me"), then the same again, and after the last allowed prompt to ``abort``
("Good bye"). The participant's ``response`` is the human event.

Three pieces, kept apart so that the closed loop can swap the operator for a learned policy:

- :class:`Participant`: a seeded identity (looks, voice, latencies, wave style, gaze habits).
- :class:`ParticipantBehaviour`: reacts to the robot's actions as they happen.
- :class:`Operator`: the demonstrator, the human operator's policy deciding when to prompt,
  reward or abort from what it sees of the participant.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.tasks.greeting.audio import Voice, utterance_duration

ROBOT_ACTIONS = ("sd", "prompt", "reward", "abort")
LABELS = ROBOT_ACTIONS + ("response",)
ACTORS = {**{a: "robot" for a in ROBOT_ACTIONS}, "response": "human"}
MODALITIES = ("gaze", "gesture", "speech")

# The responses of the study's Table I: every combination of gaze, gesture and speech.
# A response is valid (deserves a reward) when it has a gesture or speech.
VALID_COMBINATIONS = (
    ("gesture",), ("speech",), ("gesture", "speech"),
    ("gaze", "gesture"), ("gaze", "speech"), ("gaze", "gesture", "speech"),
)
INVALID_COMBINATIONS = ((), ("gaze",))

NAMES = ("Alex", "Sam", "Maya", "Leo", "Nora", "Ben", "Ella", "Max", "Lina", "Theo", "Ivy", "Omar")


# A response counts (the study's rule) when it has a gesture or speech; gaze alone does not.
RESPONSE_MODALITIES = frozenset({"gesture", "speech"})


def is_valid_response(modalities: tuple[str, ...] | list[str]) -> bool:
    return any(m in RESPONSE_MODALITIES for m in modalities)


def utterance(action: str, name: str) -> str:
    return {
        "sd": f"Hello, {name}",
        "prompt": f"{name}, say hello to me",
        "reward": "Great job!",
        "abort": "Good bye",
    }[action]


def action_duration(action: str, name: str, rng: np.random.Generator) -> float:
    """How long the robot's action lasts: its utterance with its gesture, 1 to 3 s."""
    return float(np.clip(utterance_duration(utterance(action, name)) + rng.uniform(0.6, 1.2), 1.0, 3.0))


@dataclass(frozen=True)
class Participant:
    """A seeded simulated participant: who they are and how they tend to behave."""

    participant_id: str
    name: str
    appearance_seed: int  # the scene samples the participant's looks from this seed
    voice: Voice
    latency_mean_s: float  # from the end of the robot's action to the start of a response
    latency_sd_s: float
    response_mean_s: float  # how long a response lasts
    wave_amplitude: float  # radians of forearm swing
    wave_hz: float
    wave_arm: str  # "right" or "left"
    gaze_habit: float  # share of idle time spent looking at the robot
    fidget: float  # amplitude of idle head and body motion, radians

    def to_json(self) -> dict:
        out = dict(self.__dict__)
        out["voice"] = dict(self.voice.__dict__)
        return out


def sample_participants(count: int, rng: np.random.Generator) -> list[Participant]:
    """``count`` distinct identities, each drawn from documented ranges."""
    names = rng.permutation(NAMES)
    people = []
    for k in range(count):
        people.append(Participant(
            participant_id=f"p{k:02d}",
            name=str(names[k % len(names)]),
            appearance_seed=int(rng.integers(2**31)),
            voice=Voice(pitch_hz=float(rng.uniform(230, 330)), formant_scale=float(rng.uniform(1.15, 1.35)),
                        breathiness=float(rng.uniform(0.03, 0.1)), loudness=float(rng.uniform(0.2, 0.35))),
            latency_mean_s=float(rng.uniform(0.6, 1.6)),
            latency_sd_s=float(rng.uniform(0.15, 0.4)),
            response_mean_s=float(rng.uniform(1.2, 2.0)),
            wave_amplitude=float(rng.uniform(0.35, 0.7)),
            wave_hz=float(rng.uniform(1.2, 2.2)),
            wave_arm=str(rng.choice(["right", "left"], p=[0.75, 0.25])),
            gaze_habit=float(rng.uniform(0.3, 0.8)),
            fidget=float(rng.uniform(0.02, 0.08)),
        ))
    return people


@dataclass(frozen=True)
class SessionPlan:
    """What this participant will do in this session, decided before it starts."""

    compliant: bool
    modalities: tuple[str, ...]  # of the response; () or ("gaze",) when not compliant
    respond_to: int  # 0: to the sd, k: to the k-th prompt (compliant sessions only)
    non_compliant_style: str  # "look_away", "fidget" or "silent" (non-compliant sessions)


def plan_sessions(sessions: int, compliant: int, max_prompts: int, rng: np.random.Generator) -> list[SessionPlan]:
    """A participant's sessions with the study's balance of response combinations.

    ``compliant`` of the ``sessions`` respond; the combinations cycle so that each appears
    equally often, as in the study; compliant sessions answer the ``sd`` or one of the prompts.
    """
    plans = []
    for k in range(sessions):
        if k < compliant:
            combo = VALID_COMBINATIONS[k % len(VALID_COMBINATIONS)]
            plans.append(SessionPlan(True, combo, int(rng.integers(0, max_prompts + 1)), ""))
        else:
            combo = INVALID_COMBINATIONS[(k - compliant) % len(INVALID_COMBINATIONS)]
            style = str(rng.choice(["look_away", "fidget", "silent"]))
            plans.append(SessionPlan(False, combo, -1, style))
    order = rng.permutation(sessions)
    return [plans[i] for i in order]


@dataclass(frozen=True)
class FidgetBout:
    """A few seconds of the participant's hand fidgeting (the fidgeting perturbation axis): the
    forearm and wrist of one arm rock a little about their rest, no gesture and no response."""

    start_s: float
    duration_s: float
    arm: str  # "left" or "right"
    amplitude_rad: float
    hz: float

    def offsets(self, t: float) -> dict[str, float]:
        """The arm's joint offsets (by joint name without the side) at ``t``; {} outside the bout."""
        if not self.start_s <= t < self.start_s + self.duration_s:
            return {}
        elapsed = t - self.start_s
        swing = self.amplitude_rad * np.sin(np.pi * elapsed / self.duration_s) ** 2  # rises and settles back
        phase = 2 * np.pi * self.hz * elapsed
        return {"elbow": swing * np.sin(phase), "wrist": 1.5 * swing * np.sin(phase + 1.0),
                "shoulder_yaw": 0.5 * swing * np.sin(0.5 * phase)}


@dataclass
class BehaviourState:
    """What the participant is doing at an instant (what the animation and the audio show)."""

    looking_at_robot: bool
    waving: bool
    speaking: bool
    responding: bool
    head_yaw_offset: float  # radians, idle motion and looking away


class ParticipantBehaviour:
    """A participant reacting to the robot's actions as they happen.

    The robot tells it when each action ends (``robot_action_ended``); if the session plan says
    the participant answers that action, a response starts after the participant's latency.
    Between responses the participant idles: small head motion, glances at or away from the
    robot, blinks.
    """

    def __init__(self, participant: Participant, plan: SessionPlan, rng: np.random.Generator,
                 latency_shift_s: float = 0.0, duration_scale: float = 1.0,
                 fidget_bouts: tuple[FidgetBout, ...] = ()):
        self.participant, self.plan, self.rng = participant, plan, rng
        self.fidget_bouts = fidget_bouts  # the fidgeting axis's hand motions (none without it)
        # The latency perturbation axis: a response later than this participant's habit, and
        # shorter or longer (0 and 1: as the participant is).
        self.latency_shift_s, self.duration_scale = latency_shift_s, duration_scale
        self.actions_seen = 0
        self.response_start: float | None = None
        self.response_end: float | None = None
        self._idle_phase = rng.uniform(0, 2 * np.pi, size=3)
        # Alternating periods of looking at the robot and away (the first is looking); a
        # participant's gaze habit sets how their idle time divides between the two.
        habit = participant.gaze_habit
        periods = rng.uniform(0.8, 3.0, size=64) * np.tile([2 * habit, 2 * (1 - habit)], 32)
        self._glances = np.cumsum(periods)

    def robot_action_ended(self, action: str, t: float) -> None:
        if action not in ("sd", "prompt"):
            return
        index = self.actions_seen
        self.actions_seen += 1
        if self.plan.compliant and index == self.plan.respond_to and self.response_start is None:
            p = self.participant
            latency = float(np.clip(self.rng.normal(p.latency_mean_s, p.latency_sd_s), 0.3, 2.5))
            duration = float(np.clip(self.rng.normal(p.response_mean_s, 0.25), 0.9, 2.6))
            if self.latency_shift_s or self.duration_scale != 1.0:
                latency += self.latency_shift_s
                duration = max(0.6, duration * self.duration_scale)
            self.response_start = t + latency
            self.response_end = self.response_start + duration

    def responding(self, t: float) -> bool:
        return self.response_start is not None and self.response_start <= t < self.response_end

    def state(self, t: float) -> BehaviourState:
        """What the participant does at ``t``; a pure function of ``t`` (no random draws)."""
        p, plan = self.participant, self.plan
        idle_yaw = p.fidget * np.sin(2 * np.pi * 0.3 * t + self._idle_phase[0])
        glancing = self._glance_index(t) % 2 == 0
        if self.responding(t):
            # Gaze is part of the response only when the plan says so; otherwise the child
            # answers while looking a little aside.
            looking = "gaze" in plan.modalities
            return BehaviourState(looking, "gesture" in plan.modalities, "speech" in plan.modalities,
                                  True, idle_yaw if looking else 0.5 + idle_yaw)
        if plan.modalities == ("gaze",):
            return BehaviourState(True, False, False, False, idle_yaw)  # looks, never answers
        if not plan.compliant and plan.non_compliant_style == "look_away":
            return BehaviourState(False, False, False, False, 0.7 + idle_yaw)
        if not plan.compliant and plan.non_compliant_style == "fidget":
            return BehaviourState(glancing, False, False, False,
                                  3 * idle_yaw + 0.25 * np.sin(1.7 * t + self._idle_phase[1]))
        return BehaviourState(glancing, False, False, False, idle_yaw if glancing else 0.55 + idle_yaw)

    def events(self, t: float) -> list[tuple[str, float, float]]:
        """Everything the participant did before ``t`` as (kind, start, end): each modality of the
        response (gaze, gesture, speech), gaze at the robot between responses, and fidgeting; an
        event still going on ends at ``t``. Valid or not: judging is the observer's business."""
        plan = self.plan
        events: list[tuple[str, float, float]] = []
        response = None
        if self.response_start is not None and self.response_start < t:
            response = (self.response_start, min(self.response_end, t))
            events.extend((modality, *response) for modality in plan.modalities)
        if plan.modalities == ("gaze",):
            looking = [(0.0, t)]
        elif not plan.compliant and plan.non_compliant_style == "look_away":
            looking = []
        else:
            # Even glance periods are spent looking at the robot (see ``state``).
            bounds = np.concatenate([[0.0], self._glances])
            looking = [(float(bounds[k]), float(min(bounds[k + 1], t)))
                       for k in range(0, len(bounds) - 1, 2) if bounds[k] < t]
        for start, end in looking:
            if response is None:
                events.append(("gaze", start, end))
                continue
            # While responding the participant looks at the robot only if gaze is in the response.
            for piece in ((start, min(end, response[0])), (max(start, response[1]), end)):
                if piece[1] > piece[0]:
                    events.append(("gaze", *piece))
        if not plan.compliant and plan.non_compliant_style == "fidget":
            events.append(("fidgeting", 0.0, t))
        events.extend(("fidgeting", bout.start_s, min(bout.start_s + bout.duration_s, t))
                      for bout in self.fidget_bouts if bout.start_s < t)
        return sorted(events, key=lambda e: (e[1], e[0]))

    def hand_offsets(self, t: float) -> dict[str, float]:
        """The fidgeting bouts' joint offsets at ``t``, by joint (``left_elbow``, ...): none on an
        arm that is waving, so that a fidget never changes a gesture."""
        offsets: dict[str, float] = {}
        waving = self.participant.wave_arm if self.responding(t) and "gesture" in self.plan.modalities else None
        for bout in self.fidget_bouts:
            if bout.arm != waving:
                for joint, offset in bout.offsets(t).items():
                    offsets[f"{bout.arm}_{joint}"] = offsets.get(f"{bout.arm}_{joint}", 0.0) + offset
        return offsets

    def _glance_index(self, t: float) -> int:
        return int(np.searchsorted(self._glances, t))


@dataclass
class Operator:
    """The demonstrator: a human operator's policy for when to prompt, reward or abort.

    After each ``sd`` or ``prompt`` it waits up to ``wait_s`` for a valid response; when it has
    seen one end it pauses ``reward_pause_s`` and rewards. Its waits and pauses vary the way a
    person's do, drawn afresh for every decision.
    """

    max_prompts: int
    rng: np.random.Generator
    wait_range_s: tuple[float, float] = (4.0, 5.5)
    reward_pause_range_s: tuple[float, float] = (0.4, 1.2)
    start_pause_range_s: tuple[float, float] = (0.5, 1.5)
    prompts_given: int = 0
    waiting_since: float | None = None
    wait_s: float = 0.0
    response_seen_end: float | None = None
    pause_s: float = 0.0
    done: bool = False
    history: list[str] = field(default_factory=list)

    def first_action_time(self) -> float:
        return float(self.rng.uniform(*self.start_pause_range_s))

    def action_ended(self, action: str, t: float) -> None:
        if action in ("reward", "abort"):
            self.done = True
            return
        self.waiting_since = t
        self.wait_s = float(self.rng.uniform(*self.wait_range_s))

    def decide(self, t: float, valid_response_seen: bool, response_over: bool) -> str | None:
        """The next action at time ``t`` (None: keep waiting), given what was seen of the participant."""
        if self.done or self.waiting_since is None:
            return None
        if valid_response_seen:
            if not response_over:
                return None
            if self.response_seen_end is None:
                self.response_seen_end = t
                self.pause_s = float(self.rng.uniform(*self.reward_pause_range_s))
            if t - self.response_seen_end >= self.pause_s:
                return self._act("reward")
            return None
        if t - self.waiting_since < self.wait_s:
            return None
        if self.prompts_given < self.max_prompts:
            self.prompts_given += 1
            return self._act("prompt")
        return self._act("abort")

    def _act(self, action: str) -> str:
        self.waiting_since = None
        self.history.append(action)
        return action
