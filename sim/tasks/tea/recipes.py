"""Tea recipes: which sub-tasks a cup takes, how many times each, and the order rules between them.

A recipe is data beside the task (``sim/tasks/tea/recipes/<name>.json``, format
``tlfd-tea-recipe``, version 1), or any JSON file of that format::

    {"format": "tlfd-tea-recipe", "version": 1, "name": "two_sugars",
     "description": "two spoons of sugar, each stirred in",
     "counts": {"add_sugar": 2, "stir": 2},          # every other sub-task: once
     "before": [["turn_on_oven", "*"],               # the oven on before everything else
                ["add_water", "add_sugar"],          # a bare sub-task: each of its instances
                ["add_sugar#1", "stir#1"],           # an instance: its k-th occurrence (k from 1)
                ["stir#1", "add_sugar#2"], ...]}

A recipe's **steps** are the instances of its sub-tasks: ``add_sugar#1``, ``add_sugar#2``, and for
a sub-task done once its bare name (``add_water``). A rule ``[a, b]`` says that ``a`` is done
before ``b`` starts; ``"*"`` stands for every other step, so ``["turn_on_oven", "*"]`` puts the
oven first and ``["*", "turn_off_oven"]`` last; the instances of one sub-task keep their own order
(``#1`` before ``#2``). A demonstration (or a rollout) of the recipe performs one order of its
steps that keeps every rule: ``canonical`` is the steps in the order the file lists them in its
``steps`` field (or, without one, counts expanded in the task's sub-task order), ``varied`` any of
them, drawn uniformly.

Only sub-tasks whose effect counts may repeat (:data:`COUNTABLE`: each spoonful of sugar is one
in the cup, each stir a bout of the spoon in the cup); a recipe that repeats another, names an
unknown sub-task or instance, or whose rules admit no order, is refused with one line naming the
file and the field.

``canonical`` is today's task (:mod:`sim.tasks.tea.task`): each sub-task once, its partial order.
Generating it with ``--recipe canonical`` is generating without ``--recipe``, byte for byte.

Hand-written: the orders are the linear extensions of a small partial order (nine steps at most
here), enumerated depth first in the steps' order; no library in the stack does this.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from formats.errors import UserError
from sim.tasks.tea.task import PRECEDENCE, SUBTASKS

RECIPES_DIR = Path(__file__).parent / "recipes"
FORMAT = "tlfd-tea-recipe"
VERSION = 1
CANONICAL = "canonical"
EVERY = "*"
# The sub-tasks whose effect counts (sim.tasks.tea.effects keeps each occurrence's time).
COUNTABLE = ("add_sugar", "stir")
# Orders beyond this many are not enumerated (a recipe this loose is refused, not sampled badly).
MAX_ORDERS = 200_000


def step_label(step: str) -> str:
    """The sub-task a step performs: ``add_sugar#2`` -> ``add_sugar``."""
    return step.split("#", 1)[0]


def step_name(label: str, k: int, count: int) -> str:
    """The k-th (from 1) instance of ``label`` in a recipe that has ``count`` of them."""
    return label if count == 1 else f"{label}#{k}"


