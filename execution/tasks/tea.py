"""Tea rollouts: the policy learned from the tea demonstrations makes tea from a random placement.

The ITBN learned from the demonstrations' sub-task intervals chooses the next sub-task from those
done (their intervals, as the executor reported them); the executor performs it with the
demonstrations' own :class:`~sim.tasks.tea.world.TeaWorld` skills (keyframe trajectories tracked by
mink) at the keyframes' speed, while the loop goes on filming at 10 fps and observing.

A rollout succeeds when the task state read from the simulator shows every sub-task's effect
reached, in an order the task allows (:func:`sim.tasks.tea.task.is_allowed`). A model trained on a
recipe that repeats sub-tasks (``tlfd generate tea --recipe``; the model's ``training.recipe``)
rolls out that recipe: the effects are counted (:meth:`~sim.tasks.tea.effects.TeaEffects.occurrences`)
and the rollout succeeds when every count is the recipe's, in an order it allows
(:meth:`~sim.tasks.tea.recipes.Recipe.judge`): a cup stirred once where the recipe says twice fails.

A skill that fails ends the rollout of a policy that is only told its actions' ends (the ITBN):
it cannot tell a failed action from a done one. A policy that sees (a
:class:`~learning.policies.pretrained.VisualPolicy`) chooses again from what it now sees, and the
episode goes on until a terminal sub-task's skill succeeds or the time limit; ``recovered`` marks an
episode that succeeded after a failed skill. Before the policy chooses again, the executor runs the
world's recovery (:meth:`~sim.tasks.tea.world.TeaWorld.start_recovery`): what the failed skill held
is set back down where it was grasped and the arms go back to rest, so that the next skill starts as
skills do. The robot is busy meanwhile; the recovery is not a sub-task (it is in the record's
``recoveries``, not its ``actions``, and no observer is told of it). ``grasp_slip`` (``tlfd
rollout tea --grasp-slip P``) makes grasps fail at random (:class:`~sim.tasks.tea.world.TeaWorld`),
to measure that recovery.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learning.perception.window import PerceptionWindow
from learning.policies.pretrained import PretrainedPolicy
from execution.blueprints import RolloutRecorder
from execution.commands.arguments import positive_int
from execution.perception_env import WAIT, PerceptionEnv
from execution.observers import GroundTruth, TruthEvent
from execution.runtime import EpisodeHook, FrameWindows, ObserverSpec, episode_record, run_episode
from execution.tasks.base import TaskRuntime
from sim.perturb import NO_PERTURBATION, Perturbation
from sim.rendering import SceneRenderer
from sim.tasks.tea.dataset import CAMERA
from sim.tasks.tea.recipes import Recipe, parse_recipe, step_label
from sim.tasks.tea.task import SUBTASKS, allowed_orders, is_allowed
from sim.tasks.tea.world import RECOVER, SkillResult, SkillStyle, TeaWorld

PERCEPTION_FPS = 10  # the tea demonstrations' camera rate (the MSS paper's 10 fps)
# Every allowed order ends with these: the task is over once one of them has been performed.
TERMINAL_SUBTASKS = frozenset(order[-1] for order in allowed_orders())


class TeaSession:
    """One tea episode as the closed loop sees it: the world filmed in windows, the skill executor."""

    def __init__(self, layout_rng: np.random.Generator, rng: np.random.Generator, window_frames: int,
                 stride_frames: int, width: int = 64, height: int = 64, preset: str = "fast", render: bool = True,
                 max_duration_s: float = 300.0, tail_s: float = 0.5, camera: str = CAMERA,
                 stop_on_failure: bool = True, grasp_slip: float = 0.0,
                 fault_rng: np.random.Generator | None = None, perturbation: Perturbation = NO_PERTURBATION,
                 recipe: Recipe | None = None):
        self.fps = PERCEPTION_FPS
        self.stop_on_failure = stop_on_failure
        self.recipe = recipe
        self.terminal = (TERMINAL_SUBTASKS if recipe is None
                         else frozenset(step_label(order[-1]) for order in recipe.orders))
        self.world = TeaWorld(layout_rng, rng, grasp_slip=grasp_slip, fault_rng=fault_rng, perturbation=perturbation,
                              counts_repeats=recipe is not None)
        self.perturbation = perturbation
        self._frames = 0
        self.initial_object_poses = self.world.object_poses()
        self.renderer = SceneRenderer(self.world.model, width, height, preset) if render else None
        self.camera = camera
        self.windows = FrameWindows(PERCEPTION_FPS, window_frames, stride_frames)
        self.max_duration_s, self.tail_s = max_duration_s, tail_s
        self.labelled_human_kinds: frozenset[str] = frozenset()  # nobody but the robot acts
        self.frame_sinks: list[Callable[[float, np.ndarray | None], None]] = []
        self.last_frame: np.ndarray | None = None
        self.results: list[SkillResult] = []
        self.recoveries: list[SkillResult] = []  # the executor's recoveries after failed skills
        self._running: str | None = None  # a sub-task's label, or RECOVER
        self._running_since = 0.0
        self._ended: list[float] = []

    # -- the loop's side -------------------------------------------------------------------------
    @property
    def failed_skill(self) -> SkillResult | None:
        """The first skill that failed (with ``stop_on_failure`` the episode stops there), if one did."""
        return next((r for r in self.results if not r.success), None)

    @property
    def stopped(self) -> bool:
        """A skill failed and the episode stops there."""
        return self.stop_on_failure and self.failed_skill is not None

    @property
    def timed_out(self) -> bool:
        return self.ended_at is None and self.world.t >= self.max_duration_s - 1e-6  # ticks' rounding

    @property
    def ended_at(self) -> float | None:
        last = self.results[-1] if self.results else None
        return last.end_s if last is not None and last.label in self.terminal and last.success else None

    @property
    def done(self) -> bool:
        ended = self.ended_at
        return self.stopped or self.timed_out or (ended is not None and self.world.t >= ended + self.tail_s - 1e-9)

    @property
    def robot_busy(self) -> bool:
        return self._running is not None

    def next_window(self) -> PerceptionWindow:
        windows = self.windows
        while True:
            t = windows.next_frame_time()
            self._run_until(t)
            frame = None
            if self.renderer is not None:
                frame = self.perturbation.frame(self.renderer.rgb(self.world.data, self.camera), self._frames)
                self._frames += 1
            for sink in self.frame_sinks:
                sink(t, frame)
            self.last_frame = frame
            windows.add(frame)
            if windows.window_ends_before_next_frame():
                break
        self._run_until(windows.next_frame_time())
        return windows.window()

    def pop_ended_actions(self) -> list[float]:
        ended, self._ended = self._ended, []
        return ended

    def start_action(self, label: str, style: SkillStyle = SkillStyle()) -> None:
        self.world.start_skill(label, style)
        self._running, self._running_since = label, self.world.t
        self._collect()  # a failed precondition ends the skill at once

    def truth(self) -> GroundTruth:
        """The robot's skills up to now (one still running ends now)."""
        events = [TruthEvent("robot", r.label, r.start_s, r.end_s) for r in self.results]
        if self._running is not None and self._running != RECOVER:
            events.append(TruthEvent("robot", self._running, self._running_since, self.world.t))
        return GroundTruth(self.world.t, tuple(events))

    def _run_until(self, t: float) -> None:
        # Control ticks are 4 ms and frames 100 ms: every frame time is a tick (up to rounding).
        while self.world.t < t - 1e-6:
            self.world.step()
            self._collect()

    def _collect(self) -> None:
        if self._running is None or self.world.skill_running:
            return
        result = self.world.skill_result()
        if self._running == RECOVER:
            self.recoveries.append(result)
            self._running = None
            return
        self.results.append(result)
        self._ended.append(result.end_s)
        self._running = None
        if not result.success and not self.stop_on_failure and self.world.start_recovery():
            self._running, self._running_since = RECOVER, self.world.t
            self._collect()  # a recovery out of reach ends at once

    # -- the episode's record --------------------------------------------------------------------
    def effects_order(self) -> list[str]:
        """The sub-tasks whose effects were reached, in the order they were first reached."""
        timeline = self.world.task_timeline()
        return [label for t, label in sorted((t, label) for label, t in timeline.items() if t is not None)]

    def outcome(self) -> str:
        """Why the episode failed; empty when every effect was reached in an allowed order."""
        failed = self.failed_skill
        if self.stopped:
            return f"{failed.label} failed: {failed.reason}"
        if self.timed_out:
            return f"no {' or '.join(sorted(self.terminal))} within {self.max_duration_s:g} s"
        if self.recipe is not None:
            made, why = self.recipe.judge(self.world.task_occurrences())
            return "" if made else why
        state = self.world.task_state()
        missing = [label for label, done in state.items() if not done]
        if missing:
            return f"effects not reached: {', '.join(missing)}"
        order = self.effects_order()
        if not is_allowed(order):
            return f"effects reached in an order the task does not allow: {' '.join(order)}"
        return ""

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def run_tea_episode(policy: PretrainedPolicy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int = 64, height: int = 64, preset: str = "fast", render: bool = True,
                    hooks: Sequence[EpisodeHook] = (), max_duration_s: float | None = None,
                    grasp_slip: float = 0.0, perturbation: Perturbation = NO_PERTURBATION) -> dict[str, Any]:
    """One tea rollout under ``policy``; returns its ``per_episode`` record.

    ``seed_seq`` gives the placement, the world's, the observer's and the injected faults'
    randomness (four streams; the first three are those of a ``spawn(3)``).
    """
    layout_seq, world_seq, observer_seq, fault_seq = seed_seq.spawn(4)
    recipe = model_recipe(policy)
    spec = policy.windows
    session = TeaSession(np.random.default_rng(layout_seq), np.random.default_rng(world_seq), spec.window_frames,
                         spec.stride_frames, width, height, preset, render,
                         TeaMakingEnv.max_duration_s if max_duration_s is None else max_duration_s,
                         stop_on_failure=policy.inputs != "frames", grasp_slip=grasp_slip,
                         fault_rng=np.random.default_rng(fault_seq), perturbation=perturbation, recipe=recipe)
    trace, failure = run_episode(session, policy, observer, np.random.default_rng(observer_seq), hooks)
    world = session.world
    errors = [[r.tracking_error_mean_m, r.tracking_error_max_m] for r in session.results if r.end_s > r.start_s]
    return episode_record(index, seed_seq, failure, trace, world.t, {
        "actions": [r.label for r in session.results],
        "failure": failure or None,
        "failed_skills": [[r.label, r.reason] for r in session.results if not r.success],
        "recovered": not failure and any(not r.success for r in session.results),
        "recoveries": [[r.success, r.reason, round(r.start_s, 6), round(r.end_s, 6)] for r in session.recoveries],
        "effects_order": session.effects_order(),
        "task_state": world.task_state(),
        "effect_times_s": {k: None if v is None else round(v, 6) for k, v in world.task_timeline().items()},
        "action_times_s": [[r.label, round(r.start_s, 6), round(r.end_s, 6)] for r in session.results],
        "object_poses": session.initial_object_poses,
        "tracking_error_m": {"mean": float(np.mean([e[0] for e in errors])) if errors else None,
                             "max": float(np.max([e[1] for e in errors])) if errors else None},
        **({"recipe": recipe.name,
            "effect_counts": {label: len(times) for label, times in world.task_occurrences().items()}}
           if recipe is not None else {}),
    })


