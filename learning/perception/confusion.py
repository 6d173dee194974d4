"""Confusion matrices P(observed class | true class) of window classifiers, and drawing through one."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from formats.errors import UserError
from formats.jsonfile import read_json
from learning.observations import OBSERVATION_CLASSES


def paper_like_confusion() -> dict[str, dict[str, float]]:
    """P(observed class | true class) of the window classifiers: about 5% of windows wrong.

    Ours: TR-LfD's audio and optical-flow CNNs were each right on roughly 95% of windows; the
    errors are split between the two other classes.
    """
    return {
        "ROBOT": {"ROBOT": 0.95, "HUMAN": 0.02, "NULL": 0.03},
        "HUMAN": {"ROBOT": 0.02, "HUMAN": 0.94, "NULL": 0.04},
        "NULL": {"ROBOT": 0.02, "HUMAN": 0.03, "NULL": 0.95},
    }


def validate_confusion(matrix: Any, source: str) -> dict[str, dict[str, float]]:
    """Check a confusion matrix {true: {observed: probability}} over ROBOT, HUMAN, NULL."""
    if not isinstance(matrix, dict) or set(matrix) != set(OBSERVATION_CLASSES):
        raise ValueError(f"{source}: expected rows for exactly {', '.join(OBSERVATION_CLASSES)}")
    for true_class, row in matrix.items():
        if not isinstance(row, dict) or set(row) != set(OBSERVATION_CLASSES):
            raise ValueError(f"{source}: row {true_class} needs columns {', '.join(OBSERVATION_CLASSES)}")
        values = list(row.values())
        if any(not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0 for v in values) \
                or abs(sum(values) - 1.0) > 1e-6:
            raise ValueError(f"{source}: row {true_class} must hold non-negative numbers summing to 1")
    return matrix


def load_confusion(path: Path | None) -> dict[str, dict[str, float]]:
    """The confusion matrix in ``path`` ({true: {observed: p}} over ROBOT, HUMAN, NULL), or the default."""
    if path is None:
        return paper_like_confusion()
    matrix = read_json(path, UserError, hint="a confusion matrix {true: {observed: p}}")
    try:
        return validate_confusion(matrix, str(path))
    except ValueError as exc:
        raise UserError(str(exc)) from None


def confuser(confusion: dict[str, dict[str, float]], rng: np.random.Generator) -> Callable[[str], str]:
    """A function that draws the observed class of a true class through ``confusion`` with ``rng``."""
    rows = {true: np.array([confusion[true][o] for o in OBSERVATION_CLASSES]) for true in OBSERVATION_CLASSES}
    return lambda true_class: OBSERVATION_CLASSES[int(rng.choice(len(OBSERVATION_CLASSES), p=rows[true_class]))]
