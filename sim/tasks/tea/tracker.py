"""The mink tracker: replays keyframe trajectories on the YuMi-style robot's two arms.

Targets between keyframes follow mink's SE(3) interpolation (``SE3.interpolate``, a screw motion)
under the minimum-jerk timing law, so the tool starts and stops each keyframe at rest, as a
taught motion does. Each IK interval (20 ms in :class:`~sim.tasks.tea.world.TeaWorld`) one differential-IK step is solved with a
:class:`mink.FrameTask` per tool site, a :class:`mink.PostureTask` towards home, configuration
and velocity limits and a :class:`mink.CollisionAvoidanceLimit` between the arms and against the
table top; the joint angles it integrates are the position servos' commands.

IK runs on a model of the robot and the table top alone (18 DoF instead of the scene's 55): the
free objects have no place in the arm's QP, and each solve is cheaper without them.
"""

from __future__ import annotations

from ctypes import c_int
from dataclasses import dataclass

import daqp
import mink
import mujoco
import numpy as np

from sim.tasks.joint_motion import minimum_jerk
from sim.tasks.tea.scene import (
    ARMS,
    ROBOT_PREFIX,
    ROBOT_XML,
    TABLE_HEIGHT,
    TABLE_XML,
    arm_joints,
    tool_site,
)

# Links whose collision geoms take part in collision avoidance (forearm, wrist, gripper).
_ARM_AVOIDANCE_LINKS = ("link_4", "link_5", "link_6", "gripper")
_TABLE_AVOIDANCE_LINKS = ("link_6", "gripper")


@dataclass(frozen=True)
class TrackerConfig:
    """Weights and limits of the tracking IK."""

    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3  # at 1e-2 the pull to home stalls the tool short of its target
    joint_target_cost: float = 1.0  # an arm moving in joint space (back to rest): its posture weight
    joint_speed: float = 2.5  # rad/s for every arm joint (the real YuMi's are 3-6 rad/s)
    damping: float = 1e-5
    arm_clearance: float = 0.01  # metres kept between the two arms
    table_clearance: float = 0.005
    solver: str = "daqp"


class ScrewMotion:
    """The path of mink's ``SE3.interpolate`` from ``start`` to ``end``, with its twist computed once.

    ``start.interpolate(end, alpha)`` is ``start @ SE3.exp(alpha * (start.inverse() @ end).log())``;
    a keyframe segment asks for fifty poses a second along one such path, so the twist (the
    inverse, the product and the logarithm) is kept, and :meth:`at` gives the same poses, to the
    bit, for an exponential and one product.
    """

    def __init__(self, start: mink.SE3, end: mink.SE3):
        self.start = start
        self.twist = (start.inverse() @ end).log()

    def at(self, alpha: float) -> mink.SE3:
        return self.start @ mink.SE3.exp(alpha * self.twist)

    def smooth(self, phase: float) -> mink.SE3:
        """The pose ``phase`` (0..1) of the way along under the minimum-jerk law."""
        return self.at_law(float(minimum_jerk(phase)))

    def at_law(self, law: float) -> mink.SE3:
        """The pose at ``law``, the timing law's value (clipped to 0..1 against rounding)."""
        return self.at(min(1.0, max(0.0, law)))


def solve_ik(configuration: mink.Configuration, tasks: list, dt: float, solver: str, damping: float,
             limits: list) -> np.ndarray:
    """``mink.solve_ik`` (the velocity of one differential-IK step), with DAQP called directly.

    The QP is mink's own (``mink.build_ik``), and DAQP gets it exactly as qpsolvers' wrapper passes
    it (inequalities ``G dq <= h`` and lower bounds of -1e30), so the answer is the same to the bit.
    What is left out is overhead paid at 50 solves a second: qpsolvers' checks of the problem and
    its result objects, and ``Configuration.check_limits``, whose only effect is a log line (the
    QP's ``ConfigurationLimit`` keeps the joints within their ranges). Other solvers go through
    ``mink.solve_ik``.
    """
    if solver != "daqp":
        return mink.solve_ik(configuration, tasks, dt, solver, damping=damping, limits=limits)
    problem = mink.build_ik(configuration, tasks, dt, damping=damping, limits=limits)
    G, h = problem.G, problem.h
    if G is None:
        G, h = np.zeros((0, problem.q.size)), np.zeros(0)
    x, _, exitflag, _ = daqp.solve(problem.P, problem.q, G, h, np.full(h.size, -1e30), np.zeros(h.size, dtype=c_int),
                                   primal_start=None)
    if exitflag <= 0:
        raise mink.NoSolutionFound(solver)
    return x / dt


