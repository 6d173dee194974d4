"""What a stage used: its CPU time and the peak memory of its process tree, measured while it runs.

``tlfd reproduce`` records both in each stage's ``stage.json`` and in ``run.json`` (issue 34: every
stage fits in 24 GB with two workers). CPU time is ``os.times()`` of this process and its reaped
children (the local executor's workers are reaped when a stage's pool shuts down; a Ray cluster's
workers are not children, so their time is not counted). Peak memory is sampled: the resident set
of this process and all its descendants, summed, every ``interval_s`` (psutil), so a peak shorter
than the interval can be missed.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from typing import Any


@dataclass
class Usage:
    """A stage's ``cpu_s`` (user + system, this process and reaped children) and ``peak_rss_mb``."""

    cpu_s: float = 0.0
    peak_rss_mb: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"cpu_s": round(self.cpu_s, 1), "peak_rss_mb": round(self.peak_rss_mb, 1)}


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _tree_rss() -> int:
    import psutil

    me = psutil.Process()
    total = me.memory_info().rss
    try:
        children = me.children(recursive=True)
    except psutil.Error:  # the tree changed while it was walked; the next sample reads it again
        return total
    for child in children:
        try:
            total += child.memory_info().rss
        except psutil.Error:  # a worker that ended between the walk and the read
            pass
    return total


class measure_usage:
    """``with measure_usage() as usage:`` fills ``usage`` (a :class:`Usage`) when the block ends."""

    def __init__(self, interval_s: float = 0.5):
        self.interval_s = interval_s
        self.usage = Usage()
        self._stop = threading.Event()
        self._peak = 0

    def _sample(self) -> None:
        while True:
            self._peak = max(self._peak, _tree_rss())
            if self._stop.wait(self.interval_s):
                return

    def __enter__(self) -> Usage:
        self._began = _cpu()
        self._thread = threading.Thread(target=self._sample, name="stage-usage", daemon=True)
        self._thread.start()
        return self.usage

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
        self._peak = max(self._peak, _tree_rss())
        self.usage.cpu_s = _cpu() - self._began
        self.usage.peak_rss_mb = self._peak / 2**20
