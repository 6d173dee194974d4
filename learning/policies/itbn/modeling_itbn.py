"""ITBN-RM, TR-LfD's temporal reasoning model, and its policy selection (the paper's Algorithm 1).

The reasoning model is ``<S_n, T_n, S_t>``: start nodes S_n (events that begin a demonstration),
terminal nodes T_n (events that end every demonstration they are in) and the state
``S_t = <O_a, T_a, a_{t-1}, w>``: the open list O_a of events that have not happened, the times
T_a of those that have, the last event a_{t-1}, and the wait w granted after it.

Algorithm 1 as implemented here, one observation window at a time (``ItbnPolicy.step``):

1. With no event yet, perform the most probable robot start node.
2. A HUMAN window extends a person's event in progress; ``human_detection_windows`` consecutive
   HUMAN windows make a new one: the open human event with the highest posterior (at least
   ``decision_threshold``) given the ITBN, the relations of its interval to T_a and the HUMAN
   observation. A lone spurious HUMAN window only holds the robot back for one window.
3. When the robot is idle, no person is seen, and the wait w after a_{t-1} has passed, the robot's
   turn comes: the open robot event with the highest posterior given a ROBOT observation, if it
   reaches the threshold, is performed now (ours: among equal posteriors, the one the
   demonstrators most often performed next). Otherwise the robot keeps waiting.
4. A terminal node ends the session.

Waits are learned: the wait after an event is a quantile of the demonstrators' gaps between that
event and the robot action that came next. A candidate event must also fit the temporal
constraint network of the demonstrations: its relation to each past event must be (within
``relation_tolerance_steps`` neighbourhood steps) one the demonstrations show, and no open event
that always came before it may still be open.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import subprocess
from collections import defaultdict
from collections.abc import Callable
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic, write_text_atomic
from formats.errors import ModelError
from formats.jsonfile import read_json_object
from learning.demonstrations import Episode, episode_events, event_label
from learning.intervals import inverse, nearest_relation, relation
from learning.itbn import Itbn
from learning.itbn_tables import check_itbn_json, relation_node
from learning.itbn_inference import make_inference
from learning.observations import HUMAN, NULL, ROBOT
from learning.policies.itbn.configuration_itbn import ItbnConfig
from learning.policies.pretrained import Decision, ObservationWindow, Policy, PolicySnapshot, TrainingData

__all__ = ["ItbnPolicy", "ItbnReasoningModel", "ReasoningState", "Decision", "ObservationWindow", "NULL"]
MODEL_FORMAT = "tlfd-itbn-rm"
MODEL_VERSION = 1


@dataclass
class ReasoningState:
    """S_t = <O_a, T_a, a_{t-1}, w>, and the bookkeeping the window stream needs."""

    open_events: list[str]  # O_a
    event_times: dict[str, tuple[float, float]] = field(default_factory=dict)  # T_a
    last_event: str | None = None  # a_{t-1}
    wait_s: float | None = None  # w
    relations: dict[str, str] = field(default_factory=dict)  # relation nodes between occurred events
    last_robot_action: str | None = None
    robot_busy: bool = False
    robot_seen_end: float | None = None  # end of the ROBOT windows of the action in progress
    human_run: int = 0
    human_run_first_end: float | None = None
    finished: bool = False


def learn_waits(episodes: Sequence[Episode], actors: dict[str, str], events: Sequence[str],
                quantile: float) -> dict[str, float]:
    """The wait after each event: the ``quantile`` of the gaps between it and the robot's next action.

    Events never directly followed by a robot action get the quantile of all such gaps; terminal
    events need none but get one too, for completeness.
    """
    gaps: dict[str, list[float]] = defaultdict(list)
    for episode in episodes:
        named = episode_events(episode)
        for (a, segment_a), (b, segment_b) in zip(named, named[1:]):
            if actors[event_label(b)] == "robot":
                gaps[a].append(segment_b.start_s - segment_a.end_s)
    every_gap = [g for values in gaps.values() for g in values]
    fallback = float(np.quantile(every_gap, quantile)) if every_gap else 0.0
    return {e: max(0.0, float(np.quantile(gaps[e], quantile)) if gaps[e] else fallback) for e in events}


def median_durations(episodes: Sequence[Episode], events: Sequence[str]) -> dict[str, float]:
    """The median duration of each event in the demonstrations."""
    durations: dict[str, list[float]] = defaultdict(list)
    for episode in episodes:
        for name, segment in episode_events(episode):
            durations[name].append(segment.end_s - segment.start_s)
    return {e: float(np.median(durations[e])) for e in events if durations[e]}


@dataclass
class ItbnReasoningModel:
    """ITBN-RM <S_n, T_n, S_t>: the ITBN, start and terminal nodes, learned waits and durations."""

    task: str
    itbn: Itbn
    start_nodes: tuple[str, ...]
    terminal_nodes: tuple[str, ...]
    waits_s: dict[str, float]
    durations_s: dict[str, float]
    config: ItbnConfig
    training: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def learn(cls, task: str, episodes: Sequence[Episode], actors: dict[str, str], labels: Sequence[str],
              config: ItbnConfig, training: dict[str, Any] | None = None) -> "ItbnReasoningModel":
        """Learn the ITBN and the waits from labelled demonstrations."""
        itbn = Itbn.learn(episodes, actors, labels, config)
        return cls(
            task=task, itbn=itbn,
            start_nodes=tuple(itbn.stats.start_nodes()), terminal_nodes=tuple(itbn.stats.terminal_nodes()),
            waits_s=learn_waits(episodes, actors, itbn.events, config.wait_quantile),
            durations_s=median_durations(episodes, itbn.events),
            config=config, training=dict(training or {}),
        )

    def describe(self) -> str:
        """The learned model in words: structure, start and terminal nodes, waits, split."""
        training = self.training
        lines = [
            f"task {self.task}: trained on {training.get('train_episodes')} episodes of "
            f"{len(training.get('train_groups', []))} {training.get('split_key')} group(s); held out: "
            f"{', '.join(training.get('test_groups', []))}",
            self.itbn.describe(),
            f"start nodes: {', '.join(self.start_nodes)}; terminal nodes: {', '.join(self.terminal_nodes)}",
            "waits after each event (s): " + ", ".join(
                f"{e} {self.waits_s[e]:.2f}" for e in self.itbn.events if e not in self.terminal_nodes),
        ]
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": MODEL_FORMAT, "version": MODEL_VERSION, "task": self.task,
            "start_nodes": list(self.start_nodes), "terminal_nodes": list(self.terminal_nodes),
            "waits_s": self.waits_s, "durations_s": self.durations_s,
            "training": self.training, "itbn": self.itbn.to_json(),
        }

    def save(self, model_dir: Path) -> Path:
        """Write ``model.json`` and ``config.json`` into ``model_dir`` (atomically); returns the folder."""
        model_dir = Path(model_dir)
        write_json_atomic(model_dir / "model.json", self.to_json())
        self.config.save(model_dir / "config.json")
        return model_dir

    @classmethod
    def load(cls, model_dir: Path) -> "ItbnReasoningModel":
        model_dir = Path(model_dir)
        if not model_dir.is_dir():
            raise ModelError(f"{model_dir}: no such model directory")
        path = model_dir / "model.json"
        data = read_json_object(path, ModelError, hint="train a model with `tlfd train`")
        if data.get("format") != MODEL_FORMAT:
            raise ModelError(f"{path}: field 'format' must be '{MODEL_FORMAT}'")
        if data.get("version") != MODEL_VERSION:
            raise ModelError(f"{path}: field 'version' is {data.get('version')!r}; this reader knows {MODEL_VERSION}")
        config = ItbnConfig.load(model_dir / "config.json")
        problems = check_model_json(data, str(path))
        if problems:
            more = f" (and {len(problems) - 1} more: tlfd validate {model_dir})" if len(problems) > 1 else ""
            raise ModelError(problems[0] + more)
        try:
            return cls(
                task=str(data["task"]), itbn=Itbn.from_json(data["itbn"], source=str(path)),
                start_nodes=tuple(data["start_nodes"]), terminal_nodes=tuple(data["terminal_nodes"]),
                waits_s={k: float(v) for k, v in data["waits_s"].items()},
                durations_s={k: float(v) for k, v in data["durations_s"].items()},
                config=config, training=dict(data.get("training", {})),
            )
        except KeyError as exc:
            raise ModelError(f"{path}: missing field {exc}") from None


def check_model_json(data: dict[str, Any], source: str) -> list[str]:
    """Every problem of an ITBN-RM's ``model.json``: its fields, its waits and durations, its
    nodes, and its network (:func:`learning.itbn.check_itbn_json`), each naming the field."""
    problems = []
    for name, kind in (("task", str), ("start_nodes", list), ("terminal_nodes", list), ("waits_s", dict),
                       ("durations_s", dict), ("itbn", dict)):
        if not isinstance(data.get(name), kind):
            kind_name = {list: "a list", dict: "an object", str: "a string"}[kind]
            problems.append(f"{source}: field '{name}' is missing or not {kind_name}")
    if problems:
        return problems
    problems += check_itbn_json(data["itbn"], source)
    statistics = data["itbn"].get("statistics")
    events = statistics.get("events", []) if isinstance(statistics, dict) else []
    for name in ("waits_s", "durations_s"):
        for event, value in data[name].items():
            if event not in events:
                problems.append(f"{source}: field '{name}' names {event!r}, not an event of the network")
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                problems.append(f"{source}: field '{name}' of {event!r} must be a number >= 0 (seconds), "
                                f"got {value!r}")
    for name in ("start_nodes", "terminal_nodes"):
        unknown = [e for e in data[name] if e not in events]
        if unknown:
            problems.append(f"{source}: field '{name}' names {unknown}, not events of the network")
    return problems


def format_state(t: float, state: ReasoningState, wait_left_s: float | None) -> str:
    """The ITBN-RM state S_t as a short markdown document."""
    times = ", ".join(f"{event} [{start:.2f}, {end:.2f}]" for event, (start, end) in state.event_times.items())
    wait = "robot busy" if wait_left_s is None else f"{wait_left_s:.2f} s"
    return (f"**t = {t:.2f} s**\n\n"
            f"- open list O_a: {', '.join(state.open_events) or '(empty)'}\n"
            f"- event times T_a: {times or '(none yet)'}\n"
            f"- last event a_t-1: {state.last_event or '(none)'}\n"
            f"- wait left w: {wait}\n")


def render_png(dot_path: Path) -> Path | None:
    """Render a DOT file to PNG with graphviz when its ``dot`` program is installed."""
    dot = shutil.which("dot")
    if dot is None:
        return None
    png = dot_path.with_suffix(".png")
    tmp = png.with_name(f".{png.name}.tmp")
    subprocess.run([dot, "-Tpng", str(dot_path), "-o", str(tmp)], check=True, capture_output=True)
    os.replace(tmp, png)
    return png


class ItbnPolicy(Policy):
    """Algorithm 1 of TR-LfD over a stream of observation windows.

    ``action_end`` says how the policy learns that its own action ended: ``"observed"`` (the
    paper's way: when the windows stop showing ROBOT) or ``"reported"`` (the executor calls
    ``action_finished``). ``inference`` is ``"fast"`` (compiled tables) or ``"pgmpy"``.
    """

    type = "itbn"

    def __init__(self, model: ItbnReasoningModel, inference: str = "fast", action_end: str = "observed"):
        super().__init__(action_end)
        self.model = model
        self.config = model.config
        self.inference = make_inference(model.itbn, inference)
        self.reset()

    # -- the Policy contract -------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self.model.task

    @property
    def training(self) -> dict[str, Any]:
        return self.model.training

    def demonstrated_repeats(self, label: str) -> int:
        """The model's events of ``label`` (``prompt``, ``prompt#2``, ...)."""
        return sum(event_label(e) == label for e in self.model.itbn.events)

    @classmethod
    def from_pretrained(cls, model_dir: Path, inference: str = "fast", action_end: str = "observed") -> "ItbnPolicy":
        return cls(ItbnReasoningModel.load(Path(model_dir)), inference=inference, action_end=action_end)

    @classmethod
    def check(cls, model_dir: Path) -> list[str]:
        """Every problem of ``model.json`` (fields, waits, nodes, network) and of ``config.json``."""
        model_dir = Path(model_dir)
        problems = []
        try:
            ItbnConfig.load(model_dir / "config.json")
        except ModelError as error:
            problems.append(str(error))
        try:
            data = read_json_object(model_dir / "model.json", ModelError)
        except ModelError as error:
            return problems + [str(error)]
        found = check_model_json(data, str(model_dir / "model.json"))
        if not problems and not found:
            found = super().check(model_dir)  # what only loading finds (pgmpy's own model check)
        return problems + found

    @classmethod
    def default_config(cls) -> ItbnConfig:
        return ItbnConfig()

    @classmethod
    def load_config(cls, path: Path) -> ItbnConfig:
        return ItbnConfig.load(path)

    @classmethod
    def train(cls, data: TrainingData, out_dir: Path, config: ItbnConfig | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        """Learn an ITBN-RM from ``data.train``; save ``model.json``, ``config.json`` and the structure."""
        config = dataclasses.replace(config or ItbnConfig(), fps=data.dataset.fps)
        dataset = data.dataset
        model = ItbnReasoningModel.learn(dataset.task, data.train, dataset.actors, dataset.labels, config, data.info)
        out = model.save(Path(out_dir))
        dot_path = out / "structure.dot"
        write_text_atomic(dot_path, model.itbn.to_dot())
        summary = model.describe()
        write_text_atomic(out / "structure.txt", summary + "\n")
        png = render_png(dot_path)
        if report is not None:
            report(summary)
            report(f"model: {out / 'model.json'}; structure: {png or dot_path}")
        return out

    def snapshot(self, t: float) -> PolicySnapshot:
        """The state S_t at ``t`` and the posterior of every open robot event, were it started at ``t``."""
        state, model = self.state, self.model
        occurred = frozenset(state.event_times)
        candidates = {}
        for event in state.open_events:
            if model.itbn.actors[event] != "robot":
                continue
            interval = (t, t + model.durations_s.get(event, 0.0))
            # The same admissibility and query as the policy's own choice (_act).
            relations = self._admissible_relations(event, interval)
            candidates[event] = 0.0 if relations is None else \
                float(self.inference.posterior(event, occurred, relations, ROBOT))
        wait_left = None
        if state.last_event is not None and not state.robot_busy:
            wait_left = max(0.0, (state.wait_s or 0.0) - (t - state.event_times[state.last_event][1]))
        return PolicySnapshot(t, candidates, {} if wait_left is None else {"wait_left_s": wait_left},
                              format_state(t, state, wait_left))

    def reset(self) -> None:
        """Start a new session."""
        self.state = ReasoningState(open_events=list(self.model.itbn.events))
        self.decisions: list[Decision] = []

    @property
    def finished(self) -> bool:
        return self.state.finished

    # -- window geometry: where a segment seen in windows begins and ends ------------------------
    def _seen_start(self, first_window_end: float) -> float:
        # The first window to show a segment overlaps it by at least the minimum, the one before
        # did not: the segment began within a stride; take the middle.
        c = self.config
        return first_window_end - (c.window_min_overlap_frames + c.stride_frames / 2) / c.fps

    def _seen_end(self, last_window_end: float) -> float:
        c = self.config
        return last_window_end - (c.window_frames - c.window_min_overlap_frames - c.stride_frames / 2) / c.fps

    # -- the executor's side -------------------------------------------------------------------
    def action_finished(self, end_s: float) -> None:
        """The robot's last action ended at ``end_s`` (heeded with ``action_end="reported"``)."""
        state = self.state
        if self.action_end != "reported" or not state.robot_busy or state.last_robot_action is None:
            return
        start, _ = state.event_times[state.last_robot_action]
        state.event_times[state.last_robot_action] = (start, max(start, end_s))
        state.robot_busy = False

    # -- Algorithm 1 ---------------------------------------------------------------------------
    def step(self, window: ObservationWindow) -> str | None:
        """Take one observation window; returns the robot action to start now, or None."""
        state = self.state
        if state.finished:
            return None
        t = window.end_s
        self._follow_robot_action(window)
        human_seen = window.observation == HUMAN
        if human_seen:
            state.human_run += 1
            if state.human_run == 1:
                state.human_run_first_end = t
        else:
            state.human_run = 0

        # Step 1: begin with a start node.
        if state.last_event is None:
            starts = [e for e in self.model.start_nodes if self._actor(e) == "robot"]
            if starts:
                return self._act(starts, t)

        # Step 2: a person's event: extend the one in progress, or detect a new one.
        if human_seen and state.last_event is not None and self._actor(state.last_event) == "human":
            start, _ = state.event_times[state.last_event]
            state.event_times[state.last_event] = (start, max(start, self._seen_end(t)))
            return None
        if human_seen and state.human_run >= self.config.human_detection_windows:
            first = state.human_run_first_end if state.human_run_first_end is not None else t
            interval = (self._seen_start(first), max(self._seen_start(first), self._seen_end(t)))
            candidates = [e for e in state.open_events if self._actor(e) == "human"]
            chosen = self._choose(candidates, interval, HUMAN)
            if chosen is not None:
                self._record(*chosen, interval, "detection", t)
            return None

        # Steps 3-4: the robot's turn once it is idle, nobody is seen, and the wait has passed; a
        # terminal node ends the session (in _record).
        if state.robot_busy or state.human_run > 0 or state.last_event is None:
            return None
        if t - state.event_times[state.last_event][1] < (state.wait_s or 0.0):
            return None
        candidates = [e for e in state.open_events if self._actor(e) == "robot"]
        return self._act(candidates, t)

    def _succession_count(self, event: str) -> int:
        """How many demonstrations performed ``event`` right after the last event (or first)."""
        stats, last = self.model.itbn.stats, self.state.last_event
        if last is None:
            return stats.first_counts.get(event, 0)
        return stats.follow_counts.get((last, event), 0)

    def _actor(self, event: str) -> str:
        return self.model.itbn.actors[event]

    def _follow_robot_action(self, window: ObservationWindow) -> None:
        state = self.state
        if not state.robot_busy or self.action_end != "observed":
            return
        action = state.last_robot_action
        start, _ = state.event_times[action]
        if window.observation == ROBOT:
            state.robot_seen_end = self._seen_end(window.end_s)
            return
        # The ROBOT windows ended; without any, the action lasted as long as in the demonstrations.
        end = state.robot_seen_end
        if end is None:
            end = start + self.model.durations_s.get(action, 0.0)
        state.event_times[action] = (start, max(start, end))
        state.robot_busy = False

    def _act(self, candidates: list[str], t: float) -> str | None:
        """Start the best robot candidate now, if one reaches the threshold.

        Candidates of equal posterior (tea's sub-tasks that the demonstrations leave unordered all
        reach 1) go to the one the demonstrators most often performed right after the last event
        (or first, at the start), then to the first in label order: the policy follows the
        demonstrated habits, not the order in which the labels happen to be listed."""
        best, best_interval, best_habit = None, None, -1
        for event in candidates:
            interval = (t, t + self.model.durations_s.get(event, 0.0))
            chosen = self._choose([event], interval, ROBOT)
            if chosen is None:
                continue
            habit = self._succession_count(event)
            if best is None or chosen[1] > best[1] + 1e-9 or (abs(chosen[1] - best[1]) <= 1e-9 and habit > best_habit):
                best, best_interval, best_habit = chosen, interval, habit
        if best is None:
            return None
        event = best[0]
        self._record(*best, best_interval, "action", t)
        self.state.robot_busy = True
        self.state.robot_seen_end = None
        self.state.last_robot_action = event
        return event_label(event)

    def _choose(self, candidates: list[str], interval: tuple[float, float],
                observation: str) -> tuple[str, float, dict[str, str]] | None:
        """(event, posterior, relation evidence) of the candidate with the highest posterior at or
        above the threshold (the first on ties), or None."""
        best = None
        occurred = frozenset(self.state.event_times)
        for event in candidates:
            relations = self._admissible_relations(event, interval)
            if relations is None:
                continue
            posterior = self.inference.posterior(event, occurred, relations, observation)
            if posterior >= self.config.decision_threshold and (best is None or posterior > best[1]):
                best = (event, posterior, relations)
        return best

    def _admissible_relations(self, event: str, interval: tuple[float, float]) -> dict[str, str] | None:
        """Relation evidence for ``event`` over ``interval``, or None where the temporal constraint
        network of the demonstrations rules it out."""
        stats, edges = self.model.itbn.stats, self.model.itbn.edges
        tolerance, eps = self.config.relation_tolerance_steps, self.config.eps
        relations = dict(self.state.relations)
        for past, past_interval in self.state.event_times.items():
            if stats.pair_counts.get((past, event), 0) == 0:
                return None
            code = relation(past_interval, interval, eps)
            forward = nearest_relation(code, stats.relation_set(past, event), tolerance)
            if forward is None:
                return None
            if (past, event) in edges:
                relations[relation_node(past, event)] = forward
            if (event, past) in edges:
                relations[relation_node(event, past)] = inverse(forward)
        for other in self.state.open_events:
            if other != event and not stats.may_come_before(event, other):
                return None
        return relations

    def _record(self, event: str, posterior: float, relations: dict[str, str], interval: tuple[float, float],
                kind: str, t: float) -> None:
        state = self.state
        state.relations = relations
        state.event_times[event] = interval
        state.open_events.remove(event)
        state.last_event = event
        state.wait_s = self.model.waits_s.get(event, 0.0)
        self.decisions.append(Decision(t, event, kind, posterior))
        if event in self.model.terminal_nodes:
            state.finished = True
