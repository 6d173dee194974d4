"""The oracle: the exact window class from the simulator's ground truth (the upper bound of perception)."""

from __future__ import annotations

from learning.perception.labels import window_class
from learning.perception.window import PerceptionWindow
from execution.observers import GroundTruth, GroundTruthObserver, ObserverOptions


class OracleObserver(GroundTruthObserver):
    """The class the demonstrations' labelling rule gives the window (:func:`learning.perception.labels.window_class`).

    The truth lists every event; the demonstrations label only some of a person's events (the
    greeting's valid responses: gesture or speech). The oracle applies that validity rule here,
    so that gaze alone, fidgeting or a blink is NULL, as in the study's labels.
    """

    def __init__(self, min_overlap_s: float, labelled_human_kinds: frozenset[str]):
        if min_overlap_s <= 0:
            raise ValueError(f"min_overlap_s must be positive, got {min_overlap_s}")
        self.min_overlap_s = min_overlap_s
        self.labelled_human_kinds = frozenset(labelled_human_kinds)

    def labelled(self, truth: GroundTruth) -> list[tuple[str, float, float]]:
        """The events the demonstrations would have labelled: every robot action, the valid human ones."""
        return [(e.actor, e.start_s, e.end_s) for e in truth.events
                if e.actor == "robot" or e.kind in self.labelled_human_kinds]

    def observe(self, window: PerceptionWindow, truth: GroundTruth) -> str:
        return window_class(self.labelled(truth), window.start_s, window.end_s, self.min_overlap_s)


def make_oracle(options: ObserverOptions) -> OracleObserver:
    return OracleObserver(options.min_overlap_s, options.labelled_human_kinds)
