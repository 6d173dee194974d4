"""The tea-making task: its sub-tasks and the partial order they must respect.

Seven sub-tasks (the hierarchical MSS paper's seed task). The canonical order is the tuple's
order; the task allows any order that keeps: the oven on first; water before teabag, sugar
and milk; those three in any order; stir after sugar and milk; the oven off last.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import permutations

import numpy as np

SUBTASKS = ("turn_on_oven", "add_water", "add_teabag", "add_sugar", "add_milk", "stir", "turn_off_oven")
CANONICAL_ORDER = SUBTASKS
ACTORS = {label: "robot" for label in SUBTASKS}

# (before, after): ``before`` must be done before ``after`` starts.
PRECEDENCE = (
    *(("turn_on_oven", s) for s in SUBTASKS if s != "turn_on_oven"),
    ("add_water", "add_teabag"), ("add_water", "add_sugar"), ("add_water", "add_milk"),
    ("add_sugar", "stir"), ("add_milk", "stir"),
    *((s, "turn_off_oven") for s in SUBTASKS if s != "turn_off_oven"),
)


def allowed_next(done: tuple[str, ...] | list[str]) -> list[str]:
    """The sub-tasks that may start once ``done`` are finished, in canonical order."""
    finished = set(done)
    return [s for s in SUBTASKS if s not in finished
            and all(before in finished for before, after in PRECEDENCE if after == s)]


def is_allowed(order: tuple[str, ...] | list[str]) -> bool:
    """Whether ``order`` performs every sub-task once and respects the partial order."""
    if sorted(order) != sorted(SUBTASKS):
        return False
    position = {s: i for i, s in enumerate(order)}
    return all(position[a] < position[b] for a, b in PRECEDENCE)


@lru_cache(maxsize=1)
def allowed_orders() -> tuple[tuple[str, ...], ...]:
    """Every order the task allows (the middle of the task has few: 7! is small)."""
    return tuple(order for order in permutations(SUBTASKS) if is_allowed(order))


def sample_order(rng: np.random.Generator, mode: str = "varied") -> tuple[str, ...]:
    """``canonical``: the canonical order; ``varied``: one of the allowed orders, uniformly."""
    if mode == "canonical":
        return CANONICAL_ORDER
    if mode != "varied":
        raise ValueError(f"unknown --order {mode!r}; expected canonical or varied")
    orders = allowed_orders()
    return orders[int(rng.integers(len(orders)))]
