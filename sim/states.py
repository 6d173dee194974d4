"""Recording the robot's state at each video frame into an episode's ``states.npz``
(:mod:`formats.states` declares the file; each task names its robot's joints, actuators and end
effectors)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from formats.states import EpisodeStates, StateSchema, write_states


class StateRecorder:
    """Keeps the named joints' positions and velocities, the actuators' commands and the sites'
    poses of each frame it is given, and writes them when the episode ends."""

    def __init__(self, model: mujoco.MjModel, schema: StateSchema):
        self.schema = schema
        joints = [model.joint(name) for name in schema.joints]
        if any(model.jnt_type[j.id] in (mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL) for j in joints):
            raise ValueError("a state joint must be a hinge or a slide (one coordinate)")
        self._qpos = np.array([model.jnt_qposadr[j.id] for j in joints])
        self._qvel = np.array([model.jnt_dofadr[j.id] for j in joints])
        self._ctrl = np.array([model.actuator(name).id for name in schema.actions])
        self._sites = np.array([model.site(name).id for name in schema.end_effectors], dtype=int)
        self._rows: list[np.ndarray] = []
        self._quaternion = np.empty(4)

    def record(self, data: mujoco.MjData) -> None:
        """Keep the state of ``data`` now (one video frame's)."""
        poses = np.empty((len(self._sites), 7))
        for k, site in enumerate(self._sites):
            poses[k, :3] = data.site_xpos[site]
            mujoco.mju_mat2Quat(self._quaternion, data.site_xmat[site])
            poses[k, 3:] = self._quaternion
        self._rows.append(np.concatenate([data.qpos[self._qpos], data.qvel[self._qvel], data.ctrl[self._ctrl],
                                          poses.ravel()]))

    @property
    def frames(self) -> int:
        return len(self._rows)

    def states(self) -> EpisodeStates:
        """The frames recorded so far, as float32 arrays."""
        joints, actions, sites = len(self._qpos), len(self._ctrl), len(self._sites)
        table = np.asarray(self._rows, dtype=np.float32).reshape(len(self._rows), 2 * joints + actions + 7 * sites)
        return EpisodeStates(joint_position=table[:, :joints], joint_velocity=table[:, joints:2 * joints],
                             action=table[:, 2 * joints:2 * joints + actions],
                             end_effector_pose=table[:, 2 * joints + actions:].reshape(len(table), sites, 7))

    def write(self, path: str | Path) -> Path:
        return write_states(path, self.states())
