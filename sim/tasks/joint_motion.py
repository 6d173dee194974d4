"""Joint-space keyframe motions (the greeter's gestures), read from data files.

A motion file (format ``tlfd-joint-keyframes``, version 1) maps each action to a list of
keyframes ``{"t": phase in [0, 1], "joints": {name: radians}}`` or ``{"t": 1.0, "home": true}``.
A keyframe's missing joints keep the previous target; the first keyframe is home plus its
joints. Between keyframes the targets follow a minimum-jerk blend, so velocities are zero at
every keyframe, as in a taught motion.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "tlfd-joint-keyframes"


def minimum_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """The minimum-jerk timing law: 0 -> 1 with zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


@dataclass(frozen=True)
class JointMotion:
    """One action's keyframes over a fixed set of joints: phases (K,) and targets (K, J)."""

    joints: tuple[str, ...]
    phases: np.ndarray
    targets: np.ndarray

    def at(self, phase: float) -> np.ndarray:
        """Joint targets at ``phase`` in [0, 1] of the motion."""
        phase = float(np.clip(phase, 0.0, 1.0))
        k = int(np.clip(np.searchsorted(self.phases, phase, side="right") - 1, 0, len(self.phases) - 2))
        span = self.phases[k + 1] - self.phases[k]
        s = minimum_jerk((phase - self.phases[k]) / span) if span > 0 else 1.0
        return self.targets[k] + s * (self.targets[k + 1] - self.targets[k])


def load_motions(path: str | Path, home: dict[str, float]) -> dict[str, JointMotion]:
    """Read a motion file; ``home`` gives every joint's home angle (and the joints that exist)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read motion file ({exc})") from exc
    if doc.get("format") != FORMAT or doc.get("version") != 1:
        raise ValueError(f"{path}: expected format {FORMAT!r} version 1")
    joints = tuple(home)
    motions = {}
    for action, keyframes in doc["motions"].items():
        current = dict(home)
        phases, targets = [], []
        for i, key in enumerate(keyframes):
            unknown = set(key.get("joints", {})) - set(home)
            if unknown:
                raise ValueError(f"{path}: motion {action!r} keyframe {i} names unknown joints {sorted(unknown)}")
            if key.get("home"):
                current = dict(home)
            current.update(key.get("joints", {}))
            if phases and key["t"] <= phases[-1]:
                raise ValueError(f"{path}: motion {action!r} keyframe {i}: phases must increase")
            phases.append(float(key["t"]))
            targets.append([current[j] for j in joints])
        if phases[0] != 0.0 or phases[-1] != 1.0:
            raise ValueError(f"{path}: motion {action!r} must span phases 0 to 1")
        motions[action] = JointMotion(joints, np.array(phases), np.array(targets))
    return motions
