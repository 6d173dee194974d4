"""Kinesthetic keyframe skills: the data format of a taught motion and its validating loader.

A skill file (``sim/tasks/skills/<label>.json``, format ``tlfd-keyframe-skill``, version 1) is
what a person teaching the robot by moving its arms would record: a list of keyframes, each

    {"arm": "left" | "right",
     "frame": an object's body name ("cup", "oven_knob", ...) or "home",
     "pos": [x, y, z],           # tool site position in that frame, metres
     "quat": [w, x, y, z],       # tool site orientation in that frame
     "gripper": "open" | "closed",
     "duration": seconds,        # time to reach this keyframe from the arm's previous one, at speed 1
     "with_previous": false,     # optional: start together with the previous keyframe (other arm)
     "note": "..."}              # optional: what the teacher did

An object's frame is its base position and its yaw about world z, as they are when the skill
starts: a skill taught at one layout replays at another. ``home`` is the arm's rest pose, reached
by a joint-space move to the home joint angles (as a robot's "go home" does), not a Cartesian one.
The tool site sits between the fingertips, z out of the gripper, y along the closing direction.

Keyframes run one after another, each arm following only its own; ``with_previous`` lets the
other arm move at the same time. A keyframe whose gripper goes from open to closed is a grasp of
the keyframe's frame object (the gripper closes over the duration, the pose held); one that goes
from closed to open is a release. Every arm a skill moves must end at ``home``, open.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.tasks.tea.scene import ARMS, GRASPABLE, TEA_OBJECTS

SKILLS_DIR = Path(__file__).parent / "skills"
FORMAT = "tlfd-keyframe-skill"
VERSION = 1
HOME_FRAME = "home"
FRAMES = (HOME_FRAME, *TEA_OBJECTS, "oven_knob")
GRIPPER_STATES = ("open", "closed")


@dataclass(frozen=True)
class Keyframe:
    """One taught pose of one arm's tool site, relative to a frame, and the gripper state there."""

    arm: str
    frame: str
    position: np.ndarray
    quaternion: np.ndarray
    gripper_closed: bool
    duration: float
    with_previous: bool = False
    note: str = ""


@dataclass(frozen=True)
class KeyframeTrajectory:
    """A skill's keyframes in the order they were taught."""

    label: str
    keyframes: tuple[Keyframe, ...]
    doc: str = ""

    @property
    def arms(self) -> tuple[str, ...]:
        """The arms the skill moves, in :data:`ARMS` order."""
        return tuple(arm for arm in ARMS if any(k.arm == arm for k in self.keyframes))

    @property
    def frames(self) -> tuple[str, ...]:
        """The object frames the keyframes refer to."""
        return tuple(sorted({k.frame for k in self.keyframes} - {HOME_FRAME}))

    def duration(self, speed: float = 1.0) -> float:
        """Length of the skill in seconds at ``speed``."""
        starts = keyframe_start_times(self, speed)
        return max(start + k.duration / speed for start, k in zip(starts, self.keyframes))


def keyframe_start_times(trajectory: KeyframeTrajectory, speed: float = 1.0) -> list[float]:
    """When each keyframe's motion starts, seconds from the skill's start."""
    starts: list[float] = []
    previous_start, previous_end = 0.0, 0.0
    for keyframe in trajectory.keyframes:
        start = previous_start if keyframe.with_previous else previous_end
        starts.append(start)
        previous_start, previous_end = start, max(previous_end, start + keyframe.duration / speed)
    return starts


def skill_path(label: str) -> Path:
    return SKILLS_DIR / f"{label}.json"


def load_skill(label: str, directory: Path = SKILLS_DIR) -> KeyframeTrajectory:
    """Read and validate ``<directory>/<label>.json``."""
    return load_trajectory(directory / f"{label}.json", label)


