"""Runs that survive being killed: one run per output folder, and no worker outliving its run.

Dataset generation (``sim.dataset.generate``) and rollouts (``execution.rollout.rollout``) both:

- hold :func:`output_lock` on their output folder for the whole run: ``fcntl.flock`` on
  ``OUT/.lock``, which the kernel releases when the process dies, however it dies (``kill -9``
  included), so a dead run never blocks the next and a live one always refuses a second;
- then :func:`remove_temporaries`: with the lock held no live run is writing, so every hidden
  ``.NAME.tmp`` the atomic writers left is a dead run's;
- run their episodes with :func:`run_each`, whose worker processes die with the run.

The ``.lock`` file stays after the run: removing it would let two runs lock two different files
of the same name.
"""

from __future__ import annotations

import ctypes
import fcntl
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from formats.errors import UserError

LOCK_FILE = ".lock"
PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>

T = TypeVar("T")


@contextmanager
def output_lock(folder: str | Path) -> Iterator[Path]:
    """Hold the exclusive lock of ``folder`` (made if missing) for the ``with`` block.

    Raises UserError, naming the folder, when another run holds it.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: exists and is not a directory")
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOCK_FILE, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "?"
            raise UserError(f"{folder}: another run (process {holder}) is writing into this folder; "
                            "wait for it to end or choose another --out") from None
        handle.truncate(0)  # "a+" writes at the end whatever the position: empty it first
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        yield folder


def remove_temporaries(*folders: Path | None) -> None:
    """Remove the hidden temporaries (``.NAME.tmp``, ``.NAME.tmp.mp4``, files or folders) that dead
    runs left directly in ``folders``; call it with the lock held, when no live run writes them."""
    for folder in folders:
        if folder is None or not folder.is_dir():
            continue
        for path in folder.glob(".*.tmp*"):
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def run_each(job: Callable[..., T], calls: Mapping[int, tuple[Any, ...]], workers: int,
             done: Callable[[int, T], None]) -> None:
    """Run ``job(*calls[i])`` for each index ``i`` and hand each result to ``done(i, result)``.

    With one worker the jobs run here, in order; with more, in as many processes, each of which
    dies with this one (:func:`_die_with_parent`), in the order they finish.
    """
    if workers == 1:
        for index, args in calls.items():
            done(index, job(*args))
        return
    # spawn, not fork: a forked child would share the parent's OpenGL context.
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_die_with_parent, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(job, *args): index for index, args in calls.items()}
        for future in as_completed(futures):
            done(futures[future], future.result())
    finally:
        pool.shutdown(cancel_futures=True)  # after a failure, start no more jobs


def _die_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when its parent process ``parent`` ends.

    On Linux the kernel kills the worker at the parent's death (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)`` through ``ctypes``; it fires when the thread that started the worker ends, here the
    run's thread, which waits in :func:`run_each` until every job is done). Elsewhere a thread
    checks every second that the parent is alive. Both then check once that the parent is still
    the one that started the worker: a parent that died before the call left an orphan already.
    """
    if not _kill_with_parent():
        threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()
    if os.getppid() != parent:
        os._exit(1)


def _kill_with_parent() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0


def _exit_when_orphaned(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)
