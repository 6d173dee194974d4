"""The executor contract: one picklable job run over many argument tuples, each result handed back."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Mapping
from typing import Any, ClassVar, TypeVar

K = TypeVar("K", bound=Hashable)
T = TypeVar("T")


class Executor(ABC):
    """Runs ``job(*args)`` for each argument tuple of a run, wherever it likes, and hands back each result.

    What the callers (dataset episodes, rollout episodes) rely on, and an executor keeps:

    - ``job`` and its arguments are picklable, as they may cross to other processes or machines;
      a job's result depends on its arguments only (each episode draws its randomness from its own
      index), so where, on how many workers and in what order the jobs run changes no byte;
    - ``done(key, result)`` is called in the calling process, once for each call, as each job
      finishes, in any order: it is where results are written and progress is counted;
    - a job's exception is raised to the caller, after which no further job starts;
    - the caller's files are written whole or not at all (temporaries renamed into place), so a run
      killed midway leaves finished results only, and a job may run again after a kill.
    """

    name: ClassVar[str]  # what --executor calls it
    workers: int | None  # how many jobs run at once; None where a cluster decides

    @abstractmethod
    def run_each(self, job: Callable[..., T], calls: Mapping[K, tuple[Any, ...]],
                 done: Callable[[K, T], None]) -> None:
        """Run ``job(*calls[key])`` for each key and call ``done(key, result)`` as each finishes."""
