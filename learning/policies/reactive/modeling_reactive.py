"""The reactive policy: the demonstrations' next action, without temporal reasoning (an ablation).

What it learns is a table: after the robot's k-th ``label``, with or without a person's event
before the robot acted again, which action the demonstrators took next (or none: the session
ended). What it does with it: the first robot action of the table; then, once its action is over,
the row "with a person's event" as soon as one window is HUMAN, or the row "without" after a
fixed wait (:class:`ReactiveConfig`). It does not reason about how long an event lasts, what it
may follow, or how long the demonstrators waited: the part of TR-LfD that the paper says
absorbs perception's errors. One HUMAN window, right or wrong, is enough for it.

On disk: ``config.json`` (``"type": "reactive"``) and ``model.json`` (the table, the repeats,
the training split).
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from formats.atomic import write_json_atomic
from formats.errors import ModelError
from formats.jsonfile import read_json_object
from learning.demonstrations import Episode, event_name
from learning.observations import HUMAN, ROBOT
from learning.policies.reactive.configuration_reactive import ReactiveConfig
from learning.policies.pretrained import Decision, ObservationWindow, Policy, PolicySnapshot, TrainingData

FORMAT = "tlfd-reactive"
VERSION = 1
END = ""  # the table's "no next action": the session is over


def state_key(label: str, occurrence: int, person_acted: bool) -> str:
    return f"{event_name(label, occurrence)}|{'human' if person_acted else 'none'}"


def learn_table(episodes: Sequence[Episode], actors: dict[str, str]) -> tuple[str, dict[str, str], dict[str, int]]:
    """The first robot action, the next-action table and each label's most repeats in an episode.

    The table's choice in each state is the demonstrators' most frequent one (ties: the name first
    in alphabetical order, END before any action)."""
    first: Counter[str] = Counter()
    table: dict[str, Counter[str]] = {}
    repeats: Counter[str] = Counter()
    for episode in episodes:
        segments = sorted(episode.segments, key=lambda s: (s.start_s, s.end_s))
        robot = [s for s in segments if actors.get(s.label) == "robot"]
        human_starts = [s.start_s for s in segments if actors.get(s.label) == "human"]
        if not robot:
            continue
        first[robot[0].label] += 1
        seen: Counter[str] = Counter()
        for k, action in enumerate(robot):
            seen[action.label] += 1
            repeats[action.label] = max(repeats[action.label], seen[action.label])
            following = robot[k + 1] if k + 1 < len(robot) else None
            until = following.start_s if following is not None else float("inf")
            acted = any(action.start_s <= t < until for t in human_starts)
            key = state_key(action.label, seen[action.label], acted)
            table.setdefault(key, Counter())[following.label if following is not None else END] += 1
    if not first:
        raise ModelError("the reactive policy needs demonstrations with robot actions")

    def most_common(counts: Counter[str]) -> str:
        return sorted(counts.items(), key=lambda item: (-item[1], item[0]))[0][0]

    return most_common(first), {key: most_common(counts) for key, counts in sorted(table.items())}, dict(repeats)


class ReactivePolicy(Policy):
    """The reactive ablation over a stream of observation windows (see the module docstring)."""

    type = "reactive"

    def __init__(self, config: ReactiveConfig, model: dict[str, Any], action_end: str = "observed"):
        super().__init__(action_end)
        self.config, self.model = config, model
        self.reset()

    # -- the Policy contract -------------------------------------------------------------------
    @property
    def task(self) -> str:
        return self.model["task"]

    @property
    def training(self) -> dict[str, Any]:
        return self.model["training"]

    def demonstrated_repeats(self, label: str) -> int:
        return int(self.model["repeats"].get(label, 0))

    def reset(self) -> None:
        self.decisions: list[Decision] = []
        self.counts: Counter[str] = Counter()
        self.last: str | None = None  # the robot's last action
        self.busy = False
        self.started_at = self.ended_at = 0.0
        self._finished = False

    @property
    def finished(self) -> bool:
        return self._finished

    def action_finished(self, end_s: float) -> None:
        if self.action_end == "reported" and self.busy:
            self.busy, self.ended_at = False, max(self.started_at, end_s)

    def step(self, window: ObservationWindow) -> str | None:
        if self._finished:
            return None
        t = window.end_s
        if self.last is None:
            return self._act(self.model["first"], t)
        if self.busy:
            # Observed ends: the first window after the action began that does not show the robot.
            if self.action_end == "observed" and window.observation != ROBOT and window.start_s > self.started_at:
                self.busy, self.ended_at = False, window.start_s
            return None
        if window.end_s <= self.ended_at:
            return None
        if window.observation == HUMAN:
            self.decisions.append(Decision(t, "human", "detection", 1.0))
            return self._act(self._next(True), t)
        if t - self.ended_at >= self.config.wait_after_action_s:
            return self._act(self._next(False), t)
        return None

    def _next(self, person_acted: bool) -> str:
        """The table's next action after the last one; the other row where this state was never seen."""
        table = self.model["table"]
        for acted in (person_acted, not person_acted):
            key = state_key(self.last, self.counts[self.last], acted)
            if key in table:
                return table[key]
        return END

    def _act(self, label: str, t: float) -> str | None:
        if label == END:
            self._finished = True
            return None
        self.counts[label] += 1
        self.last, self.busy, self.started_at = label, True, t
        self.decisions.append(Decision(t, event_name(label, self.counts[label]), "action", 1.0))
        if not any(key.startswith(f"{event_name(label, self.counts[label])}|") for key in self.model["table"]):
            self._finished = True  # the demonstrations never went on after this action
        return label

    def snapshot(self, t: float) -> PolicySnapshot:
        waited = None if self.busy or self.last is None else max(0.0, t - self.ended_at)
        scalars = {} if waited is None else {"wait_left_s": max(0.0, self.config.wait_after_action_s - waited)}
        candidates = {} if self.last is None or self.busy else \
            {name: 1.0 for name in {self._next(True), self._next(False)} if name != END}
        text = (f"**t = {t:.2f} s** · last action: {self.last or '—'} · "
                f"{'acting' if self.busy else 'waiting'} (reactive: no temporal reasoning)")
        return PolicySnapshot(t, candidates, scalars, text)

    # -- on disk ---------------------------------------------------------------------------------
    @classmethod
    def from_pretrained(cls, model_dir: Path, action_end: str = "observed", **_: Any) -> "ReactivePolicy":
        model_dir = Path(model_dir)
        config = ReactiveConfig.load(model_dir / "config.json")
        path = model_dir / "model.json"
        model = read_json_object(path, ModelError, hint="train with `tlfd train --policy reactive`")
        problems = check_model_json(model, str(path))
        if problems:
            raise ModelError(problems[0])
        return cls(config, model, action_end=action_end)

    @classmethod
    def default_config(cls) -> ReactiveConfig:
        return ReactiveConfig()

    @classmethod
    def load_config(cls, path: Path) -> ReactiveConfig:
        return ReactiveConfig.load(path)

    @classmethod
    def train(cls, data: TrainingData, out_dir: Path, config: ReactiveConfig | None = None,
              report: Callable[[str], None] | None = None) -> Path:
        config = dataclasses.replace(config or ReactiveConfig(), fps=data.dataset.fps)
        first, table, repeats = learn_table(data.train, data.dataset.actors)
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        config.save(out / "config.json")
        write_json_atomic(out / "model.json", {"format": FORMAT, "version": VERSION, "task": data.dataset.task,
                                               "first": first, "table": table, "repeats": repeats,
                                               "training": data.info})
        if report is not None:
            report(f"reactive policy: first {first}; " + "; ".join(f"{k} -> {v or 'end'}" for k, v in table.items()))
        return out


def check_model_json(data: dict[str, Any], source: str) -> list[str]:
    """Every problem of a reactive ``model.json``."""
    problems = []
    if data.get("format") != FORMAT or data.get("version") != VERSION:
        problems.append(f"{source}: expected format '{FORMAT}' version {VERSION}")
    for name, kind in (("task", str), ("first", str), ("table", dict), ("repeats", dict), ("training", dict)):
        if not isinstance(data.get(name), kind):
            problems.append(f"{source}: field '{name}' must be {'an object' if kind is dict else 'a string'}")
    if isinstance(data.get("table"), dict) and not all(isinstance(v, str) for v in data["table"].values()):
        problems.append(f"{source}: every entry of 'table' must be an action name or ''")
    return problems
