"""The noisy observer: the oracle's class drawn through a confusion matrix P(observed | true).

A stand-in for a classifier that is wrong on a given share of windows; it reads the ground truth
through the oracle, so it is a yardstick too, not perception.
"""

from __future__ import annotations

import numpy as np

from learning.perception.confusion import confuser
from learning.perception.window import PerceptionWindow
from execution.observers import GroundTruth, GroundTruthObserver, ObserverOptions
from execution.observers.oracle import OracleObserver


class NoisyObserver(GroundTruthObserver):
    """Another ground-truth observer's answer drawn through ``confusion`` with its own seeded generator."""

    def __init__(self, inner: GroundTruthObserver, confusion: dict[str, dict[str, float]], rng: np.random.Generator):
        self.inner = inner
        self._confuse = confuser(confusion, rng)

    def observe(self, window: PerceptionWindow, truth: GroundTruth) -> str:
        return self._confuse(self.inner.observe(window, truth))


def make_noisy(options: ObserverOptions) -> NoisyObserver:
    oracle = OracleObserver(options.min_overlap_s, options.labelled_human_kinds)
    return NoisyObserver(oracle, options.confusion, options.rng)
