"""The robot's state at every video frame (``states.npz``, dataset version 3): declared once, written
by ``sim``, read by learners and the LeRobot export.

``dataset.json`` names what the columns are (``states``: :class:`StateSchema`), each episode's
``meta.json`` names its file (``"states": "states.npz"``), and the file holds, for the ``F`` frames
of the episode's video (row ``k`` is the state when frame ``k`` was filmed)::

    joint_position     (F, J) float32   every robot joint (rad, or m for a slide joint)
    joint_velocity     (F, J) float32   their velocities (rad/s, m/s)
    action             (F, A) float32   the commanded joint targets: each position actuator's ``ctrl``
    end_effector_pose  (F, E, 7) float32  each end effector's x y z (m) and quaternion w x y z (world)

``E`` is 0 for a robot whose end effectors the task does not name (the greeting's NAO). The file
is a standard ``.npz`` without pickles, written with fixed zip timestamps so that the same states
give the same bytes.
"""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.errors import DatasetError

STATES_FILE = "states.npz"
POSE_FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz")
ARRAYS = ("joint_position", "joint_velocity", "action", "end_effector_pose")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # zip's earliest date: the bytes do not depend on when they were written


@dataclass(frozen=True)
class StateSchema:
    """The names of a dataset's state columns (``dataset.json``'s ``states``)."""

    joints: tuple[str, ...]
    actions: tuple[str, ...]
    end_effectors: tuple[str, ...] = ()
    robot: str = ""  # the robot's name (LeRobot's robot_type)

    def to_json(self) -> dict[str, Any]:
        return {"file": STATES_FILE, "robot": self.robot, "joints": list(self.joints), "actions": list(self.actions),
                "end_effectors": list(self.end_effectors), "pose": list(POSE_FIELDS)}

    @staticmethod
    def from_json(record: Any, where: str) -> "StateSchema":
        """The schema in ``dataset.json``'s ``states``, or a DatasetError naming what is wrong."""
        if not isinstance(record, dict):
            raise DatasetError(f"{where}: field 'states' must be an object")
        names = {}
        for key in ("joints", "actions", "end_effectors"):
            value = record.get(key)
            if not (isinstance(value, list) and all(isinstance(n, str) and n for n in value)
                    and len(set(value)) == len(value)):
                raise DatasetError(f"{where}: field 'states.{key}' must be a list of distinct names, got {value!r}")
            names[key] = tuple(value)
        if not names["joints"] or not names["actions"]:
            raise DatasetError(f"{where}: field 'states' must name at least one joint and one action")
        if record.get("pose", list(POSE_FIELDS)) != list(POSE_FIELDS):
            raise DatasetError(f"{where}: field 'states.pose' must be {list(POSE_FIELDS)}")
        robot = record.get("robot", "")
        if not isinstance(robot, str):
            raise DatasetError(f"{where}: field 'states.robot' must be a string, got {robot!r}")
        return StateSchema(names["joints"], names["actions"], names["end_effectors"], robot)

    def shapes(self, frames: int) -> dict[str, tuple[int, ...]]:
        """Each array's shape for an episode of ``frames`` frames."""
        joints = len(self.joints)
        return {"joint_position": (frames, joints), "joint_velocity": (frames, joints),
                "action": (frames, len(self.actions)), "end_effector_pose": (frames, len(self.end_effectors), 7)}


@dataclass(frozen=True)
class EpisodeStates:
    """One episode's states, as :data:`ARRAYS` (float32, a row per video frame)."""

    joint_position: np.ndarray
    joint_velocity: np.ndarray
    action: np.ndarray
    end_effector_pose: np.ndarray

    @property
    def frames(self) -> int:
        return len(self.joint_position)

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in ARRAYS}


def write_states(path: str | Path, states: EpisodeStates) -> Path:
    """Write ``states`` to ``path`` (an ``.npz``, through a temporary name and a rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, array in states.arrays().items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.ascontiguousarray(array, dtype=np.float32), allow_pickle=False)
            archive.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME), buffer.getvalue())
    os.replace(tmp, path)
    return path


def check_states(path: Path, schema: StateSchema, frames: Any, add: Callable[[str], None]) -> EpisodeStates | None:
    """Report (through ``add``) what is wrong with the states file ``path``: missing, unreadable, an
    array missing or of another shape than ``schema`` and the episode's ``frames`` say, or a value
    that is not finite. Returns the states when nothing is."""
    if not path.is_file():
        add(f"{path}: missing (meta.json names it)")
        return None
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in ARRAYS if name in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as error:
        add(f"{path}: not a readable states archive ({error})")
        return None
    count = frames if isinstance(frames, int) and not isinstance(frames, bool) else None
    expected = schema.shapes(count if count is not None else -1)
    whole = True
    for name in ARRAYS:
        if name not in arrays:
            add(f"{path}: no array '{name}' (expected {list(ARRAYS)})")
            whole = False
            continue
        array, shape = arrays[name], expected[name]
        if array.dtype != np.float32 or array.ndim != len(shape) or array.shape[1:] != shape[1:] \
                or (count is not None and array.shape[0] != count):
            wanted = [count if count is not None else "frames", *shape[1:]]
            add(f"{path}: '{name}' is {array.dtype}{list(array.shape)}, expected float32{wanted} "
                f"(dataset.json's states and meta.json's frames)")
            whole = False
        elif not np.isfinite(array).all():
            add(f"{path}: '{name}' holds values that are not finite (first at frame "
                f"{int(np.argwhere(~np.isfinite(array))[0][0])})")
            whole = False
    return EpisodeStates(**arrays) if whole else None


def read_states(folder: str | Path, header: dict[str, Any], meta: dict[str, Any]) -> EpisodeStates:
    """The states of the episode in ``folder``, checked against ``dataset.json`` (``header``) and
    ``meta.json``; a DatasetError when the dataset has none (version 2, or a task that records
    none) or the file is wrong."""
    folder = Path(folder)
    if "states" not in header or not isinstance(meta.get("states"), str):
        version = header.get("version")
        raise DatasetError(f"{folder}: this episode has no per-frame robot states (dataset version {version}"
                           f"{'; generate it again for states' if isinstance(version, int) and version < 3 else ''})")
    schema = StateSchema.from_json(header["states"], str(folder.parent.parent / "dataset.json"))
    problems: list[str] = []
    states = check_states(folder / meta["states"], schema, meta.get("frames"), problems.append)
    if states is None:
        raise DatasetError(problems[0])
    return states

