"""Greeting rollouts: the learned policy runs the intervention with a simulated participant.

The world is the demonstrations' :class:`~sim.tasks.greeting.session.GreetingWorld`; here the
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

import argparse
import dataclasses
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from learning.perception.window import DepthPerceptionWindow, PerceptionWindow
from learning.policies.pretrained import PretrainedPolicy
from execution.blueprints import RolloutRecorder
from execution.commands.arguments import non_negative_int, positive_int
from execution.perception_env import WAIT, PerceptionEnv
from execution.observers import GroundTruth, TruthEvent
from execution.runtime import EpisodeHook, FrameWindows, ObserverSpec, episode_record, run_episode
from execution.tasks.base import TaskRuntime
from sim.perturb import NO_PERTURBATION, Perturbation
from sim.tasks.greeting.protocol import (
    INVALID_COMBINATIONS, MODALITIES, RESPONSE_MODALITIES, ROBOT_ACTIONS, VALID_COMBINATIONS, Participant,
    SessionPlan, is_valid_response, sample_participants,
)
from sim.tasks.greeting.audio import SAMPLE_RATE
from sim.tasks.greeting.session import GreetingConfig, GreetingWorld, RobotAction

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


def max_prompts_of(policy: PretrainedPolicy) -> int:
    """How many prompts the demonstrations allowed: the most prompts a demonstration gave."""
    return policy.demonstrated_repeats("prompt")


class GreetingSession:
    """One greeting episode as the closed loop sees it: the world filmed in windows, an executor."""

    def __init__(self, scenario: GreetingScenario, behaviour_rng: np.random.Generator,
                 layout_rng: np.random.Generator, window_frames: int, stride_frames: int,
                 width: int = 64, height: int = 48, preset: str = "fast", render: bool = True,
                 max_duration_s: float = 45.0, tail_s: float = 0.8, streams: tuple[str, ...] = (),
                 perturbation: Perturbation = NO_PERTURBATION):
        self.scenario = scenario
        # The depth camera and the head's box, filmed with each frame for a policy that asks (the DRQN).
        self.streams = streams if render else ()
        self._extra: deque[tuple[np.ndarray, tuple[int, int, int, int] | None]] = deque(maxlen=window_frames)
        self.fps = PERCEPTION_FPS
        self.config = GreetingConfig(fps=PERCEPTION_FPS, width=width, height=height, preset=preset,
                                     max_prompts=scenario.max_prompts, render=render, max_duration_s=max_duration_s)
        self.world = GreetingWorld(scenario.participant, scenario.plan, behaviour_rng, self.config, layout_rng,
                                   perturbation)
        self.windows = FrameWindows(PERCEPTION_FPS, window_frames, stride_frames)
        self.audio_samples = int(round(window_frames / PERCEPTION_FPS * SAMPLE_RATE))
        self.tail_s = tail_s
        self.labelled_human_kinds = RESPONSE_MODALITIES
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

    def next_window(self) -> PerceptionWindow:
        windows, world = self.windows, self.world
        while True:
            t = windows.next_frame_time()
            world.advance(max(0.0, t - world.t))
            frame = world.render() if self.config.render else None
            if self.streams:
                box = world.head_box()
                self._extra.append((world.render_depth(), box if box[2] > box[0] else None))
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
        window = windows.window(audio, SAMPLE_RATE)
        if not self.streams:
            return window
        return DepthPerceptionWindow(**vars(window), depth=np.stack([d for d, _ in self._extra]),
                                     head_boxes=tuple(b for _, b in self._extra))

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

    def truth(self) -> GroundTruth:
        """Who did what when, up to now: the robot's actions and everything the participant did
        (gaze, gesture, speech, fidgeting), valid as a response or not."""
        t = self.world.t
        events = [TruthEvent("robot", a.label, a.start_s, a.end_s) for a in self.world.actions]
        events += [TruthEvent("human", kind, start, end) for kind, start, end in self.world.behaviour.events(t)]
        return GroundTruth(t, tuple(events))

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


def run_greeting_episode(policy: PretrainedPolicy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                         width: int = 64, height: int = 48, preset: str = "fast", render: bool = True,
                         hooks: Sequence[EpisodeHook] = (), max_duration_s: float | None = None,
                         perturbation: Perturbation = NO_PERTURBATION) -> dict[str, Any]:
    """One greeting rollout under ``policy``; returns its ``per_episode`` record.

    ``seed_seq`` gives the participant, the world's and the observer's randomness (four streams).
    """
    identity_seq, behaviour_seq, layout_seq, observer_seq = seed_seq.spawn(4)
    scenario = GreetingScenario.draw(index, np.random.default_rng(identity_seq), max_prompts_of(policy))
    spec = policy.windows
    session = GreetingSession(scenario, np.random.default_rng(behaviour_seq), np.random.default_rng(layout_seq),
                              spec.window_frames, spec.stride_frames, width, height, preset, render,
                              **({} if max_duration_s is None else {"max_duration_s": max_duration_s}),
                              streams=policy.perception_streams, perturbation=perturbation)
    trace, failure = run_episode(session, policy, observer, np.random.default_rng(observer_seq), hooks)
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


def table_i(per_episode: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """TR-LfD's Table I: the share of successful rollouts for each combination of responses."""
    rows = []
    for modalities in TABLE_I_RESPONSES:
        name = response_name(modalities)
        episodes = [e for e in per_episode if e["response"] == name]
        successes = sum(e["success"] for e in episodes)
        rows.append({"response": name, **{m: m in modalities for m in MODALITIES},
                     "valid": is_valid_response(modalities), "episodes": len(episodes), "successes": successes,
                     "accuracy": successes / len(episodes) if episodes else None})
    return rows


