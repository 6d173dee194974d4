"""``tlfd generate tea``: demonstrations of tea making, filmed with exact sub-task labels.

The seed task (the hierarchical MSS paper) had 48 demonstrations from 4 demonstrators, each
about 2 minutes of 7 sub-tasks, filmed at 10 fps. A :class:`Demonstrator` is a seeded person:
how fast they move, how long they pause between sub-tasks, how much their hand trembles;
episode ``i`` is performed by demonstrator ``i % D``. The demonstrator chooses the order
(``canonical`` or ``varied`` within the task's partial order) and the style; the skills
themselves come from the keyframe files, performed by :class:`sim.tasks.tea.world.TeaWorld`.

A demonstration stops at its first failed sub-task, and its segments are what was performed
(:func:`performed_segments`): a sub-task that failed before it moved (a precondition, such as an
object knocked over by an earlier one, or a pose out of reach) has no segment; one that failed
while it ran has its segment up to where it stopped. ``grasp_slip`` injects failures for tests:
each grasp slips with that probability (:class:`TeaWorld`'s fault, drawn from a seed of the
episode's own that nothing else draws from); at the default 0 nothing is drawn.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import DatasetHeader, Segment
from formats.errors import ParameterError, UserError
from formats.states import STATES_FILE, StateSchema
from parallel.executors import Executor
from sim.generation import generate
from sim.perturb import NO_PERTURBATION_SPEC, PerturbSpec, sample
from sim.tasks.tea.recipes import Recipe, load_recipe, step_label
from sim.tasks.tea.task import ACTORS, SUBTASKS, is_allowed, sample_order

if TYPE_CHECKING:
    from sim.tasks.tea.world import SkillResult

CAMERA = "demo"


def robot_state_schema(model) -> StateSchema:
    """The YuMi's state columns: its arm and finger joints, its servos, its two tool sites."""
    from sim.tasks.tea.scene import ARMS, ROBOT_PREFIX, tool_site

    joints = tuple(model.joint(j).name for j in range(model.njnt) if model.joint(j).name.startswith(ROBOT_PREFIX))
    actions = tuple(model.actuator(a).name for a in range(model.nu) if model.actuator(a).name.startswith(ROBOT_PREFIX))
    return StateSchema(joints, actions, tuple(tool_site(arm) for arm in ARMS), robot="yumi")
NAMES = ("ana", "ben", "chen", "dara", "eli", "fay", "gus", "hana")


