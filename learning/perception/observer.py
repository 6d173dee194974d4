"""The observer base class: a window of perception in, a window class (ROBOT, HUMAN, NULL) out."""

from __future__ import annotations

from abc import ABC, abstractmethod

from learning.perception.window import PerceptionWindow


class Observer(ABC):
    """Classifies a window of perception as ROBOT, HUMAN or NULL, from the frames and sound only."""

    @abstractmethod
    def observe(self, window: PerceptionWindow) -> str:
        """The class of ``window``: ROBOT, HUMAN or NULL."""

    def reset(self) -> None:
        """Forget the previous episode (an observer with memory overrides this)."""

    def scores(self) -> dict[str, float]:
        """Named figures behind the last class it returned, for the recorders (a learned observer:
        each modality's probability of each class, ``"video/HUMAN"``); none by default."""
        return {}