class _VelocityLimit(mink.VelocityLimit):
    """mink's velocity limit, whose constraint (the same for every configuration) is built once per ``dt``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._constraints: dict[float, mink.limits.Constraint] = {}

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.limits.Constraint:
        constraint = self._constraints.get(dt)
        if constraint is None:
            constraint = self._constraints[dt] = super().compute_qp_inequalities(configuration, dt)
        return constraint


def se3_from_matrix(rotation: np.ndarray, position: np.ndarray) -> mink.SE3:
    return mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), np.asarray(position, float))


def build_ik_model() -> mujoco.MjModel:
    """The robot standing on a bare table top, with the scene's names (``yumi/...``, ``table_top``)."""
    spec = mujoco.MjSpec()
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # the robot's, so attaching keeps it
    table = mujoco.MjSpec.from_file(str(TABLE_XML)).geom("table_top")
    spec.worldbody.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX, pos=table.pos, size=table.size)
    mount = spec.worldbody.add_site(name="robot_mount", pos=[0.0, 0.0, TABLE_HEIGHT])
    robot = mujoco.MjSpec.from_file(str(ROBOT_XML))
    robot.delete(robot.key("home"))
    spec.attach(robot, site=mount, prefix=ROBOT_PREFIX)
    return spec.compile()


def _collision_geoms(model: mujoco.MjModel, arm: str, links: tuple[str, ...]) -> list[int]:
    bodies = [model.body(f"{ROBOT_PREFIX}{arm}_{link}").id for link in links]
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies and model.geom_contype[g]]