def format_table_i(rows: list[dict[str, Any]]) -> str:
    lines = [f"  {'gaze':<5} {'gesture':<8} {'speech':<7} {'episodes':>8} {'accuracy':>9}"]
    for row in rows:
        mark = lambda m: "x" if row[m] else "-"  # noqa: E731
        accuracy = "n/a" if row["accuracy"] is None else f"{100 * row['accuracy']:.1f}%"
        lines.append(f"  {mark('gaze'):<5} {mark('gesture'):<8} {mark('speech'):<7} {row['episodes']:>8} {accuracy:>9}")
    return "\n".join(lines)


class GreetingRecorder(RolloutRecorder):
    """A greeting rollout: adds the robot's actions and the participant's response as lanes, and,
    with learned perception, each modality's class probabilities beside the fused observation."""

    def observer_scores(self, window: PerceptionWindow, scores: dict[str, float]) -> None:
        for name, value in scores.items():
            self.recorder.scalar(window.end_s, f"perception/{name}", value)

    def finish(self, session: GreetingSession) -> None:
        self.lane("timeline/robot", [(a.label, a.start_s, a.end_s) for a in session.world.actions])
        response = session.response()
        if response is not None and response[0] < session.world.t:
            name = "+".join(session.scenario.plan.modalities)
            self.lane("timeline/participant", [(f"response ({name})", response[0], min(response[1], session.world.t))])


class GreetingEnv(PerceptionEnv):
    """The greeting intervention with a new simulated participant each episode.

    ``reset(options={"response": ("gaze", "speech")})`` picks the participant's Table I row;
    otherwise it is drawn. ``info["actions"]`` lists the robot's actions so far.
    """

    actions = (WAIT,) + ROBOT_ACTIONS
    max_duration_s = 45.0

    def __init__(self, render_mode: str | None = None, width: int = 64, height: int = 48, max_prompts: int = 1,
                 window_frames: int = 20, stride_frames: int = 7, preset: str = "fast"):
        self.max_prompts, self.preset = max_prompts, preset
        super().__init__(render_mode, width, height, PERCEPTION_FPS, window_frames, stride_frames,
                         int(round(window_frames / PERCEPTION_FPS * SAMPLE_RATE)))

    def _new_session(self, seed_seq: np.random.SeedSequence, options: dict[str, Any]) -> GreetingSession:
        identity, behaviour, layout = (np.random.default_rng(s) for s in seed_seq.spawn(3))
        if "response" in options:
            response = tuple(options["response"])
            if response not in TABLE_I_RESPONSES:
                raise ValueError(f"options['response'] must be one of {TABLE_I_RESPONSES}, got {response}")
            row = TABLE_I_RESPONSES.index(response)
        else:
            row = int(identity.integers(len(TABLE_I_RESPONSES)))
        scenario = GreetingScenario.draw(row, identity, self.max_prompts)
        return GreetingSession(scenario, behaviour, layout, self.window_frames, self.stride_frames, self.width,
                               self.height, self.preset, True, self.max_duration_s)

    def _success(self) -> bool:
        return not self.session.outcome()

    def _info(self, success: bool, ignored: bool = False) -> dict[str, Any]:
        actions = [a.label for a in self.session.world.actions]
        return {**super()._info(success, ignored), "actions": actions}