@dataclass(frozen=True)
class Recipe:
    """A validated recipe: its steps in canonical order and its order rules over them."""

    name: str
    description: str
    counts: dict[str, int]  # every sub-task of SUBTASKS, in that order
    steps: tuple[str, ...]  # the canonical order
    before: tuple[tuple[str, str], ...]  # (a, b): step a ends before step b starts (expanded)
    source: str = "<built in>"

    @property
    def is_canonical(self) -> bool:
        """Whether this recipe is today's task (each sub-task once, the task's partial order)."""
        return self.steps == tuple(SUBTASKS) and set(self.before) == set(PRECEDENCE)

    @property
    def repeated(self) -> tuple[str, ...]:
        """The sub-tasks done more than once (a dataset's ``may_repeat``)."""
        return tuple(label for label in SUBTASKS if self.counts[label] > 1)

    @cached_property
    def orders(self) -> tuple[tuple[str, ...], ...]:
        """Every order of the steps that keeps the rules, depth first in the canonical order."""
        return _linear_extensions(self.steps, self.before, self.source)

    def is_allowed(self, order: tuple[str, ...] | list[str]) -> bool:
        """Whether ``order`` performs every step once and keeps every rule."""
        if sorted(order) != sorted(self.steps):
            return False
        position = {s: i for i, s in enumerate(order)}
        return all(position[a] < position[b] for a, b in self.before)

    def allowed_next(self, done: tuple[str, ...] | list[str]) -> list[str]:
        """The steps that may start once ``done`` are finished, in canonical order."""
        finished = set(done)
        return [s for s in self.steps if s not in finished
                and all(a in finished for a, b in self.before if b == s)]

    def sample_order(self, rng: np.random.Generator, mode: str = "varied") -> tuple[str, ...]:
        """``canonical``: the canonical order; ``varied``: one of the allowed orders, uniformly."""
        if mode == "canonical":
            return self.steps
        if mode != "varied":
            raise ValueError(f"unknown --order {mode!r}; expected canonical or varied")
        return self.orders[int(rng.integers(len(self.orders)))]

    def judge(self, occurrences: dict[str, list[float]]) -> tuple[bool, str]:
        """Whether the effects that happened (each sub-task's occurrence times, in the order they
        happened) make this recipe: every sub-task as many times as it asks, no more, in an order
        its rules allow. Returns (success, the reason when not)."""
        for label in SUBTASKS:
            seen = len(occurrences.get(label, []))
            if seen != self.counts[label]:
                return False, f"{label}: {seen} done, the recipe {self.name!r} asks for {self.counts[label]}"
        order = self.occurrence_order(occurrences)
        if not self.is_allowed(order):
            return False, f"the effects came in the order {' -> '.join(order)}, which {self.name!r} does not allow"
        return True, ""

    def occurrence_order(self, occurrences: dict[str, list[float]]) -> list[str]:
        """The steps as the effects happened: each occurrence named by its rank (``stir#2``)."""
        timed = sorted((t, label) for label in SUBTASKS for t in occurrences.get(label, []))
        seen: dict[str, int] = {}
        order = []
        for _, label in timed:
            seen[label] = seen.get(label, 0) + 1
            order.append(step_name(label, seen[label], self.counts[label]) if seen[label] <= self.counts[label]
                         else f"{label}#{seen[label]}")
        return order

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "name": self.name, "description": self.description,
                "counts": {label: n for label, n in self.counts.items() if n != 1},
                "steps": list(self.steps), "before": [list(rule) for rule in self.before]}


def available() -> list[str]:
    """The recipes shipped beside the task, by name."""
    return sorted(path.stem for path in RECIPES_DIR.glob("*.json"))


def load_recipe(name_or_path: str | Path) -> Recipe:
    """A recipe by its name beside the task, or from a JSON file; a bad one is a :class:`UserError`
    naming the file and the field."""
    text = str(name_or_path)
    path = Path(text)
    if not text.endswith(".json") and "/" not in text:
        path = RECIPES_DIR / f"{text}.json"
        if not path.is_file():
            raise UserError(f"--recipe: no recipe {text!r} (the task has: {', '.join(available())}; "
                            "or give the path of a recipe file)")
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"--recipe: no such file {path}") from None
    except (OSError, ValueError) as error:
        raise UserError(f"{path}: not a readable JSON recipe ({error})") from None
    return parse_recipe(data, str(path))


