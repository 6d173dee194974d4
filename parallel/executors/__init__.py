"""Executors: where the embarrassingly parallel work of a run goes (dataset and rollout episodes).

``executor.py`` holds the contract (:class:`Executor`): a picklable job run over many argument
tuples, each result handed back as it finishes, in any order. ``local_executor.py`` is a pool of
processes on this machine (the default); ``ray_executor.py`` runs the jobs as Ray tasks, on this
machine or on a cluster (Ray is the optional extra ``temporal-lfd[ray]``). The same seed gives the
same bytes with either, on any number of workers: a job depends on its arguments only.
"""

from __future__ import annotations

from formats.errors import ParameterError, UserError
from parallel.executors.executor import Executor
from parallel.executors.local_executor import LocalExecutor
from parallel.executors.ray_executor import RayExecutor

EXECUTORS: dict[str, type[Executor]] = {LocalExecutor.name: LocalExecutor, RayExecutor.name: RayExecutor}

__all__ = ["EXECUTORS", "Executor", "LocalExecutor", "RayExecutor", "make_executor", "resolve_executor"]


def make_executor(name: str = "local", workers: int | None = None, address: str | None = None) -> Executor:
    """The executor ``name`` (``--executor``) with ``workers`` (``--workers``) and ``address`` (``--address``).

    ``workers`` defaults to 1 for the local pool, and to this machine's cores for a Ray started here.
    """
    if name not in EXECUTORS:
        raise ParameterError("executor", f"must be one of {', '.join(EXECUTORS)}, got {name!r}")
    if name == LocalExecutor.name:
        if address is not None:
            raise ParameterError("address", "names a Ray cluster: it goes with the ray executor")
        return LocalExecutor(1 if workers is None else workers)
    return RayExecutor(workers=workers, address=address)


def resolve_executor(executor: Executor | None, workers: int) -> Executor:
    """``executor``, or where there is none the local pool of ``workers`` processes (for the functions
    that take both, as ``sim.generation.generate`` does: ``workers`` alone is the local pool's size)."""
    if executor is None:
        return LocalExecutor(workers)
    if workers != 1:
        raise UserError(f"give the workers to the executor, not both ({executor.name} executor and workers={workers})")
    return executor