def model_recipe(policy: PretrainedPolicy) -> Recipe | None:
    """The recipe a model was trained on (its ``training.recipe``), or None: the canonical task."""
    data = (policy.training or {}).get("recipe")
    return None if data is None else parse_recipe(data, "the model's training.recipe")


class TeaRecorder(RolloutRecorder):
    """A tea rollout: adds the sub-task lane, the effects and the grippers' poses at every frame."""

    def frame(self, t: float, image: np.ndarray | None) -> None:
        super().frame(t, image)
        for arm, poses in self.session.world.gripper_poses().items():
            for kind in ("target", "actual"):
                self.recorder.pose_matrix(t, f"world/{arm}_gripper/{kind}", poses[kind])

    def finish(self, session: TeaSession) -> None:
        self.lane("timeline/robot", [(r.label if r.success else f"{r.label} (failed)", r.start_s, r.end_s)
                                     for r in session.results + session.recoveries])
        for label, t in session.world.task_timeline().items():
            if t is not None:
                self.recorder.state(t, f"timeline/effects/{label}", "reached")


class TeaMakingEnv(PerceptionEnv):
    """Tea making from a random placement of the objects; an action starts a sub-task's skill.

    ``info["task_state"]`` is the simulator's task state; a failed skill ends the episode.
    """

    actions = (WAIT,) + SUBTASKS
    max_duration_s = 300.0

    def __init__(self, render_mode: str | None = None, width: int = 64, height: int = 64,
                 window_frames: int = 20, stride_frames: int = 7, preset: str = "fast"):
        self.preset = preset
        super().__init__(render_mode, width, height, PERCEPTION_FPS, window_frames, stride_frames, None)

    def _new_session(self, seed_seq: np.random.SeedSequence, options: dict[str, Any]) -> TeaSession:
        layout, world = (np.random.default_rng(s) for s in seed_seq.spawn(2))
        return TeaSession(layout, world, self.window_frames, self.stride_frames, self.width, self.height,
                          self.preset, True, self.max_duration_s)

    def _stopped(self) -> bool:
        return self.session.stopped

    def _success(self) -> bool:
        return not self.session.outcome()

    def _info(self, success: bool, ignored: bool = False) -> dict[str, Any]:
        return {**super()._info(success, ignored), "task_state": self.session.world.task_state(),
                "actions": [r.label for r in self.session.results]}