def load_trajectory(path: str | Path, label: str | None = None) -> KeyframeTrajectory:
    """Read a skill file; every error names the file, the keyframe and the field."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read skill file ({exc})") from exc
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise ValueError(f"{path}: expected format {FORMAT!r} version {VERSION}, got "
                         f"{doc.get('format')!r} version {doc.get('version')!r}")
    if label is not None and doc.get("skill") != label:
        raise ValueError(f"{path}: field 'skill' is {doc.get('skill')!r}, expected {label!r}")
    raw = doc.get("keyframes")
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"{path}: field 'keyframes' must be a non-empty list")
    keyframes = tuple(_parse_keyframe(path, i, entry) for i, entry in enumerate(raw))
    trajectory = KeyframeTrajectory(str(doc["skill"]), keyframes, str(doc.get("doc", "")))
    _check_sequence(path, trajectory)
    return trajectory


def _parse_keyframe(path: Path, index: int, entry: dict) -> Keyframe:
    where = f"{path}: keyframe {index}"
    if not isinstance(entry, dict):
        raise ValueError(f"{where}: expected an object")
    missing = {"arm", "frame", "pos", "quat", "gripper", "duration"} - set(entry)
    if missing:
        raise ValueError(f"{where}: missing fields {sorted(missing)}")
    unknown = set(entry) - {"arm", "frame", "pos", "quat", "gripper", "duration", "with_previous", "note"}
    if unknown:
        raise ValueError(f"{where}: unknown fields {sorted(unknown)}")
    if entry["arm"] not in ARMS:
        raise ValueError(f"{where}: field 'arm' is {entry['arm']!r}, expected one of {ARMS}")
    if entry["frame"] not in FRAMES:
        raise ValueError(f"{where}: field 'frame' is {entry['frame']!r}, expected one of {FRAMES}")
    if entry["gripper"] not in GRIPPER_STATES:
        raise ValueError(f"{where}: field 'gripper' is {entry['gripper']!r}, expected 'open' or 'closed'")
    position = np.asarray(entry["pos"], dtype=float)
    quaternion = np.asarray(entry["quat"], dtype=float)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ValueError(f"{where}: field 'pos' must be 3 finite numbers (metres)")
    if quaternion.shape != (4,) or abs(np.linalg.norm(quaternion) - 1.0) > 1e-3:
        raise ValueError(f"{where}: field 'quat' must be a unit quaternion [w, x, y, z]")
    duration = entry["duration"]
    if not isinstance(duration, (int, float)) or not 0.0 < duration <= 30.0:
        raise ValueError(f"{where}: field 'duration' must be seconds in (0, 30], got {duration!r}")
    return Keyframe(entry["arm"], entry["frame"], position, quaternion / np.linalg.norm(quaternion),
                    entry["gripper"] == "closed", float(duration), bool(entry.get("with_previous", False)),
                    str(entry.get("note", "")))


def _check_sequence(path: Path, trajectory: KeyframeTrajectory) -> None:
    """Grasps name a graspable frame, arms' keyframes do not overlap, every arm ends home and open."""
    if trajectory.keyframes[0].with_previous:
        raise ValueError(f"{path}: keyframe 0 cannot start 'with_previous'")
    starts = keyframe_start_times(trajectory)
    closed = {arm: False for arm in ARMS}
    busy_until = {arm: 0.0 for arm in ARMS}
    for i, (start, keyframe) in enumerate(zip(starts, trajectory.keyframes)):
        if keyframe.gripper_closed and not closed[keyframe.arm] and keyframe.frame not in GRASPABLE:
            raise ValueError(f"{path}: keyframe {i} closes the {keyframe.arm} gripper in frame "
                             f"{keyframe.frame!r}, which cannot be grasped (expected one of {GRASPABLE})")
        if start < busy_until[keyframe.arm] - 1e-9:
            raise ValueError(f"{path}: keyframe {i} starts while the {keyframe.arm} arm is still "
                             f"moving to its previous keyframe")
        closed[keyframe.arm] = keyframe.gripper_closed
        busy_until[keyframe.arm] = start + keyframe.duration
    for arm in trajectory.arms:
        last = [k for k in trajectory.keyframes if k.arm == arm][-1]
        if last.frame != HOME_FRAME or last.gripper_closed:
            raise ValueError(f"{path}: the {arm} arm must end at frame 'home' with its gripper open")
