"""Runs that survive being killed: one run per output folder, and no worker outliving its run.

Dataset generation (``sim.generation.generate``) and rollouts (``execution.rollout.rollout``) both:

- hold :func:`output_lock` on their output folder for the whole run: ``fcntl.flock`` on
  ``OUT/.lock``, which the kernel releases when the process dies, however it dies (``kill -9``
  included), so a dead run never blocks the next and a live one always refuses a second;
- then :func:`remove_temporaries`: with the lock held no live run is writing, so every hidden
  ``.NAME.tmp`` the atomic writers left is a dead run's;
- run their episodes with an executor (:mod:`parallel.executors`), whose workers die with the run.

The ``.lock`` file stays after the run: removing it would let two runs lock two different files
of the same name.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from formats.errors import UserError

LOCK_FILE = ".lock"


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
                            "wait for it to end or choose another folder") from None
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