class TeaRuntime(TaskRuntime):
    """Tea making in the closed loop: random placements, the demonstrations' skills."""

    name = "tea"
    perception_fps = PERCEPTION_FPS
    rollout_size = (64, 64)
    rollout_help = "tea making from random object placements"
    rollout_description = ("Tea rollouts from randomised placements; a rollout succeeds when every sub-task's "
                           "effect is reached in an order the task allows.")
    default_time_limit_s = TeaMakingEnv.max_duration_s
    rollout_faults = {"grasp_slip": "make each grasp fail with probability P when the fingers close (an injected "
                                    "fault, to measure how often a seeing policy recovers; default 0)"}
    # A step is a window of 7 frames: 450 windows cover the tea's 300 s.
    env_id = "TeaMaking-v0"
    env_entry_point = "execution.tasks.tea:TeaMakingEnv"
    env_max_episode_steps = 450

    def add_generate_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--order", choices=("canonical", "varied"), default="canonical",
                            help="canonical: the canonical sub-task order; varied: any order the task allows")
        parser.add_argument("--demonstrators", type=positive_int, default=4, help="number of demonstrators (default 4)")
        parser.add_argument("--subtasks", type=positive_int, default=None,
                            help="perform only the first N sub-tasks of each order, for quick looks (default: all)")
        parser.add_argument("--recipe", metavar="NAME|FILE.json", default=None,
                            help="a recipe that repeats sub-tasks: a name beside the task ("
                                 + ", ".join(_recipe_names()) + ") or a recipe file (default: the canonical "
                                 "task, each sub-task once); see sim/tasks/tea/recipes.py")
        parser.add_argument("--depth", action="store_true", help="also write depth.npz (millimetres, uint16)")
        parser.add_argument("--rerun", type=Path, metavar="PATH.rrd",
                            help="log the demonstrations (frames, sub-task timeline, gripper poses) to a .rrd file")

    def generate_options(self, args: argparse.Namespace) -> dict[str, Any]:
        from formats.errors import UserError

        if args.rerun is not None and args.rerun.suffix != ".rrd":
            raise UserError(f"--rerun must name a .rrd file, got {args.rerun}")
        return {"order": args.order, "demonstrators": args.demonstrators, "depth": args.depth,
                "rerun_path": args.rerun, "subtasks": args.subtasks,
                **({"recipe": args.recipe} if args.recipe is not None else {})}

    def add_rollout_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--recipe", metavar="NAME|FILE.json", default=None,
                            help="the recipe the rollouts must make; refused unless it is the one the model was "
                                 "trained on (default: the model's own, the canonical task for a model of canonical "
                                 "demonstrations)")

    def check_rollout(self, args: argparse.Namespace) -> None:
        from formats.errors import UserError
        from formats.jsonfile import read_json_object
        from sim.tasks.tea.recipes import CANONICAL, load_recipe

        if getattr(args, "recipe", None) is None:
            return
        wanted = load_recipe(args.recipe)
        path = Path(args.model) / "model.json"
        if not path.is_file():
            return  # the rollout's own model check names what is missing
        trained = (read_json_object(path, UserError).get("training") or {}).get("recipe")
        trained_name = trained.get("name") if isinstance(trained, dict) else CANONICAL
        if wanted.is_canonical and trained is None:
            return
        if trained is None or parse_recipe(trained, f"{path}: training.recipe").to_json() != wanted.to_json():
            raise UserError(f"--recipe {wanted.name}: the model {args.model} was trained on the recipe "
                            f"{trained_name!r}, not on {wanted.name!r}; train one on {wanted.name} demonstrations "
                            f"(tlfd generate tea --recipe {wanted.name})")

    def run_episode(self, policy: PretrainedPolicy, index: int, seed_seq: np.random.SeedSequence, observer: ObserverSpec,
                    width: int, height: int, preset: str, render: bool,
                    hooks: Sequence[EpisodeHook] = (), time_limit_s: float | None = None,
                    grasp_slip: float = 0.0, perturbation: Perturbation = NO_PERTURBATION) -> dict[str, Any]:
        return run_tea_episode(policy, index, seed_seq, observer, width, height, preset, render, hooks, time_limit_s,
                               grasp_slip, perturbation)

    def summarise(self, per_episode: list[dict[str, Any]]) -> dict[str, Any]:
        """The orders the rollouts performed (each with its successes), and how often a failed skill
        was followed by success."""
        orders: dict[str, dict[str, int]] = {}
        for e in per_episode:
            row = orders.setdefault(" ".join(e["actions"]), {"episodes": 0, "successes": 0})
            row["episodes"] += 1
            row["successes"] += int(e["success"])
        failed = [e for e in per_episode if e.get("failed_skills")]
        return {"orders": dict(sorted(orders.items(), key=lambda item: -item[1]["episodes"])),
                "recovery": {"episodes_with_failed_skill": len(failed),
                             "recovered": sum(bool(e.get("recovered")) for e in failed)}}

    def report(self, info: dict[str, Any], report: Callable[[str], None]) -> None:
        successful = [order for order, row in info["orders"].items() if row["successes"]]
        report(f"{len(successful)} different sub-task order(s) among the successful rollouts")
        recovery = info["recovery"]
        if recovery["episodes_with_failed_skill"]:
            report(f"a skill failed in {recovery['episodes_with_failed_skill']} episode(s); "
                   f"{recovery['recovered']} of them still succeeded")

    def recorder(self, path: Path, recording_id: str, index: int) -> TeaRecorder:
        return TeaRecorder(path, recording_id, index, CAMERA)

    def extra_views(self, root: str) -> list[Any]:
        import rerun.blueprint as rrb

        return [rrb.Spatial3DView(origin=f"{root}/world", name="gripper target vs actual")]

    def demo(self, out: Path, seed: int, workers: int, rollouts: int, report: Callable[[str], None],
             sees: bool = True) -> dict[str, Any]:
        """Demonstrations in the canonical order; (``sees``) the MSS features and the max-entropy policy
        learned from their video, rolled out watching the camera; the ITBN-RM on the oracle observer
        beside it as the yardstick."""
        from execution.rollout import rollout
        from learning.perception.configuration_itr import ItrConfig
        from learning.train import train_model
        from sim.tasks.tea.dataset import generate_tea

        demonstrations, size = (6, 64) if sees else (3, 96)
        report(f"tea: generating {demonstrations} demonstrations (about 2 simulated minutes each)")
        data = out / "data" / "tea"
        generate_tea(data, demonstrations, seed=seed, workers=workers, width=size, height=size,
                     demonstrators=3)
        figures: dict[str, Any] = {}
        episodes = max(1, rollouts // 2)
        if sees:
            features = ItrConfig(image_size=size, epochs=4, gcn_epochs=20, spatial_epochs=20)
            seeing = train_model("tea", data, out / "models" / "tea_maxent", report=report, policy="maxent",
                                 features=True, features_config=features)
            info = rollout("tea", seeing, episodes, out / "rollouts" / "tea_learned", seed=seed, workers=workers,
                           observer="learned", rerun_path=out / "tea_rollout.rrd", video=True, report=report)
            figures["rollout_pc_success_learned"] = info["aggregated"]["pc_success"]
        model = train_model("tea", data, out / "models" / "tea", report=report)
        info = rollout("tea", model, episodes, out / "rollouts" / "tea_oracle", seed=seed, workers=workers,
                       rerun_path=None if sees else out / "tea_rollout.rrd", video=not sees, width=size, height=size,
                       report=report)
        figures["rollout_pc_success_oracle"] = info["aggregated"]["pc_success"]
        figures["recording"] = str(out / "tea_rollout.rrd")
        figures["videos"] = str(out / "rollouts" / ("tea_learned" if sees else "tea_oracle") / "videos")
        return figures


TASK = TeaRuntime()


def _recipe_names() -> list[str]:
    from sim.tasks.tea.recipes import available

    return available()