def parse_recipe(data: Any, source: str) -> Recipe:
    """Check a recipe's fields (see the module docstring) and expand its rules."""
    if not isinstance(data, dict):
        raise UserError(f"{source}: a recipe must be a JSON object")
    if data.get("format") != FORMAT or data.get("version") != VERSION:
        raise UserError(f"{source}: field 'format'/'version' must be {FORMAT!r} version {VERSION}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise UserError(f"{source}: field 'name' must be a non-empty string")
    counts_field = data.get("counts", {})
    if not isinstance(counts_field, dict):
        raise UserError(f"{source}: field 'counts' must map sub-tasks to counts")
    for label, n in counts_field.items():
        if label not in SUBTASKS:
            raise UserError(f"{source}: field 'counts' names {label!r}, which is no sub-task of the tea task "
                            f"({', '.join(SUBTASKS)})")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise UserError(f"{source}: field 'counts': {label} must be a whole number of at least 1, got {n!r}")
        if n > 1 and label not in COUNTABLE:
            raise UserError(f"{source}: field 'counts': {label} cannot repeat (its effect does not count; "
                            f"those that do: {', '.join(COUNTABLE)})")
    counts = {label: int(counts_field.get(label, 1)) for label in SUBTASKS}
    instances = [step_name(label, k, counts[label]) for label in SUBTASKS for k in range(1, counts[label] + 1)]
    steps_field = data.get("steps")
    if steps_field is None:
        steps = tuple(instances)
    else:
        if not isinstance(steps_field, list) or sorted(map(str, steps_field)) != sorted(instances):
            raise UserError(f"{source}: field 'steps' must list each of {', '.join(instances)} once, got {steps_field!r}")
        steps = tuple(steps_field)
    rules = data.get("before")
    if not isinstance(rules, list):
        raise UserError(f"{source}: field 'before' must be a list of [earlier, later] pairs")
    expanded: list[tuple[str, str]] = []
    for rule in rules:
        if not (isinstance(rule, list) and len(rule) == 2 and all(isinstance(s, str) for s in rule)):
            raise UserError(f"{source}: field 'before': each rule must be [earlier, later], got {rule!r}")
        if rule[0] == EVERY and rule[1] == EVERY:
            raise UserError(f"{source}: field 'before': [\"*\", \"*\"] orders nothing")
        sides = [_expand(side, steps, counts, source) for side in rule]
        for side, other in ((0, 1), (1, 0)):
            if rule[side] == EVERY:
                sides[side] = [s for s in steps if s not in sides[other]]
        for a in sides[0]:
            for b in sides[1]:
                if a == b:
                    raise UserError(f"{source}: field 'before': {rule!r} puts {a} before itself")
                if (a, b) not in expanded:
                    expanded.append((a, b))
    for label in SUBTASKS:  # the instances of one sub-task keep their own order
        for k in range(1, counts[label]):
            pair = (step_name(label, k, counts[label]), step_name(label, k + 1, counts[label]))
            if pair not in expanded:
                expanded.append(pair)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise UserError(f"{source}: field 'description' must be a string")
    recipe = Recipe(name, description, counts, steps, tuple(expanded), source)
    if not recipe.orders:
        raise UserError(f"{source}: field 'before': the rules admit no order of the steps (a cycle)")
    if not recipe.is_allowed(recipe.steps):
        raise UserError(f"{source}: field 'steps': the listed order breaks the rules in 'before' "
                        "(it is the canonical order, so it must keep them)")
    return recipe


def canonical_recipe() -> Recipe:
    """Today's task as a recipe (each sub-task once, the task's partial order)."""
    return load_recipe(CANONICAL)


def _expand(side: str, steps: tuple[str, ...], counts: dict[str, int], source: str) -> list[str]:
    if side == EVERY:
        return []  # filled in by the caller: every step not on the other side
    if side in steps:
        return [side]
    label = step_label(side)
    if side == label and label in counts:  # a bare sub-task done several times: each of its instances
        return [s for s in steps if step_label(s) == label]
    raise UserError(f"{source}: field 'before' names {side!r}, which is no step of the recipe "
                    f"({', '.join(steps)})")


def _linear_extensions(steps: tuple[str, ...], before: tuple[tuple[str, str], ...],
                       source: str) -> tuple[tuple[str, ...], ...]:
    parents = {s: {a for a, b in before if b == s} for s in steps}
    found: list[tuple[str, ...]] = []
    order: list[str] = []
    placed: set[str] = set()

    def extend() -> None:
        if len(found) > MAX_ORDERS:
            raise UserError(f"{source}: field 'before': the rules allow over {MAX_ORDERS} orders; tighten them")
        if len(order) == len(steps):
            found.append(tuple(order))
            return
        for step in steps:
            if step not in placed and parents[step] <= placed:
                order.append(step)
                placed.add(step)
                extend()
                placed.discard(step)
                order.pop()

    extend()
    return tuple(found)