class GreetingRuntime(TaskRuntime):
    """The greeting in the closed loop: new participants, balanced over Table I's rows."""

    name = "greeting"
    perception_fps = PERCEPTION_FPS
    rollout_size = (64, 48)
    rollout_help = "the greeting intervention with new simulated participants"
    rollout_description = ("Greeting rollouts with participants not in the training data, balanced over "
                           "Table I's response combinations; prints Table I.")
    default_time_limit_s = GreetingEnv.max_duration_s
    # A step is a window of 7 frames: 100 windows cover the greeting's 45 s.
    env_id = "Greeting-v0"
    env_entry_point = "execution.tasks.greeting:GreetingEnv"
    env_max_episode_steps = 100

    def add_generate_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--participants", type=positive_int, required=True,
                            help="number of simulated participant identities; sessions are spread over them")
        parser.add_argument("--max-prompts", type=non_negative_int, default=1, help="prompts before the robot aborts (default 1)")
        parser.add_argument("--compliant-share", type=float, default=12 / 18,
                            help="share of each participant's sessions that respond (default 12/18, the study's)")
        parser.add_argument("--depth", action="store_true",
                            help="also write depth.npz (the depth camera left of the robot, millimetres, uint16) "
                                 "and head_boxes.json (the participant's head in each frame), for the DRQN")

    def generate_options(self, args: argparse.Namespace) -> dict[str, Any]:
        return {"participants": args.participants, "max_prompts": args.max_prompts,
                "compliant_share": args.compliant_share, "depth": args.depth}

    def default_generate_options(self, episodes: int) -> dict[str, Any]:
        return {"participants": min(episodes, 6)}

    def generate_summary(self, out: Path, metas: list[dict[str, Any]]) -> tuple[str, int]:
        aborted = sum(m["actions"][-1] == "abort" for m in metas)
        return f"{out}: {len(metas)} sessions ({len(metas) - aborted} rewarded, {aborted} aborted)", 0

    def run_episode(self, policy: PretrainedPolicy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int, height: int, preset: str, render: bool,
                    hooks: Sequence[EpisodeHook] = (), time_limit_s: float | None = None,
                    perturbation: Perturbation = NO_PERTURBATION) -> dict[str, Any]:
        return run_greeting_episode(policy, index, seed_seq, observer, width, height, preset, render, hooks,
                                    time_limit_s, perturbation)

    def extra_views(self, root: str) -> list[Any]:
        """With learned perception: each modality's probability of each class, window by window."""
        import rerun.blueprint as rrb

        return [rrb.TimeSeriesView(origin=f"{root}/perception/{modality}", name=f"{modality} classifier (learned)")
                for modality in ("video", "audio")]

    def recorder(self, path: Path, recording_id: str, index: int) -> GreetingRecorder:
        from sim.tasks import get_task

        return GreetingRecorder(path, recording_id, index, get_task(self.name).default_camera)

    def episode_title(self, record: dict[str, Any]) -> str:
        return f"{record['episode_ix']} {record['response']} {'✓' if record['success'] else '✗'}"

    def summarise(self, per_episode: list[dict[str, Any]]) -> dict[str, Any]:
        return {"table_i": table_i(per_episode)}

    def report(self, info: dict[str, Any], report: Callable[[str], None]) -> None:
        report("Table I, accuracy by response:\n" + format_table_i(info["table_i"]))

    def demo(self, out: Path, seed: int, workers: int, rollouts: int, report: Callable[[str], None],
             sees: bool = True) -> dict[str, Any]:
        """Sessions with sound; the ITBN-RM and (``sees``) TR-LfD's window classifiers trained from
        them; rollouts with the learned observer, and with the oracle beside them as the yardstick."""
        from execution.rollout import rollout
        from learning.evaluate import evaluate
        from learning.perception.configuration_srl import SrlConfig
        from learning.train import train_model
        from sim.tasks.greeting.dataset import generate_greeting

        sessions, participants = 12, 3
        report(f"greeting: generating {sessions} sessions with {participants} participants")
        data = out / "data" / "greeting"
        generate_greeting(data, sessions, participants=participants, seed=seed, workers=workers, width=160, height=120)
        model = train_model("greeting", data, out / "models" / "greeting", report=report,
                            perception="srl" if sees else "none",
                            perception_config=SrlConfig(epochs=3, patience=2) if sees else None)
        metrics = evaluate(model, data, observations="noisy", seed=seed, report=report)
        figures: dict[str, Any] = {"evaluate_session_accuracy": metrics["session_accuracy"]}
        observers = ("learned", "oracle") if sees else ("oracle",)
        for observer in observers:
            shown = observer == observers[0]  # the first is recorded and filmed
            info = rollout("greeting", model, rollouts * 2, out / "rollouts" / f"greeting_{observer}", seed=seed,
                           workers=workers, observer=observer, rerun_path=out / "greeting_rollouts.rrd" if shown else None,
                           video=shown, width=160, height=120, report=report)
            figures[f"rollout_pc_success_{observer}"] = info["aggregated"]["pc_success"]
        figures["recording"] = str(out / "greeting_rollouts.rrd")
        figures["videos"] = str(out / "rollouts" / f"greeting_{observers[0]}" / "videos")
        return figures


TASK = GreetingRuntime()
