"""Processes seen from /proc, for tests that kill a run and look for what it left running."""

from __future__ import annotations

import time
from pathlib import Path


def live_processes(session: int) -> list[int]:
    """The processes of ``session`` still running (zombies have ended), read from /proc."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            state, _, _, sid = stat.read_text().rsplit(")", 1)[1].split()[:4]
        except OSError:  # it ended while we looked
            continue
        if int(sid) == session and state != "Z":
            alive.append(int(stat.parent.name))
    return alive


def survivors(session: int, timeout: float = 10.0) -> list[int]:
    """The processes of ``session`` still running once ``timeout`` seconds have passed (or none are left)."""
    deadline = time.time() + timeout
    while live_processes(session) and time.time() < deadline:
        time.sleep(0.1)
    return live_processes(session)
