"""The local executor: a pool of processes on this machine whose workers die with their run."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, ClassVar

from formats.errors import ParameterError
from parallel.executors.executor import Executor, K, T
from parallel.executors.lifetime import die_with_parent


@dataclass(frozen=True)
class LocalExecutor(Executor):
    """Runs jobs here (one worker) or in ``workers`` spawned processes, each of which dies with this one
    (:func:`~parallel.executors.lifetime.die_with_parent`)."""

    name: ClassVar[str] = "local"
    workers: int = 1

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ParameterError("workers", f"must be at least 1, got {self.workers}")

    def run_each(self, job: Callable[..., T], calls: Mapping[K, tuple[Any, ...]],
                 done: Callable[[K, T], None]) -> None:
        """With one worker the jobs run here, in order; with more, in the order they finish."""
        if self.workers == 1:
            for key, args in calls.items():
                done(key, job(*args))
            return
        if not calls:
            return
        # spawn, not fork: a forked child would share the parent's OpenGL context.
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=die_with_parent, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(job, *args): key for key, args in calls.items()}
            for future in as_completed(futures):
                done(futures[future], future.result())
        finally:
            pool.shutdown(cancel_futures=True)  # after a failure, start no more jobs
