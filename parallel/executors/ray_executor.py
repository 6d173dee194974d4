"""The Ray executor: each job a Ray task, on a Ray started here or on an existing cluster.

Without an address, Ray starts on this machine with ``workers`` CPUs (default: all its cores) and
ends with the process; with one (``ray://HEAD:10001``, or ``HEAD:6379`` from a node of the
cluster), the jobs run on that cluster's nodes. A Ray this process started itself
(``ray.init(...)``) is used as it is. A local Ray's raylet dies with the driver, and its workers
with the raylet, at once (``kill -9`` included); a cluster ends a killed driver's tasks once it
sees the driver gone.

Workers get the variables that choose MuJoCo's offscreen OpenGL (:data:`FORWARDED`) through the
task's runtime environment, which Ray sets before the worker imports anything; where the driver has
not set one, a worker's own ``import sim`` picks what its node has. A Ray started here also gets the
project's folder on ``PYTHONPATH``, so its workers import this very code; a cluster's nodes need
the project installed (the same version), and a filesystem that shows the output folder at the same
path on every node, since the jobs write their files where they run.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar

from formats.errors import ParameterError
from parallel.executors.executor import Executor, K, T
from parallel.executors.lifetime import die_with_parent

# MuJoCo reads these when it is imported (the renderer's platform and, with several GPUs, the EGL
# device). CUDA_VISIBLE_DEVICES is not among them: Ray assigns GPUs to the tasks that ask for them.
FORWARDED = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "MUJOCO_EGL_DEVICE_ID")
PROJECT_ROOT = Path(__file__).resolve().parents[2]
CANCEL_WAIT_S = 30.0
PROBE_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class RayExecutor(Executor):
    """Runs each job as a Ray task of one CPU and hands back results as they finish.

    ``workers`` is the CPU count of a Ray started here (default: this machine's cores); a cluster at
    ``address`` has its own.
    """

    name: ClassVar[str] = "ray"
    workers: int | None = None
    address: str | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise ParameterError("workers", f"must be at least 1, got {self.workers}")
        if self.workers is not None and self.address is not None:
            raise ParameterError("workers", "sets the CPUs of a Ray started here; the cluster at the address given has its own")
        import_ray()  # before any file is written: the missing extra is a one-line error
        if self.address is not None:
            _check_reachable(self.address)

    def run_each(self, job: Callable[..., T], calls: Mapping[K, tuple[Any, ...]],
                 done: Callable[[K, T], None]) -> None:
        if not calls:
            return  # nothing to run: start no Ray
        ray = import_ray()
        self.connect()
        task = ray.remote(_call).options(num_cpus=1, runtime_env={"env_vars": self.worker_environment()})
        shared = ray.put(job)  # sent to the object store once, not with every call
        pending = {task.remote(shared, *args): key for key, args in calls.items()}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                key = pending.pop(ready[0])
                done(key, _result(ray, ready[0]))
        finally:
            if pending:  # after a failure or an interruption: stop the rest, and wait until no job writes
                for ref in pending:
                    ray.cancel(ref, force=True)
                ray.wait(list(pending), num_returns=len(pending), timeout=CANCEL_WAIT_S)

    def connect(self) -> None:
        """Start a Ray here, or join the cluster at ``address``; nothing where this process has one."""
        ray = import_ray()
        if ray.is_initialized():
            return
        quiet = dict(logging_level=logging.ERROR, log_to_driver=True)
        if self.address is None:
            ray.init(address="local", num_cpus=self.workers or os.cpu_count(), include_dashboard=False, **quiet)
            return
        try:
            ray.init(address=self.address, **quiet)
        except (ConnectionError, ValueError) as exc:
            raise ParameterError("address", f"{self.address}: no Ray cluster to join there ({exc})") from None

    def worker_environment(self) -> dict[str, str]:
        """The variables every worker starts with (see the module docstring)."""
        env = {name: os.environ[name] for name in FORWARDED if name in os.environ}
        if self.address is None:
            env["PYTHONPATH"] = os.pathsep.join(p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH")) if p)
        return env


def _check_reachable(address: str) -> None:
    """A UserError unless something listens at ``address`` (``[ray://]HOST:PORT``): Ray itself
    waits minutes for a cluster that is not there."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise ParameterError("address", f"must be HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise ParameterError("address", f"{address}: no Ray cluster answers there ({exc.strerror or exc})") from None


def import_ray() -> ModuleType:
    """The ``ray`` module, or a UserError that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ParameterError("executor", "ray needs Ray, which is not installed: pip install 'temporal-lfd[ray]'") from None
    return ray


_ENDS_WITH_RAYLET = False


def _call(job: Callable[..., T], *args: Any) -> T:
    """The Ray task: one job's call, in a worker bound to end with its raylet (which a Ray started
    here ends with the driver): a killed run leaves no worker writing."""
    global _ENDS_WITH_RAYLET
    if not _ENDS_WITH_RAYLET:
        die_with_parent(os.getppid())
        _ENDS_WITH_RAYLET = True
    return job(*args)


def _result(ray: ModuleType, ref: Any) -> Any:
    """A finished task's result; its exception as the job raised it (the worker's traceback chained)."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        if isinstance(exc.cause, Exception):
            raise exc.cause from exc
        raise
