"""Observers by name: what the loop's perception makes of each window.

Learned observers are :class:`learning.perception.observer.Observer` subclasses: they receive a
:class:`~learning.perception.window.PerceptionWindow` (frames, sound, their times) and nothing else.
Only a :class:`GroundTruthObserver` (the ``oracle``, and ``noisy`` built on it) receives the
simulator's :class:`GroundTruth`, through an argument of its own; it is the yardstick against which
learned perception is measured, never perception itself.

Each observer registers a factory under its name with :func:`register_observer`; the factory gets
the :class:`ObserverOptions` (the window geometry, a seeded generator, a confusion matrix, a model
path for learned observers, which human events the demonstrations label).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formats.errors import UserError
from learning.perception.observer import Observer
from learning.perception.window import PerceptionWindow


@dataclass(frozen=True)
class TruthEvent:
    """One thing that happened in the simulated world: who (``robot`` or ``human``), what (``kind``:
    a robot action's label, or a person's gaze, gesture, speech, fidgeting, blink), and when."""

    actor: str
    kind: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class GroundTruth:
    """Every event that began before ``t``; an event still going on ends at ``t``."""

    t: float
    events: tuple[TruthEvent, ...]


class GroundTruthObserver(ABC):
    """An observer that reads the simulator's ground truth (a yardstick, not perception)."""

    @abstractmethod
    def observe(self, window: PerceptionWindow, truth: GroundTruth) -> str:
        """The class of ``window`` (ROBOT, HUMAN or NULL), from the truth over its span."""

    def reset(self) -> None:
        """Forget the previous episode."""


AnyObserver = Observer | GroundTruthObserver


@dataclass(frozen=True)
class ObserverOptions:
    """What an observer may be configured with."""

    min_overlap_s: float
    rng: np.random.Generator
    confusion: dict[str, dict[str, float]]
    labelled_human_kinds: frozenset[str]  # the person's events the demonstrations label (the rest is NULL)
    model: Path | None = None  # a learned observer's model folder


ObserverFactory = Callable[[ObserverOptions], AnyObserver]
# name -> "module:factory"; imported on first use.
_OBSERVERS: dict[str, str | ObserverFactory] = {
    "oracle": "execution.observers.oracle:make_oracle",
    "noisy": "execution.observers.noisy:make_noisy",
    "learned": "execution.observers.learned:make_learned",
}


def register_observer(name: str, factory: str | ObserverFactory) -> None:
    """Make ``name`` an observer: ``factory`` builds it from :class:`ObserverOptions`."""
    _OBSERVERS[name] = factory


def observer_names() -> tuple[str, ...]:
    return tuple(_OBSERVERS)


def build_observer(name: str, options: ObserverOptions) -> AnyObserver:
    """The observer registered as ``name``, configured with ``options``."""
    if name not in _OBSERVERS:
        raise UserError(f"--observer must be one of {', '.join(_OBSERVERS)}, got {name!r}")
    factory = _OBSERVERS[name]
    if isinstance(factory, str):
        module, function = factory.split(":")
        factory = getattr(importlib.import_module(module), function)
    return factory(options)


def observe(observer: AnyObserver, window: PerceptionWindow, truth: GroundTruth) -> str:
    """Ask ``observer`` for ``window``'s class: the truth goes to ground-truth observers only."""
    if isinstance(observer, GroundTruthObserver):
        return observer.observe(window, truth)
    return observer.observe(window)
