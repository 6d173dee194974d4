"""The tea world: the scene, the mink tracker, the keyframe skills and the effects, stepped together.

:class:`TeaWorld` is what a demonstrator and the closed loop drive: ``start_skill(label)`` then
``step()`` until ``skill_running`` is false (or ``run_skill``), with ``task_state()`` read from
the simulator's effects (:mod:`sim.tasks.tea.effects`), never from the skills' word.

Timing: the control tick is 1/:data:`TeaWorld.CONTROL_HZ` = 4 ms, two 2 ms physics steps, and the
servos get a new set of position commands every tick (250 Hz, whole physics steps; 200 Hz would
be 2.5 steps). The IK runs once an interval of :data:`TeaWorld.TICKS_PER_SOLVE` ticks (20 ms,
50 Hz): each solve aims at the targets of the interval's end, and the ticks in between command
joint angles and gripper openings interpolated linearly towards that solve's. The targets are
minimum-jerk curves, smooth on that scale, and one solve where five were tracks as closely
(measured from random starts: mean error 4.0 mm against 4.3 with the IK at 250 Hz, the largest
20 mm against 21; the servos now get the command of the tick's end, not of its start). At 25 Hz
the means were as good but a demonstration's pour peaked at 27.6 mm (25.3 at 250 Hz, 25.8 at
50 Hz). ``benchmarks/profile_tea.py`` showed the 250 Hz IK as the largest cost after the physics.
The tracking error is still measured every tick (the tool's position after the tick against the
target at the tick's start, the target's position interpolated between the solves'), checked at
the interval's end; the effects are read at each interval's end and when a skill ends (every
20 ms: pouring, steeping and stirring accumulate over the interval as they did tick by tick).

A skill resolves its keyframes against the objects' poses when it starts, checks that the objects
stand upright, that no gripper still holds something and that the IK reaches every keyframe, and
fails at once with a reason otherwise. While it runs it fails, and stops where it is, when a
gripper closes on nothing, when the IK cannot converge on its target or when the arm cannot
follow it. A skill that runs to the end succeeds when its effect holds in the task state. Grasps
are weld equalities switched on when the fingers have closed on the object (see
:func:`sim.tasks.tea.scene.attach_grasp`); they are switched off when the gripper opens. A failed
skill keeps what it holds.

:meth:`TeaWorld.start_recovery` is the executor's step after a failed skill (not a sub-task, and
no keyframe file: its motions are built from where the arms are). One arm after the other, an arm
that holds something carries it back, level, to the pose it was grasped from (at the height it
is at, at least :data:`RECOVERY_CLEARANCE` over that pose), sets it down and lets go (the oven
knob, which is not free, is let go where it is); an arm whose fingers closed on
nothing opens them; then each lifts its hand and goes back to rest, as the skills end. The arm
that holds nothing moves first, out of the way. It runs like a skill (same IK, same failure
checks), labelled :data:`RECOVER`, and succeeds when no gripper holds anything at its end.

``grasp_slip`` injects a fault for tests of recovery: each grasp fails with that probability when
the fingers close (drawn from ``fault_rng``), and the skill stops there as when they close on
nothing. With the default 0 nothing is drawn and the world is as without it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import mink
import mujoco
import numpy as np

from sim.tasks.joint_motion import minimum_jerk
from sim.tasks.tea.keyframes import HOME_FRAME, KeyframeTrajectory, keyframe_start_times, load_skill
from sim.perturb import NO_PERTURBATION, Perturbation
from sim.tasks.tea.effects import TeaEffects
from sim.tasks.tea.recipes import COUNTABLE
from sim.tasks.tea.perturbations import OCCLUDER_BODY, object_scale, occluder_position
from sim.tasks.tea.scene import (
    ARMS,
    GRIPPER_CLOSED,
    GRIPPER_OPEN,
    HOME_KEY,
    ROBOT_PREFIX,
    TEA_OBJECTS,
    attach_grasp,
    build_tea_spec,
    finger_pad_geoms,
    gripper_actuator,
    held_body,
    release_grasp,
    tool_site,
)
from sim.tasks.tea.task import SUBTASKS
from sim.tasks.tea.tracker import DualArmTracker, ScrewMotion, TrackerConfig, se3_from_matrix

GRASP_DISTANCE = 0.006  # each finger pad this close to the object's geoms for a grasp, metres
REACH_TOLERANCE = (0.03, 0.15)  # IK error (m, rad) beyond which a keyframe is out of reach (a stall of 1-2 cm in
# the look-ahead IK is a local minimum the tracker gets past; out of reach is many centimetres)
UPRIGHT_TOLERANCE = 0.35  # rad an object may lean before a skill refuses to handle it
SETTLE_S = 0.3  # held after the last keyframe, before the effect is judged
IK_STALL = (0.02, 0.3)  # IK residual (m) held this long (s): cannot converge
FOLLOW_STALL = (0.05, 0.5)  # tool this far from its target (m) this long (s): cannot follow
RECOVER = "recover"  # the label of :meth:`TeaWorld.start_recovery`'s motion (not a sub-task)
RECOVERY_CLEARANCE = 0.05  # m over its grasp pose a held object is carried back at, at least (it goes at the
# height it is at when higher: a jug lifted 9 cm near the robot's body is out of reach 15 cm up, measured)
HAND_UP = 0.08  # m the hand rises after letting go, before going back to rest


@dataclass(frozen=True)
class SkillStyle:
    """How a demonstrator performs a skill (the caller seeds and samples it)."""

    speed: float = 1.0  # keyframe durations are divided by this (0.8 .. 1.25)
    tremor_m: float = 0.0  # amplitude of a small hand tremor added to the targets (0 .. 0.002)
    tremor_hz: float = 6.0


@dataclass
class SkillResult:
    label: str
    success: bool
    reason: str
    start_s: float
    end_s: float
    tracking_error_mean_m: float
    tracking_error_max_m: float


@dataclass
class _Segment:
    """One keyframe of one arm, resolved to world poses and skill times."""

    index: int
    arm: str
    start: float
    end: float
    pose_from: mink.SE3
    pose_to: mink.SE3
    gripper_from: float
    gripper_to: float
    grasp: str | None  # the body grasped when the segment ends
    releases: bool
    note: str
    homing: bool = False  # back to rest: a joint-space move (see DualArmTracker.set_joint_target)


@dataclass
class _Interval:
    """One IK interval: the servo commands and tool targets at its start and end, interpolated per tick."""

    start_tick: int
    commands: tuple[np.ndarray, np.ndarray]  # the arm joints' then the grippers' commands, at start and end
    positions: tuple[np.ndarray, np.ndarray]  # tool target positions (arms, 3)
    _rows: np.ndarray | None = field(default=None, repr=False)  # commands_at of each tick's end (see command_row)

    @staticmethod
    def hold(tick: int, commands: np.ndarray, positions: np.ndarray) -> "_Interval":
        return _Interval(tick, (commands, commands), (positions, positions))

    def commands_at(self, share: float) -> np.ndarray:
        start, end = self.commands
        return start + share * (end - start)

    def command_row(self, tick: int, ticks_per_solve: int) -> np.ndarray:
        """``commands_at`` the share of the interval ``tick`` is at, clipped to 0..1 as
        :meth:`TeaWorld._share` does: the same numbers, ``commands_at(j / ticks_per_solve)`` for
        j = 0 .. ticks_per_solve, computed once for the interval. Call :meth:`changed` after editing
        ``commands`` in place."""
        if self._rows is None:
            start, end = self.commands
            shares = np.arange(ticks_per_solve + 1) / ticks_per_solve
            self._rows = start + shares[:, None] * (end - start)
        return self._rows[min(max(tick - self.start_tick, 0), ticks_per_solve)]

    def changed(self) -> None:
        """``commands`` were edited in place: forget the rows computed from them."""
        self._rows = None

    def positions_at(self, share: float) -> np.ndarray:
        start, end = self.positions
        return start + share * (end - start)


@dataclass
class _RunningSkill:
    label: str
    start_s: float
    duration: float
    segments: dict[str, list[_Segment]]
    tremor_amplitude: float
    tremor_hz: float
    tremor_phase: np.ndarray  # (arms, axes, 2)
    events: list = field(default_factory=list)  # (skill time, arm, segment): releases at starts, grasps at ends
    events_done: int = 0
    errors: list = field(default_factory=list)
    ik_stall_s: dict = field(default_factory=lambda: dict.fromkeys(ARMS, 0.0))
    follow_stall_s: dict = field(default_factory=lambda: dict.fromkeys(ARMS, 0.0))
    no_solution_s: float = 0.0
    homing_from: dict = field(default_factory=dict)  # (arm, keyframe index) -> joint angles at its start
    motions: dict = field(default_factory=dict)  # (arm, keyframe index) -> its ScrewMotion


def _missed(error: tuple[float, float]) -> bool:
    """Whether a reach check's (position m, rotation rad) error is beyond :data:`REACH_TOLERANCE`."""
    return error[0] > REACH_TOLERANCE[0] or error[1] > REACH_TOLERANCE[1]