class DualArmTracker:
    """Differential IK for both tool sites at once; keeps the commanded joint angles between calls."""

    def __init__(self, home_qpos: dict[str, float], config: TrackerConfig = TrackerConfig()):
        """``home_qpos``: every robot joint's home angle, by its scene name (``yumi/left_joint_1``...)."""
        self.config = config
        self.model = build_ik_model()
        self.configuration = mink.Configuration(self.model)
        self._qpos_address = {name: int(self.model.jnt_qposadr[self.model.joint(name).id]) for name in home_qpos}
        home = self.model.qpos0.copy()
        for name, value in home_qpos.items():
            home[self._qpos_address[name]] = value
        self.home_q = home
        self.frame_tasks = {arm: mink.FrameTask(tool_site(arm), "site", position_cost=config.position_cost,
                                                orientation_cost=config.orientation_cost) for arm in ARMS}
        self._arm_qpos = {arm: np.array([self._qpos_address[j] for j in arm_joints(arm)]) for arm in ARMS}
        self._tool_site = {arm: self.model.site(tool_site(arm)).id for arm in ARMS}
        self.command_joints = tuple(joint for arm in ARMS for joint in arm_joints(arm))  # the servos' joints
        self.command_qpos = np.array([self._qpos_address[j] for j in self.command_joints])  # their place in q
        self._arm_dofs = {arm: np.array([int(self.model.jnt_dofadr[self.model.joint(j).id]) for j in arm_joints(arm)])
                          for arm in ARMS}
        self._posture_cost = np.full(self.model.nv, config.posture_cost)
        self._posture_target = home.copy()
        self._joint_targeted = dict.fromkeys(ARMS, False)
        self.posture = mink.PostureTask(self.model, cost=self._posture_cost)
        self.posture.set_target(home)
        self._scratch = mink.Configuration(self.model, home)
        speeds = {joint: config.joint_speed for arm in ARMS for joint in arm_joints(arm)}
        left, right = (_collision_geoms(self.model, arm, _ARM_AVOIDANCE_LINKS) for arm in ARMS)
        table = [self.model.geom("table_top").id]
        self.limits = [
            mink.ConfigurationLimit(self.model),
            _VelocityLimit(self.model, speeds),
            mink.CollisionAvoidanceLimit(self.model, [(left, right)], minimum_distance_from_collisions=config.arm_clearance,
                                         collision_detection_distance=config.arm_clearance + 0.04),
            mink.CollisionAvoidanceLimit(
                self.model, [(_collision_geoms(self.model, arm, _TABLE_AVOIDANCE_LINKS), table) for arm in ARMS],
                minimum_distance_from_collisions=config.table_clearance,
                collision_detection_distance=config.table_clearance + 0.03),
        ]
        self.reset()

    def reset(self) -> None:
        """Command home again."""
        self.configuration.update(self.home_q.copy())
        for arm in ARMS:
            self.set_joint_target(arm, None)

    def arm_q(self, arm: str) -> np.ndarray:
        """The commanded angles of ``arm``'s joints (joint 1 to 7)."""
        return self.configuration.q[self._arm_qpos[arm]].copy()

    def home_arm_q(self, arm: str) -> np.ndarray:
        return self.home_q[self._arm_qpos[arm]].copy()

    def pose_at(self, arm: str, arm_q: np.ndarray) -> mink.SE3:
        """Where ``arm``'s tool site would be with its joints at ``arm_q`` (the other arm as commanded)."""
        q = self.configuration.q.copy()
        q[self._arm_qpos[arm]] = arm_q
        self._scratch.update(q)
        return self._scratch.get_transform_frame_to_world(tool_site(arm), "site")

    def set_joint_target(self, arm: str, arm_q: np.ndarray | None) -> None:
        """Track ``arm`` in joint space towards ``arm_q`` as well as its tool target (``None``: stop).

        A move back to rest is a joint-space move: the tool's rest pose alone can leave a long
        manipulation's posture stuck (after pouring milk near the robot's centre the left elbow
        can sit at its joint limit, short of the rest pose, with no Cartesian way round). The
        caller sets the tool target to :meth:`pose_at` of the same angles, so the two tasks agree
        and every limit of the QP (speeds, collisions) still holds.
        """
        if arm_q is None and not self._joint_targeted[arm]:
            return  # already plain Cartesian tracking: nothing to change on this tick
        self._joint_targeted[arm] = arm_q is not None
        dofs, qpos = self._arm_dofs[arm], self._arm_qpos[arm]
        if arm_q is None:
            self._posture_cost[dofs] = self.config.posture_cost
            self._posture_target[qpos] = self.home_q[qpos]
        else:
            self._posture_cost[dofs] = self.config.joint_target_cost
            self._posture_target[qpos] = arm_q
        self.posture.set_cost(self._posture_cost)
        self.posture.set_target(self._posture_target)

    def commanded_pose(self, arm: str) -> mink.SE3:
        """Where the commanded joint angles put the ``arm`` tool site."""
        return self.configuration.get_transform_frame_to_world(tool_site(arm), "site")

    def track(self, targets: dict[str, mink.SE3], dt: float) -> dict[str, float]:
        """One IK step of ``dt`` seconds towards ``targets``; returns each arm's remaining position error (m).

        Raises :class:`mink.NoSolutionFound` when the QP has no solution (the caller decides what
        that means for the skill).
        """
        for arm in ARMS:
            self.frame_tasks[arm].set_target(targets[arm])
        tasks = [*self.frame_tasks.values(), self.posture]
        velocity = solve_ik(self.configuration, tasks, dt, self.config.solver, self.config.damping, self.limits)
        self.configuration.integrate_inplace(velocity, dt)
        tools = self.configuration.data.site_xpos  # commanded_pose(arm).translation(), without the SE3
        return {arm: float(np.linalg.norm(tools[self._tool_site[arm]] - targets[arm].translation())) for arm in ARMS}

    def follow_error(self, arm: str, path: list[mink.SE3 | None], dt: float, marks: list[int],
                     settle: int = 10) -> list[tuple[float, float]]:
        """A dry run of :meth:`track` for ``arm``: whether it can follow ``path`` from the commanded pose.

        One IK step of ``dt`` towards each pose of ``path`` in turn, as the tracker steps, with its
        costs, posture and every one of its limits (speeds and collisions included); the other arm
        holds its commanded pose. ``None`` in ``path`` is a joint-space move back to rest (the arm's
        joints set to home). After each pose whose index is in ``marks`` (a keyframe's end) up to
        ``settle`` more steps towards it (the next keyframe starts at rest), then its (position m,
        rotation rad) error is recorded. A step without a QP solution ends the run: an infinite
        error at every mark from there. The commanded configuration is left as it was.

        It costs a solve per 20 ms of motion, so :class:`~sim.tasks.tea.world.TeaWorld` runs it only
        when :meth:`reach_error` finds a keyframe out of reach: its big strides can stall in a local
        minimum that a difference of one ulp in the start decides.
        """
        scratch, task, hold = self._dry_run_tasks(arm, self.config.position_cost, self.config.orientation_cost)
        posture = mink.PostureTask(self.model, cost=self.config.posture_cost)
        posture.set_target(self.home_q)
        wanted, errors = set(marks), []
        for i, pose in enumerate(path):
            if pose is None:
                q = scratch.q.copy()
                q[self._arm_qpos[arm]] = self.home_q[self._arm_qpos[arm]]
                scratch.update(q)
                pose = scratch.get_transform_frame_to_world(tool_site(arm), "site")
            task.set_target(pose)
            for _ in range(1 + (settle if i in wanted else 0)):
                try:
                    velocity = solve_ik(scratch, [task, hold, posture], dt, self.config.solver, self.config.damping,
                                        self.limits)
                except mink.NoSolutionFound:
                    return errors + [(float("inf"), float("inf"))] * (len(marks) - len(errors))
                scratch.integrate_inplace(velocity, dt)
            if i in wanted:
                error = task.compute_error(scratch)
                errors.append((float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))))
        return errors

    def _dry_run_tasks(self, arm: str, position_cost: float,
                       orientation_cost: float) -> tuple[mink.Configuration, mink.FrameTask, mink.FrameTask]:
        """A scratch copy of the commanded configuration, a frame task for ``arm``'s tool and one that
        holds the other arm's tool where it is commanded (the dry runs' set-up)."""
        scratch = mink.Configuration(self.model, self.configuration.q.copy())
        task = mink.FrameTask(tool_site(arm), "site", position_cost=position_cost, orientation_cost=orientation_cost)
        other = ARMS[1 - ARMS.index(arm)]
        hold = mink.FrameTask(tool_site(other), "site", position_cost=position_cost, orientation_cost=orientation_cost)
        hold.set_target_from_configuration(scratch)
        return scratch, task, hold

    def reach_error(self, arm: str, targets: list[mink.SE3], iterations: int = 80, step: float = 0.05,
                    waypoints: int = 8, waypoint_iterations: int = 6) -> list[tuple[float, float]]:
        """Whether ``arm`` can reach ``targets`` in turn from the commanded pose, without moving.

        The check follows the path the tracker will take: from each pose to the next it passes
        ``waypoints`` poses of the SE(3) interpolation (``waypoint_iterations`` IK steps each),
        then converges on the target with up to ``iterations`` steps. Jumping straight to a
        distant target instead can leave the static IK at a joint limit the smooth motion never
        meets, and report a reachable pose (a pour pose back to the pitcher's place) out of reach.

        Returns (position m, rotation rad) errors at each target; the commanded configuration is
        left as it was.
        """
        scratch, task, hold = self._dry_run_tasks(arm, 1.0, 1.0)
        limits = self.limits[:2]
        previous = scratch.get_transform_frame_to_world(tool_site(arm), "site")

        def solve(target: mink.SE3, steps: int) -> None:
            task.set_target(target)
            for _ in range(steps):
                velocity = solve_ik(scratch, [task, hold, self.posture], step, self.config.solver, 1e-6, limits)
                scratch.integrate_inplace(velocity, step)
                error = task.compute_error(scratch)
                if np.linalg.norm(error[:3]) < 0.001 and np.linalg.norm(error[3:]) < 0.01:
                    break

        errors = []
        for target in targets:
            for j in range(1, waypoints):
                solve(previous.interpolate(target, j / waypoints), waypoint_iterations)
            solve(target, iterations)
            error = task.compute_error(scratch)
            errors.append((float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))))
            previous = target
        return errors