@dataclass(frozen=True)
class Demonstrator:
    """A person who demonstrates: their habits, drawn once per dataset."""

    demonstrator_id: str
    speed: float  # mean speed factor of their motions (1.0: the keyframe files' timing)
    pause_s: tuple[float, float]  # range of their pauses between sub-tasks
    tremor_m: float  # amplitude of their hand tremor

    @staticmethod
    def sample(count: int, rng: np.random.Generator) -> list["Demonstrator"]:
        people = []
        for k in range(count):
            low = float(rng.uniform(0.3, 1.2))
            people.append(Demonstrator(NAMES[k % len(NAMES)] + (str(k // len(NAMES)) if k >= len(NAMES) else ""),
                                       speed=float(rng.uniform(0.85, 1.15)),
                                       pause_s=(low, low + float(rng.uniform(0.5, 1.5))),
                                       tremor_m=float(rng.uniform(0.0, 0.0015))))
        return people


@dataclass(frozen=True)
class TeaConfig:
    fps: int = 10
    width: int = 224
    height: int = 224
    preset: str = "fast"
    order: str = "canonical"
    depth: bool = False
    rerun_parts: str | None = None  # folder for per-episode rerun part files, when --rerun is given
    subtasks: int = len(SUBTASKS)  # perform only the first N sub-tasks of each order (quick looks, tests)
    grasp_slip: float = 0.0  # probability that a grasp slips (an injected fault, for tests)
    perturb: PerturbSpec = NO_PERTURBATION_SPEC  # --perturb: each episode draws its values from its seed
    # --recipe: a recipe that repeats sub-tasks (sim.tasks.tea.recipes); None: the canonical task.
    recipe: Recipe | None = None


def _segment_agrees(segment: Segment, effect_time: float | None) -> bool:
    return effect_time is not None and segment.start_s <= effect_time <= segment.end_s + 1e-9


def performed_segments(results: list[SkillResult], fps: float) -> list[Segment]:
    """The segments of the sub-tasks that were performed: each skill that started, from its start to
    its end or to where it failed. A skill that failed before it started (its result spans no time)
    was not performed and has none."""
    return [Segment.from_times(r.label, ACTORS[r.label], r.start_s, r.end_s, fps)
            for r in results if r.end_s > r.start_s]


@dataclass(frozen=True)
class TeaEpisode:
    """Makes one demonstration's files (a picklable callable, for worker processes)."""

    demonstrators: tuple[Demonstrator, ...]
    config: TeaConfig
    dataset_seed: int

    def __call__(self, index: int, seed_seq: np.random.SeedSequence, folder: Path) -> dict[str, Any]:
        from contextlib import nullcontext

        from sim.depth import DepthWriter
        from sim.rendering import SceneRenderer
        from sim.states import StateRecorder
        from sim.tasks.tea.world import SkillStyle, TeaWorld
        from sim.video import VideoWriter

        cfg = self.config
        layout_seq, behaviour_seq = seed_seq.spawn(2)
        rng = np.random.default_rng(behaviour_seq)
        person = self.demonstrators[index % len(self.demonstrators)]
        recipe = cfg.recipe
        # The steps to perform: sub-tasks, or with a recipe its instances (add_sugar#2).
        order = (sample_order(rng, cfg.order) if recipe is None else recipe.sample_order(rng, cfg.order))[: cfg.subtasks]
        # The fault's seed is the episode's third child: the first two, and so the demonstration
        # without faults, stay as they are.
        faults = np.random.default_rng(seed_seq.spawn(1)[0]) if cfg.grasp_slip else None
        perturbation = sample("tea", cfg.perturb, seed_seq)
        world = TeaWorld(np.random.default_rng(layout_seq), rng, grasp_slip=cfg.grasp_slip, fault_rng=faults,
                         perturbation=perturbation, counts_repeats=recipe is not None)
        speed, pause = perturbation.value("timing", "speed", 1.0), perturbation.value("timing", "pause", 1.0)
        initial_poses = world.object_poses()
        states = StateRecorder(world.model, robot_state_schema(world.model))
        renderer = SceneRenderer(world.model, cfg.width, cfg.height, cfg.preset)
        recorder = None
        if cfg.rerun_parts:
            from sim.recording import EpisodeRecorder

            recorder = EpisodeRecorder(Path(cfg.rerun_parts) / f"{index:06d}.rrd", "temporal-lfd",
                                       f"tea-dataset-{self.dataset_seed}", f"episodes/{index:06d}")
            if perturbation.active:  # the values this episode drew, as a document beside its frames
                recorder.document(0.0, "perturbation", "```json\n" + json.dumps(perturbation.to_json(), indent=1)
                                  + "\n```")
        frame_dt = 1.0 / cfg.fps
        frames = 0

        def on_tick(t: float) -> None:
            # Frame k shows the state at the first control tick at or after k / fps.
            nonlocal frames
            while frames * frame_dt <= t + 1e-9:
                image = perturbation.frame(renderer.rgb(world.data, CAMERA), frames)
                video.write(image)
                states.record(world.data)
                if depth is not None:
                    depth.write(np.round(renderer.depth(world.data, CAMERA) * 1000).astype(np.uint16))
                if recorder is not None:
                    recorder.image(t, "camera/demo", image)
                    for side, pose in world.gripper_poses().items():
                        for kind in ("target", "actual"):
                            recorder.pose_matrix(t, f"world/{side}_gripper/{kind}", pose[kind])
                frames += 1

        results = []
        styles = []
        try:
            # Depth frames stream to a file in the episode's folder (memory stays at one frame).
            with (VideoWriter(folder / "video.mp4", cfg.fps, cfg.width, cfg.height) as video,
                  (DepthWriter(folder / "depth.npz", cfg.width, cfg.height) if cfg.depth else nullcontext()) as depth):
                on_tick(world.t)
                world.idle(float(rng.uniform(*person.pause_s)) * pause, on_tick)
                for step in order:
                    label = step_label(step)
                    pace = float(np.clip(rng.normal(person.speed, 0.04), 0.8, 1.25))
                    if speed != 1.0:  # the timing axis: the skill's speed scaled, from 0.7x to 1.4x in all
                        pace = float(np.clip(pace * speed, 0.7, 1.4))
                    style = SkillStyle(speed=pace,
                                       tremor_m=person.tremor_m, tremor_hz=float(rng.uniform(4.0, 8.0)))
                    styles.append(asdict(style))
                    if recorder is not None:
                        recorder.state(world.t, "subtask", step)
                    result = world.run_skill(label, style, on_tick)
                    results.append(result)
                    if recorder is not None:
                        recorder.state(result.end_s, "subtask", "pause")
                        recorder.scalar(result.end_s, "tracking_error_mean_mm", result.tracking_error_mean_m * 1e3)
                    if not result.success:
                        break
                    world.idle(float(rng.uniform(*person.pause_s)) * pause, on_tick)
        finally:
            renderer.close()
            if recorder is not None:
                recorder.close()

        states.write(folder / STATES_FILE)
        segments = performed_segments(results, cfg.fps)
        state, timeline = world.task_state(), world.task_timeline()
        performed = [s.label for s in segments]
        if recipe is None:
            effects_order = sorted((t, label) for label, t in timeline.items() if t is not None)
            done = [label for _, label in effects_order]
            complete = is_allowed(done) if len(order) == len(SUBTASKS) else done == list(order)
            agree = all(_segment_agrees(s, timeline.get(s.label)) for s in segments)
            recipe_meta: dict[str, Any] = {}
        else:
            # Every count right and in an order the recipe allows; the k-th segment of a sub-task
            # holds its k-th occurrence.
            occurrences = world.task_occurrences()
            if len(order) == len(recipe.steps):
                complete, why = recipe.judge(occurrences)
            else:
                complete = recipe.occurrence_order(occurrences) == list(order)
                why = "" if complete else "the effects do not follow the steps performed"
            seen: dict[str, int] = {}
            agree = True
            for segment in segments:
                k = seen[segment.label] = seen.get(segment.label, 0) + 1
                times = occurrences[segment.label]
                agree = agree and _segment_agrees(segment, times[k - 1] if k <= len(times) else None)
            recipe_meta = {"recipe": recipe.name, "steps": list(order),
                           "effect_counts": {label: len(times) for label, times in occurrences.items()},
                           "occurrence_times_s": occurrences, **({"recipe_failure": why} if why else {})}
        success = (len(results) == len(order) and all(r.success for r in results)
                   and all(state[step_label(step)] for step in order) and complete and agree)
        write_json_atomic(folder / "segments.json", [s.to_json() for s in segments])
        errors = np.array([[r.tracking_error_mean_m, r.tracking_error_max_m] for r in results])
        return {
            "seed": int(seed_seq.generate_state(1)[0]),
            "demonstrator": asdict(person),
            "styles": styles,
            "object_poses": initial_poses,
            "order": [step_label(step) for step in order],
            "performed": performed,
            "success": bool(success),
            "failure": next((f"{r.label}: {r.reason}" for r in results if not r.success), None),
            "task_state": state,
            "effect_times_s": timeline,
            "tracking_error_m": {
                "mean": float(errors[:, 0].mean()) if len(errors) else None,
                "max": float(errors[:, 1].max()) if len(errors) else None,
                "per_subtask": {r.label: {"mean": r.tracking_error_mean_m, "max": r.tracking_error_max_m}
                                for r in results},
            },
            "duration_s": round(world.t, 6),
            "frames": frames,
            "video": "video.mp4",
            "depth": "depth.npz" if cfg.depth else None,
            "states": STATES_FILE,
            **({"perturbation": perturbation.to_json()} if perturbation.active else {}),
            **recipe_meta,
        }


def generate_tea(out: str | Path, episodes: int, seed: int = 0, workers: int = 1, fps: int = 10,
                 width: int = 224, height: int = 224, order: str = "canonical", demonstrators: int = 4,
                 preset: str = "fast", depth: bool = False, rerun_path: str | Path | None = None,
                 subtasks: int | None = None, progress: bool = True,
                 executor: Executor | None = None, successful: bool = False,
                 grasp_slip: float = 0.0, perturb: PerturbSpec = NO_PERTURBATION_SPEC,
                 recipe: str | Path | Recipe | None = None) -> list[dict[str, Any]]:
    """Generate (or complete) a tea-making dataset at ``out``; returns every episode's meta.

    The demonstrations run on ``executor`` (default: ``workers`` local processes). ``successful``:
    ``episodes`` counts the successful demonstrations, and as many more are made as fail
    (:func:`sim.generation.generate`). ``grasp_slip`` injects failures (see the module docstring);
    ``dataset.json`` records it when it is not 0. ``perturb`` (:mod:`sim.perturb`) makes a harder
    world; ``dataset.json`` records it when any axis is on, and each episode's ``meta.json`` its values.
    ``recipe`` (a name beside the task, a recipe file, or a :class:`Recipe`) repeats sub-tasks
    (:mod:`sim.tasks.tea.recipes`): ``dataset.json`` records it and lists its repeated sub-tasks in
    ``may_repeat``, each ``meta.json`` its steps and effect counts; the canonical recipe is the
    dataset without one, byte for byte."""
    from sim.rendering import check_size
    from sim.scenes import load_scene

    if order not in ("canonical", "varied"):
        raise UserError(f"--order must be canonical or varied, got {order!r}")
    if episodes < 1 or demonstrators < 1 or fps < 1:
        raise UserError("--episodes, --demonstrators and --fps must be at least 1")
    if recipe is not None and not isinstance(recipe, Recipe):
        recipe = load_recipe(recipe)
    if recipe is not None and recipe.is_canonical:
        recipe = None  # today's task: the dataset is the one generated without a recipe
    steps = len(SUBTASKS) if recipe is None else len(recipe.steps)
    if subtasks is None:
        subtasks = steps  # every step
    if not 1 <= subtasks <= steps:
        raise UserError(f"--subtasks must be between 1 and {steps}, got {subtasks}")
    if not 0.0 <= grasp_slip <= 1.0:
        raise ParameterError("grasp_slip", f"must be in [0, 1], got {grasp_slip}")
    model = load_scene("tea").model
    check_size(model, width, height)
    out = Path(out)
    people = Demonstrator.sample(demonstrators, np.random.default_rng(np.random.SeedSequence([seed, 0x7EA])))
    parts = out / ".rerun" if rerun_path else None
    config = TeaConfig(fps=fps, width=width, height=height, preset=preset, order=order, depth=depth,
                       rerun_parts=str(parts) if parts else None, subtasks=subtasks, grasp_slip=grasp_slip,
                       perturb=perturb, recipe=recipe)
    header = DatasetHeader(
        task="tea", labels=SUBTASKS, actors=ACTORS, fps=fps, width=width, height=height, cameras=(CAMERA,),
        render_preset=preset, seed=seed, episodes=episodes, successful=episodes if successful else None,
        states=robot_state_schema(model), may_repeat=recipe.repeated if recipe is not None else (),
        extra={"order": order, "demonstrators": [asdict(p) for p in people], "depth": depth,
               "subtasks": subtasks, **({"grasp_slip": grasp_slip} if grasp_slip else {}),
               **({"perturb": perturb.to_json()} if perturb.active else {}),
               **({"recipe": recipe.to_json()} if recipe is not None else {})},
    )
    metas = generate(header, out, TeaEpisode(tuple(people), config, seed), workers=workers, progress=progress,
                     executor=executor)
    if rerun_path:
        from sim.recording import merge_parts

        available = [parts / f"{i:06d}.rrd" for i in range(len(metas)) if (parts / f"{i:06d}.rrd").exists()]
        merge_parts(available, rerun_path, "temporal-lfd", f"tea-dataset-{seed}", tea_blueprint())
    return metas


def tea_blueprint():
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/episodes", contents="/episodes/**/camera/**", name="demonstration camera"),
            rrb.Vertical(
                rrb.StateTimelineView(origin="/episodes", contents="/episodes/**/subtask", name="sub-tasks"),
                rrb.Spatial3DView(origin="/episodes", contents="/episodes/**/world/**", name="gripper targets vs actual"),
                rrb.TimeSeriesView(origin="/episodes", contents="/episodes/**/tracking_error_mean_mm",
                                   name="tracking error (mm)"),
            ),
        ),
        collapse_panels=True,
    )