@lru_cache(maxsize=None)
def _trajectory(label: str) -> KeyframeTrajectory:
    return load_skill(label)


class TeaWorld:
    """The tea scene with its robot, skills and effects; one instance is one episode."""

    CONTROL_HZ = 250
    PHYSICS_STEPS_PER_TICK = 2
    TICKS_PER_SOLVE = 5  # one IK solve per 5 ticks: 50 Hz (see the module docstring)

    def __init__(self, layout_rng: np.random.Generator | None = None, rng: np.random.Generator | None = None,
                 tracker_config: TrackerConfig = TrackerConfig(), grasp_slip: float = 0.0,
                 fault_rng: np.random.Generator | None = None, perturbation: Perturbation = NO_PERTURBATION,
                 counts_repeats: bool = False):
        if not 0.0 <= grasp_slip <= 1.0:
            raise ValueError(f"grasp_slip {grasp_slip} outside 0 .. 1")
        self.grasp_slip = grasp_slip
        # A recipe that repeats a sub-task (sim.tasks.tea.recipes): a counted sub-task done again
        # succeeds by a new occurrence of its effect. Off, a skill is judged by the latched state.
        self.counts_repeats = counts_repeats
        self._fault_rng = fault_rng if fault_rng is not None else np.random.default_rng(1)
        spec = build_tea_spec(layout_rng)
        perturbation.edit_spec(spec)
        self.model = spec.compile()
        perturbation.edit_model(self.model)
        self.perturbation = perturbation
        occluder = perturbation.values.get("occluder")
        self._occluder = (occluder, int(self.model.body_mocapid[self.model.body(OCCLUDER_BODY).id])) if occluder else None
        self.data = mujoco.MjData(self.model)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.dt = 1.0 / self.CONTROL_HZ
        if abs(self.dt - self.PHYSICS_STEPS_PER_TICK * self.model.opt.timestep) > 1e-9:
            raise ValueError(f"control tick {self.dt} s is not {self.PHYSICS_STEPS_PER_TICK} physics steps")
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(HOME_KEY).id)
        mujoco.mj_forward(self.model, self.data)
        robot_joints = [self.model.joint(j).name for j in range(self.model.njnt)
                        if self.model.joint(j).name.startswith(ROBOT_PREFIX)]
        self.tracker = DualArmTracker({j: float(self.data.joint(j).qpos[0]) for j in robot_joints}, tracker_config)
        # The actuators the interval commands: the arm joints' (the tracker's command_joints), the grippers'.
        self._actuators = np.array([self.model.actuator(name).id for name in
                                    (*self.tracker.command_joints, *(gripper_actuator(arm) for arm in ARMS))])
        self._tool_sites = np.array([self.model.site(tool_site(arm)).id for arm in ARMS])
        # Views into ``data`` (they stay valid as long as it does), read or written every tick.
        self._ctrl, self._site_xpos = self.data.ctrl, self.data.site_xpos
        self._home_tool = {arm: self._site_pose(tool_site(arm)) for arm in ARMS}
        self._targets = dict(self._home_tool)  # where the present IK interval takes each tool
        self._gripper = {arm: GRIPPER_OPEN for arm in ARMS}  # and each gripper
        # While a weld holds, the fingers do not touch the held body (scene.attach_grasp): their
        # servos stay at the opening they had closed to, not at the keyframes' "closed".
        self._held_opening = dict.fromkeys(ARMS, GRIPPER_CLOSED)
        self._finger_qpos = {arm: int(self.model.jnt_qposadr[self.model.actuator_trnid[
            self.model.actuator(gripper_actuator(arm)).id, 0]]) for arm in ARMS}
        self._tick = 0
        self._interval = _Interval.hold(0, self._commands(), np.array([self._targets[arm].translation() for arm in ARMS]))
        self._pads = {arm: finger_pad_geoms(self.model, arm) for arm in ARMS}
        # The object-size axis: every tea thing ``scale`` times its size, the keyframes taught in
        # their frames ``scale`` times as far out, the effects read in the nominal things' units.
        self._object_scale = float(perturbation.value("object_size", "scale", 1.0))
        self.effects = TeaEffects(self.model, scale=self._object_scale)
        self.effects.reset(self.model, self.data)
        self._occurred_before = 0  # the running skill's sub-task: its occurrences when it began
        self._effects_time = self.t
        self._tool_trace = np.empty((self.TICKS_PER_SOLVE, len(ARMS), 3))  # tool positions after each tick
        self._follow_shares: dict[tuple[int, int], np.ndarray] = {}  # _check_following's, by (first tick, count)
        self._traced = 0
        self._skill: _RunningSkill | None = None
        self._result: SkillResult | None = None
        self._grasp_pose: dict[str, mink.SE3] = {}  # each arm's tool target when it last grasped

    @property
    def t(self) -> float:
        """Simulation time, seconds."""
        return float(self.data.time)

    @property
    def skill_running(self) -> bool:
        return self._skill is not None

    def skill_result(self) -> SkillResult | None:
        """The last finished skill's result."""
        return self._result

    def start_skill(self, label: str, style: SkillStyle = SkillStyle()) -> None:
        """Begin ``label``; a failed precondition ends it at once (see :meth:`skill_result`)."""
        if label not in SUBTASKS:
            raise ValueError(f"unknown skill {label!r}; expected one of {SUBTASKS}")
        if self._skill is not None:
            raise RuntimeError(f"skill {self._skill.label!r} is still running")
        if not 0.1 <= style.speed <= 10.0:
            raise ValueError(f"style speed {style.speed} outside 0.1 .. 10")
        trajectory = _trajectory(label)
        self._result = None
        mujoco.mj_forward(self.model, self.data)  # poses as they are, even after a caller edited qpos
        reason = self._precondition_failure(trajectory)
        segments = None if reason else self._resolve(trajectory, style.speed)
        if segments is not None:
            reason = self._reach_failure(segments)
        if reason:
            self._result = SkillResult(label, False, reason, self.t, self.t, 0.0, 0.0)
            return
        self._begin(label, segments, style.tremor_m, style.tremor_hz,
                    self.rng.uniform(0.0, 2 * np.pi, size=(len(ARMS), 3, 2)))

    def start_recovery(self) -> bool:
        """Begin the executor's recovery after a failed skill (see the module docstring).

        Returns False when there is nothing to recover (nothing held, both arms at rest with
        their hands open); otherwise its :meth:`skill_result`, labelled :data:`RECOVER`, comes
        when it ends, at once when a pose is out of reach. Draws nothing from ``rng``.
        """
        if self._skill is not None:
            raise RuntimeError(f"skill {self._skill.label!r} is still running")
        self._result = None
        mujoco.mj_forward(self.model, self.data)
        segments = self._recovery_segments()
        if not any(segments.values()):
            return False
        reason = self._reach_failure(segments)
        if reason:
            self._result = SkillResult(RECOVER, False, reason, self.t, self.t, 0.0, 0.0)
        else:
            self._begin(RECOVER, segments, 0.0, 6.0, np.zeros((len(ARMS), 3, 2)))
        return True

    def _begin(self, label: str, segments: dict[str, list[_Segment]], tremor_m: float, tremor_hz: float,
               phases: np.ndarray) -> None:
        duration = max(s.end for arm_segments in segments.values() for s in arm_segments)
        events = sorted(((segment.start if segment.releases else segment.end, arm, segment)
                         for arm in ARMS for segment in segments[arm] if segment.releases or segment.grasp),
                        key=lambda event: event[0])
        self._skill = _RunningSkill(label, self.t, duration + SETTLE_S, segments, tremor_m, tremor_hz, phases, events)
        # A counted sub-task done again (a recipe's repeat) succeeds by a new occurrence of its
        # effect; any other keeps the latched state (choosing it again changes nothing).
        counted = self.counts_repeats and label in COUNTABLE
        self._occurred_before = len(self.effects.occurrences()[label]) if counted else 0

    def step(self) -> None:
        """Advance one control tick: grasps, IK (at an interval's start), position commands, physics
        steps, effects and the following check (at an interval's end)."""
        # Every tick runs this, 250 times a simulated second: it reads ``data`` through the views
        # kept at construction and the servo commands from the interval's rows (the same numbers
        # as ``commands_at(self._share(tick + 1))``, computed once an interval).
        skill, tick, per_solve = self._skill, self._tick, self.TICKS_PER_SOLVE
        failure = None
        if skill is not None:
            elapsed = self.data.time - skill.start_s
            failure = self._skill_events(skill, elapsed)
            if failure is None and tick % per_solve == 0:
                failure = self._solve_interval(skill, elapsed)
        self._ctrl[self._actuators] = self._interval.command_row(tick + 1, per_solve)  # for the tick's end
        if self._occluder is not None:
            self.data.mocap_pos[self._occluder[1]] = occluder_position(self._occluder[0], self.data.time)
        mujoco.mj_step(self.model, self.data, self.PHYSICS_STEPS_PER_TICK)
        self._tick = tick = tick + 1
        if skill is not None:
            np.take(self._site_xpos, self._tool_sites, axis=0, out=self._tool_trace[self._traced])
            self._traced += 1
        now = self.data.time
        ending = skill is not None and (failure is not None or now - skill.start_s >= skill.duration)
        if tick % per_solve == 0 or ending:
            self.effects.update(self.model, self.data, now - self._effects_time)
            self._effects_time = now
            if skill is not None and failure is None:
                failure = self._check_following(skill)
        if skill is None:
            return
        if failure is not None:
            self._finish(skill, False, failure)
        elif now - skill.start_s >= skill.duration:
            self._finish(skill, *self._judge(skill.label))

    def _judge(self, label: str) -> tuple[bool, str]:
        """(success, reason) of a skill that ran to its end: its effect in the task state, or for
        the recovery, that no gripper holds anything."""
        if label == RECOVER:
            held = [f"the {arm} gripper still holds the {body}" for arm in ARMS
                    if (body := held_body(self.model, self.data, arm)) is not None]
            return not held, "; ".join(held)
        if self._occurred_before:  # done before: this run must make it happen once more
            done = len(self.effects.occurrences()[label]) > self._occurred_before
            return done, "" if done else f"effect not achieved again: {self.effects.effect_summary(label)}"
        done = self.effects.task_state()[label]
        return done, "" if done else f"effect not achieved: {self.effects.effect_summary(label)}"

    def abort_skill(self, reason: str) -> None:
        """Stop the running skill where it is, as a failure with ``reason`` (an executor's stop);
        what it holds stays held, as after any failure."""
        if self._skill is None:
            raise RuntimeError("no skill is running")
        self._finish(self._skill, False, reason)

    def run_skill(self, label: str, style: SkillStyle = SkillStyle(),
                  on_tick: Callable[[float], None] | None = None) -> SkillResult:
        """Start ``label`` and step until it ends, calling ``on_tick(t)`` after every tick."""
        self.start_skill(label, style)
        while self.skill_running:
            self.step()
            if on_tick is not None:
                on_tick(self.t)
        return self._result

    def idle(self, seconds: float, on_tick: Callable[[float], None] | None = None) -> None:
        """Hold the present pose for ``seconds`` (a pause between sub-tasks)."""
        for _ in range(int(round(seconds * self.CONTROL_HZ))):
            self.step()
            if on_tick is not None:
                on_tick(self.t)

    def arrange_done(self, labels: tuple[str, ...] | list[str]) -> None:
        """Put the scene in the state that performing ``labels`` leaves, without performing them.

        For tests and for episodes that start midway: the knob turned, the teabag in the cup,
        the liquids and sugar in the cup; the objects the skills put back stay where they are.
        """
        unknown = set(labels) - set(SUBTASKS)
        if unknown:
            raise ValueError(f"unknown sub-tasks {sorted(unknown)}; expected some of {SUBTASKS}")
        oven_on = "turn_on_oven" in labels and "turn_off_oven" not in labels
        self.data.joint("oven_knob").qpos[0] = 1.5 if oven_on else 0.0
        if "add_teabag" in labels:
            cup = self.data.body("cup")
            self.data.joint("teabag").qpos[:] = [*(cup.xpos + [0.0, 0.0, 0.005]), *cup.xquat]
        mujoco.mj_forward(self.model, self.data)
        self.effects.arrange(self.model, self.data, labels)
        self.idle(0.3)

    def task_state(self) -> dict[str, bool]:
        return self.effects.task_state()

    def task_timeline(self) -> dict[str, float | None]:
        return self.effects.timeline()

    def task_occurrences(self) -> dict[str, list[float]]:
        """Each sub-task's occurrence times (a recipe's repeats count: :meth:`TeaEffects.occurrences`)."""
        return self.effects.occurrences()

    def gripper_poses(self) -> dict[str, dict[str, np.ndarray]]:
        """Each tool site's target and actual pose as 4x4 matrices, and the gripper command (m).

        The target is the present one: its position interpolated in the IK interval, its
        orientation the interval's end (at most 20 ms ahead)."""
        share = self._share(self._tick)
        grippers = self._interval.commands_at(share)[-len(ARMS):]
        positions = self._interval.positions_at(share)
        poses = {}
        for a, arm in enumerate(ARMS):
            target = self._targets[arm].as_matrix()
            target[:3, 3] = positions[a]
            poses[arm] = {"target": target, "actual": self._site_pose(tool_site(arm)).as_matrix(),
                          "gripper": np.array(grippers[a])}
        return poses

    def object_poses(self) -> dict[str, list[float]]:
        """Position and quaternion (w, x, y, z) of each free object and of the oven knob's angle."""
        poses = {name: [*map(float, self.data.body(name).xpos), *map(float, self.data.body(name).xquat)]
                 for name in TEA_OBJECTS}
        poses["oven_knob"] = [float(self.effects.state.knob_angle)]
        return poses

    def tracking_error(self) -> dict[str, float]:
        """Each tool site's distance from its target of the last tick (the target at the tick's start), metres."""
        positions = self._interval.positions_at(self._share(self._tick - 1))
        errors = np.linalg.norm(self.data.site_xpos[self._tool_sites] - positions, axis=1)
        return dict(zip(ARMS, errors.tolist()))

    def _commands(self) -> np.ndarray:
        """The servo commands of the tracker's joint angles and the gripper openings (in ``_actuators`` order)."""
        return np.concatenate([self.tracker.configuration.q[self.tracker.command_qpos],
                               [max(self._gripper[arm], self._held_opening[arm]) for arm in ARMS]])

    def _share(self, tick: int) -> float:
        """How far through the present IK interval ``tick``'s start is (0..1)."""
        return min(1.0, max(0.0, (tick - self._interval.start_tick) / self.TICKS_PER_SOLVE))

    # Skill internals.

    def _site_pose(self, site: str) -> mink.SE3:
        return se3_from_matrix(self.data.site(site).xmat.reshape(3, 3), self.data.site(site).xpos)

    def _frame(self, frame: str, arm: str) -> mink.SE3:
        """A keyframe frame's pose now: an object's base position and yaw, or the arm's home tool pose."""
        if frame == HOME_FRAME:
            return self._home_tool[arm]
        body = self.data.body(frame)
        rotation = body.xmat.reshape(3, 3)
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
        return mink.SE3.from_rotation_and_translation(mink.SO3.from_rpy_radians(0.0, 0.0, yaw), body.xpos.copy())

    def _precondition_failure(self, trajectory: KeyframeTrajectory) -> str:
        for arm in ARMS:
            held = held_body(self.model, self.data, arm)
            if held is not None:
                return f"precondition: the {arm} gripper still holds the {held}"
        for frame in trajectory.frames:
            if frame in TEA_OBJECTS:
                lean = np.arccos(np.clip(self.data.body(frame).xmat[8], -1.0, 1.0))
                if lean > UPRIGHT_TOLERANCE:
                    return f"precondition: the {frame} leans {np.degrees(lean):.0f} deg (at most " \
                           f"{np.degrees(UPRIGHT_TOLERANCE):.0f})"
        return ""

    def _resolve(self, trajectory: KeyframeTrajectory, speed: float) -> dict[str, list[_Segment]]:
        frames = {(k.frame, k.arm): self._frame(k.frame, k.arm) for k in trajectory.keyframes}
        pose = dict(self._targets)
        closed = {arm: self._gripper[arm] < GRIPPER_OPEN / 2 for arm in ARMS}
        segments: dict[str, list[_Segment]] = {arm: [] for arm in ARMS}
        for i, (start, k) in enumerate(zip(keyframe_start_times(trajectory, speed), trajectory.keyframes)):
            position = k.position * object_scale(k.frame, self._object_scale) if k.frame in TEA_OBJECTS else k.position
            target = frames[(k.frame, k.arm)] @ mink.SE3.from_rotation_and_translation(
                mink.SO3(k.quaternion), position)
            gripper_from = GRIPPER_CLOSED if closed[k.arm] else GRIPPER_OPEN
            gripper_to = GRIPPER_CLOSED if k.gripper_closed else GRIPPER_OPEN
            segments[k.arm].append(_Segment(
                i, k.arm, start, start + k.duration / speed, pose[k.arm], target, gripper_from, gripper_to,
                k.frame if k.gripper_closed and not closed[k.arm] else None,
                closed[k.arm] and not k.gripper_closed, k.note, k.frame == HOME_FRAME))
            pose[k.arm], closed[k.arm] = target, k.gripper_closed
        return segments

    def _recovery_segments(self) -> dict[str, list[_Segment]]:
        """The motions of :meth:`start_recovery`, one arm after the other, from the arms' present poses."""
        segments: dict[str, list[_Segment]] = {arm: [] for arm in ARMS}
        held = {arm: held_body(self.model, self.data, arm) for arm in ARMS}
        clock, index = 0.0, 0
        for arm in sorted(ARMS, key=lambda arm: held[arm] is not None):  # the free arm first, out of the way
            pose = self._site_pose(tool_site(arm))
            body = held[arm]
            at_rest = np.allclose(self.tracker.arm_q(arm), self.tracker.home_arm_q(arm), atol=0.01)
            if body is None and at_rest and self._gripper[arm] >= GRIPPER_OPEN - 1e-6:
                continue
            gripper = GRIPPER_CLOSED if body is not None else self._gripper[arm]
            moves: list[tuple[mink.SE3, float, float, str]] = []  # (pose, gripper, duration, note)
            here = pose  # where the moves so far leave the tool
            if body is not None:
                if body in TEA_OBJECTS:  # a free object goes back; the knob is let go where it is
                    grasp = self._grasp_pose[arm]
                    placed = mink.SE3.from_rotation_and_translation(grasp.rotation(),
                                                                    grasp.translation() + [0, 0, 0.002])
                    offset = (placed.inverse() @ here).log()
                    if np.linalg.norm(offset[:3]) > 0.01 or np.linalg.norm(offset[3:]) > 0.1:
                        lifted = here.translation().copy()
                        lifted[2] = max(lifted[2], grasp.translation()[2] + RECOVERY_CLEARANCE)
                        over = np.array([*grasp.translation()[:2], lifted[2]])
                        moves += [(mink.SE3.from_rotation_and_translation(grasp.rotation(), lifted), GRIPPER_CLOSED,
                                   1.5, f"lift the {body} and level it"),
                                  (mink.SE3.from_rotation_and_translation(grasp.rotation(), over), GRIPPER_CLOSED,
                                   2.0, f"carry the {body} over its place"),
                                  (placed, GRIPPER_CLOSED, 1.5, f"set the {body} down")]
                        here = placed
                moves.append((here, GRIPPER_OPEN, 0.6, f"let go of the {body}"))
            elif gripper < GRIPPER_OPEN - 1e-6:
                moves.append((here, GRIPPER_OPEN, 0.6, "open the hand"))
            if here.translation()[2] < self._home_tool[arm].translation()[2]:
                moves.append((mink.SE3.from_rotation_and_translation(
                    here.rotation(), here.translation() + [0.0, 0.0, HAND_UP]), GRIPPER_OPEN, 1.0, "hand up"))
            moves.append((self._home_tool[arm], GRIPPER_OPEN, 2.0, "back to rest"))  # the last: a joint-space move
            for i, (target, gripper_to, duration, note) in enumerate(moves):
                segments[arm].append(_Segment(index, arm, clock, clock + duration, pose, target, gripper, gripper_to,
                                              None, gripper < GRIPPER_OPEN / 2 <= gripper_to and body is not None,
                                              f"recovery: {note}", i == len(moves) - 1))
                pose, gripper, clock, index = target, gripper_to, clock + duration, index + 1
        return segments

    def _reach_failure(self, segments: dict[str, list[_Segment]]) -> str:
        for arm, arm_segments in segments.items():
            if not arm_segments:
                continue
            targets = [s.pose_to for s in arm_segments]
            errors = self.tracker.reach_error(arm, targets)
            if any(map(_missed, errors)):
                # A finer look before giving up: near the robot's own body the quick check's IK can
                # stall 1-2 cm short of a keyframe and then miss the next by 9 cm (measured).
                errors = self.tracker.reach_error(arm, targets, iterations=200, waypoints=20, waypoint_iterations=10)
            if any(map(_missed, errors)):
                # The last word: the tracker's own steps along the skill's path. The finer look
                # too can stall there, by chance: a layout of seed 9401 (episode 85) passed it
                # fresh and missed by 9.4 cm after add_water, from joint angles one ulp apart;
                # the skill itself tracked within 11 mm.
                errors = self._follow_errors(arm, arm_segments)
            for segment, error in zip(arm_segments, errors):
                if _missed(error):
                    position, rotation = error
                    return (f"out of reach: the {arm} arm misses keyframe {segment.index} ({segment.note!r}) by "
                            f"{position * 100:.1f} cm, {np.degrees(rotation):.0f} deg")
        return ""

    def _follow_errors(self, arm: str, segments: list[_Segment]) -> list[tuple[float, float]]:
        """Each keyframe's error in a dry run of the tracker along ``segments`` (see
        :meth:`DualArmTracker.follow_error`): their screw paths under the minimum-jerk law, a pose
        per IK interval; a move back to rest in joint space."""
        horizon = self.TICKS_PER_SOLVE * self.dt
        path: list[mink.SE3 | None] = []
        marks = []
        for segment in segments:
            if segment.homing:
                path.append(None)  # a joint-space move ends at rest wherever it starts
            else:
                steps = max(1, int(round((segment.end - segment.start) / horizon)))
                motion = ScrewMotion(segment.pose_from, segment.pose_to)
                path += [motion.smooth((k + 1) / steps) for k in range(steps)]
            marks.append(len(path) - 1)
        return self.tracker.follow_error(arm, path, horizon, marks)

    def _skill_events(self, skill: _RunningSkill, elapsed: float) -> str | None:
        """The grasps and releases due at ``elapsed`` (checked every tick)."""
        while skill.events_done < len(skill.events) and elapsed >= skill.events[skill.events_done][0]:
            _, arm, segment = skill.events[skill.events_done]
            skill.events_done += 1
            if segment.releases:
                release_grasp(self.model, self.data, arm)
                self._held_opening[arm] = GRIPPER_CLOSED
            if segment.grasp:
                miss = self._grasp_miss(arm, segment.grasp) or self._slipped()
                if miss:
                    return f"grasp failed at keyframe {segment.index} ({segment.note!r}): {miss}"
                attach_grasp(self.model, self.data, arm, segment.grasp)
                self._grasp_pose[arm] = segment.pose_to
                self._hold_opening(arm)
        return None

    def _hold_opening(self, arm: str) -> None:
        """Keep the ``arm`` gripper's servo at its present opening while it holds (see ``_held_opening``)."""
        opening = float(self.data.qpos[self._finger_qpos[arm]])
        self._held_opening[arm] = opening
        command = len(self.tracker.command_joints) + ARMS.index(arm)
        for commands in self._interval.commands:
            commands[command] = max(commands[command], opening)
        self._interval.changed()

    def _skill_targets(self, skill: _RunningSkill, elapsed: float) -> None:
        """Set each arm's tool target and gripper command of ``elapsed`` (an arm not started keeps its own)."""
        for a, arm in enumerate(ARMS):
            arm_segments = skill.segments[arm]
            if not arm_segments:
                continue
            current = next((s for s in arm_segments if s.start <= elapsed < s.end), None)
            if current is None:
                done = [s for s in arm_segments if s.end <= elapsed]
                if not done:
                    continue  # this arm's first keyframe has not started
                target, gripper = done[-1].pose_to, done[-1].gripper_to
                self.tracker.set_joint_target(arm, self.tracker.home_arm_q(arm) if done[-1].homing else None)
            else:
                phase = (elapsed - current.start) / (current.end - current.start)
                law = float(minimum_jerk(phase))  # the tool's, the joints' and the gripper's timing
                if current.homing:
                    start = skill.homing_from.setdefault((arm, current.index), self.tracker.arm_q(arm))
                    joints = start + law * (self.tracker.home_arm_q(arm) - start)
                    self.tracker.set_joint_target(arm, joints)
                    target = self.tracker.pose_at(arm, joints)
                else:
                    self.tracker.set_joint_target(arm, None)
                    motion = skill.motions.get((arm, current.index))
                    if motion is None:
                        motion = skill.motions[arm, current.index] = ScrewMotion(current.pose_from, current.pose_to)
                    target = motion.at_law(law)  # motion.smooth(phase), its law computed once
                gripper = current.gripper_from + law * (current.gripper_to - current.gripper_from)
            if skill.tremor_amplitude > 0:
                phases = skill.tremor_phase[a]
                w = 2 * np.pi * skill.tremor_hz * elapsed
                offset = skill.tremor_amplitude * (0.7 * np.sin(w + phases[:, 0]) + 0.3 * np.sin(1.7 * w + phases[:, 1]))
                target = mink.SE3.from_rotation_and_translation(target.rotation(), target.translation() + offset)
            self._targets[arm] = target
            self._gripper[arm] = gripper

    def _slipped(self) -> str:
        """The injected fault of ``grasp_slip``: why this grasp fails, or empty (nothing drawn at 0)."""
        if self.grasp_slip > 0 and self._fault_rng.random() < self.grasp_slip:
            return f"the grasp slipped (an injected fault, probability {self.grasp_slip:g})"
        return ""

    def _grasp_miss(self, arm: str, body: str) -> str:
        """Why the ``arm`` gripper's pads do not hold ``body`` (empty when both touch it)."""
        body_id = self.model.body(body).id
        geoms = [g for g in np.flatnonzero(self.model.geom_bodyid == body_id) if self.model.geom_contype[g]]
        fromto = np.empty(6)
        gaps = [min(mujoco.mj_geomDistance(self.model, self.data, pad, g, 0.05, fromto) for g in geoms)
                for pad in self._pads[arm]]
        if max(gaps) > GRASP_DISTANCE:
            return (f"the {arm} fingers closed {max(gaps) * 1000:.0f} mm from the {body} "
                    f"(at most {GRASP_DISTANCE * 1000:.0f} mm)")
        return ""

    def _solve_interval(self, skill: _RunningSkill, elapsed: float) -> str | None:
        """Start an IK interval: one solve towards the targets of its end; the servos follow by interpolation."""
        horizon = self.TICKS_PER_SOLVE * self.dt
        start = self._interval.commands_at(1.0), self._interval.positions_at(1.0)
        self._skill_targets(skill, elapsed + horizon)
        positions = np.array([self._targets[arm].translation() for arm in ARMS])
        try:
            residual = self.tracker.track(self._targets, horizon)
        except mink.NoSolutionFound:  # the arms hold their commands; the grippers go on
            skill.no_solution_s += horizon
            end = start[0].copy()
            end[-len(ARMS):] = self._commands()[-len(ARMS):]
            self._interval = _Interval(self._tick, (start[0], end), (start[1], positions))
            if skill.no_solution_s > 0.1:
                return "cannot converge: the IK problem has no solution (limits conflict)"
            return None
        skill.no_solution_s = 0.0
        self._interval = _Interval(self._tick, (start[0], self._commands()), (start[1], positions))
        for arm in ARMS:
            skill.ik_stall_s[arm] = skill.ik_stall_s[arm] + horizon if residual[arm] > IK_STALL[0] else 0.0
            if skill.ik_stall_s[arm] > IK_STALL[1]:
                return (f"cannot converge: the {arm} arm's IK stays {residual[arm] * 100:.1f} cm from its target "
                        f"({self._current_note(skill, arm)!r})")
        return None

    def _check_following(self, skill: _RunningSkill) -> str | None:
        """The tracking errors of the ticks since the last check (each tick's tool position against
        the target at the tick's start), kept for the result; fails an arm that stays far too long."""
        count, self._traced = self._traced, 0
        if count == 0:
            return None
        first = self._tick - count - self._interval.start_tick
        shares = self._follow_shares.get((first, count))
        if shares is None:
            ticks = np.arange(first, first + count)
            shares = self._follow_shares[first, count] = np.clip(ticks / self.TICKS_PER_SOLVE, 0.0, 1.0)[:, None, None]
        start, end = self._interval.positions
        targets = start + shares * (end - start)
        gaps = self._tool_trace[:count] - targets
        errors = np.sqrt(np.add.reduce(gaps * gaps, axis=2))  # np.linalg.norm(gaps, axis=2): (ticks, arms)
        moving = [a for a, arm in enumerate(ARMS) if skill.segments[arm]]
        skill.errors.extend(errors[:, moving].tolist())
        for a in moving:
            arm, far = ARMS[a], errors[:, a] > FOLLOW_STALL[0]
            near = np.flatnonzero(~far)
            stall = skill.follow_stall_s[arm] + count * self.dt if len(near) == 0 else (count - 1 - near[-1]) * self.dt
            skill.follow_stall_s[arm] = stall
            if stall > FOLLOW_STALL[1]:
                return (f"cannot follow: the {arm} tool stays {errors[-1, a] * 100:.1f} cm from its target "
                        f"({self._current_note(skill, arm)!r}); something blocks it")
        return None

    def _current_note(self, skill: _RunningSkill, arm: str) -> str:
        elapsed = self.t - skill.start_s
        segment = next((s for s in skill.segments[arm] if elapsed < s.end), skill.segments[arm][-1])
        return f"keyframe {segment.index}: {segment.note}"

    def _finish(self, skill: _RunningSkill, success: bool, reason: str) -> None:
        errors = np.array(skill.errors) if skill.errors else np.zeros((1, 1))
        self._result = SkillResult(skill.label, success, reason, skill.start_s, self.t,
                                   float(errors.mean()), float(errors.max()))
        self._skill = None
        self._traced = 0  # a failure leaves its last ticks unchecked
        # The servos stay where this tick left them (a failed skill stops where it is).
        share = self._share(self._tick)
        commands = self._interval.commands_at(share)
        self._interval = _Interval.hold(self._tick, commands, self._interval.positions_at(share))
        q = self.tracker.configuration.q.copy()
        q[self.tracker.command_qpos] = commands[:-len(ARMS)]
        self.tracker.configuration.update(q)
        for arm in ARMS:
            self.tracker.set_joint_target(arm, None)
