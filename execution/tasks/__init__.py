"""The execution side of each task, one module a task: its session, episode record, recorder, environment.

A module here defines ``TASK``, a :class:`~execution.tasks.base.TaskRuntime` whose ``name`` is a
task of :mod:`sim.tasks`; :func:`runtimes` collects them (and those added with
:func:`register_runtime`). The CLI, rollouts, recorders, environments and benchmarks loop over
this registry; nothing outside a task's own modules branches on its name.
"""

from __future__ import annotations

import importlib
import pkgutil

from formats.errors import UserError
from execution.tasks.base import TaskRuntime

_REGISTRY: dict[str, TaskRuntime] = {}
_DISCOVERED = False


def register_runtime(runtime: TaskRuntime) -> TaskRuntime:
    """Add ``runtime`` to the registry (replacing one of the same name); returns it."""
    _REGISTRY[runtime.name] = runtime
    return runtime


def unregister_runtime(name: str) -> None:
    """Remove a runtime registered with :func:`register_runtime` (a test's, when the test ends)."""
    _REGISTRY.pop(name, None)


def runtimes() -> dict[str, TaskRuntime]:
    """Every task's runtime by name: the modules of ``execution.tasks``, then the ones registered."""
    global _DISCOVERED
    if not _DISCOVERED:
        for module in pkgutil.iter_modules(__path__):
            if module.name != "base":
                runtime = getattr(importlib.import_module(f"{__name__}.{module.name}"), "TASK", None)
                if isinstance(runtime, TaskRuntime):
                    _REGISTRY.setdefault(runtime.name, runtime)
        _DISCOVERED = True
    return dict(_REGISTRY)


def get_runtime(name: str) -> TaskRuntime:
    """The runtime of task ``name``, or a UserError naming the known tasks."""
    known = runtimes()
    if name not in known:
        raise UserError(f"task must be one of {', '.join(sorted(known))}, got {name!r}")
    return known[name]
