"""Worker processes that end with their parent: no worker of a killed run goes on writing."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def die_with_parent(parent: int) -> None:
    """End this worker process when its parent process ``parent`` ends.

    On Linux the kernel kills the worker at the parent's death (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)`` through ``ctypes``; it fires when the thread that started the worker ends: for the
    local pool the run's thread, which waits in ``run_each`` until every job is done; for a Ray
    worker the raylet's, which lives as long as the raylet). Elsewhere a thread checks every second
    that the parent is alive. Both then check once that the parent is still the one that started the worker: a parent
    that died before the call left an orphan already.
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
