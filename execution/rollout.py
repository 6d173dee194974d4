"""Rollouts of a trained policy in the simulator, reported as LeRobot reports evaluations.

``rollout(task, model_dir, episodes, out)`` loads the policy its ``config.json`` names and runs ``episodes`` closed-loop episodes and writes::

    OUT/eval_info.json   {"task", "model", "observer", "seed", "episodes", "confusion",
                          "per_episode": [{"episode_ix", "seed", "success", "sum_reward", "max_reward",
                                           "actions", "failure", ...task's own fields}],
                          "aggregated": {"pc_success", "avg_sum_reward", "avg_max_reward", "n_episodes",
                                         "windows", "windows_misread"},
                          "table_i": [...] (greeting: accuracy for each response combination),
                          "video_paths": [...] (with video)}
    OUT/timing.json      wall-clock figures (eval_s, eval_ep_s, real-time factor); apart from
                         eval_info.json so that the same seed gives the same eval_info.json byte for byte
    OUT/videos/episode_000000.mp4   with ``video``
    OUT/.episodes/       the finished episodes of a run not yet complete: running again with the
                         same settings and the same model (by a hash of its files, not its path)
                         completes it (removed once eval_info.json is written)

Episode ``i`` draws all its randomness from ``SeedSequence([seed, 0xE7A1]).spawn(episodes)[i]``, a
stream no dataset uses (datasets draw from ``SeedSequence(seed)``, identities from
``[seed, 0x57D1]``, demonstrators from ``[seed, 0x7EA]``): results depend neither on the executor
(:mod:`parallel.executors`: local processes or Ray) nor on its workers, and the greeting's
participants are never the training data's. So an episode depends on its index and the settings
only, and a run completed over several tries (with any ``episodes``) gives what one run gives; a
rerun with other settings starts afresh, as a finished run's results are replaced by a new run's.

A run survives being killed as dataset generation does (:mod:`parallel.locking`): it holds
``OUT/.lock`` while it writes, so a second run into the same folder is refused; its workers die
with it; the next run removes the temporaries a dead one left.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from formats.atomic import write_json_atomic
from formats.errors import UserError
from parallel.executors import Executor, resolve_executor
from parallel.locking import output_lock, remove_temporaries
from learning.perception.confusion import load_confusion
from learning.policies.factory import make_policy
from learning.policies.pretrained import ACTION_ENDS, PretrainedPolicy
from execution.observers import observer_names
from execution.runtime import EpisodeHook, ObserverSpec, Session
from execution.tasks import get_runtime
from sim.perturb import NO_PERTURBATION_SPEC, PerturbSpec, sample

ROLLOUT_STREAM = 0xE7A1


def rollout_seeds(seed: int, episodes: int) -> list[np.random.SeedSequence]:
    """Each episode's seed sequence (see the module docstring)."""
    return np.random.SeedSequence([seed, ROLLOUT_STREAM]).spawn(episodes)


class VideoHook(EpisodeHook):
    """Writes the perception camera's frames of one episode to an MP4 (at the session's rate)."""

    def __init__(self, path: Path, width: int, height: int):
        self.path, self.width, self.height = path, width, height
        self.writer = None

    def attach(self, session: Session) -> None:
        from sim.video import VideoWriter

        self.writer = VideoWriter(self.path, int(session.fps), self.width, self.height)
        session.frame_sinks.append(lambda t, frame: self.writer.write(frame))

    def finish(self, session: Session) -> None:
        self.writer.close()


_POLICIES: dict[tuple[str, str, str], PretrainedPolicy] = {}


def _policy(model_dir: str, model_hash: str, action_end: str = "reported") -> PretrainedPolicy:
    """One policy per model, action-end mode and process: its compiled tables serve every episode."""
    key = (model_dir, model_hash, action_end)
    if key not in _POLICIES:
        _POLICIES[key] = make_policy(model_dir, action_end=action_end)
    return _POLICIES[key]


def model_hash(model_dir: Path) -> str:
    """A hash of the model's content (every file of its folder): a model retrained into the same
    folder is another model."""
    digest = hashlib.sha256()
    for path in sorted(p for p in Path(model_dir).rglob("*") if p.is_file() and not p.name.startswith(".")):
        relative = path.relative_to(model_dir)
        if relative.parts[0].startswith("eval-"):  # evaluation results written beside the model
            continue
        digest.update(str(relative).encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


@dataclass(frozen=True)
class RolloutJob:
    """Runs one episode (a picklable callable, for worker processes); returns (record, wall seconds)."""

    task: str
    model_dir: str
    model_hash: str
    observer: ObserverSpec
    width: int
    height: int
    preset: str
    render: bool
    parts_dir: str | None  # per-episode rerun part files
    video_dir: str | None
    recording_id: str
    time_limit_s: float | None = None
    grasp_slip: float = 0.0
    action_end: str = "reported"
    perturb: PerturbSpec = NO_PERTURBATION_SPEC

    def __call__(self, index: int, seed_seq: np.random.SeedSequence) -> tuple[dict[str, Any], float]:
        began = time.perf_counter()
        runtime = get_runtime(self.task)
        policy = _policy(self.model_dir, self.model_hash, self.action_end)
        hooks: list[EpisodeHook] = []
        recorder = None
        if self.parts_dir is not None:
            recorder = runtime.recorder(Path(self.parts_dir) / f"{index:06d}.rrd", self.recording_id, index)
            hooks.append(recorder)
        if self.video_dir is not None:
            hooks.append(VideoHook(Path(self.video_dir) / f"episode_{index:06d}.mp4", self.width, self.height))
        try:
            # The task's own options where they were asked for (a task may take neither): a time
            # limit other than its own, and an injected grasp failure.
            options: dict[str, float] = {}
            if self.time_limit_s is not None:
                options["time_limit_s"] = self.time_limit_s
            if self.grasp_slip > 0:
                options["grasp_slip"] = self.grasp_slip
            perturbation = sample(self.task, self.perturb, seed_seq)
            if perturbation.active:
                options["perturbation"] = perturbation
            record = runtime.run_episode(policy, index, seed_seq, self.observer, self.width, self.height,
                                         self.preset, self.render, hooks, **options)
            if perturbation.active:
                record["perturbation"] = perturbation.to_json()
        finally:
            if recorder is not None:
                recorder.close()
        return record, time.perf_counter() - began


def _check(episodes: int, observer: str, rerun_path: Path | None, video: bool, render: bool) -> None:
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}")
    if observer not in observer_names():
        raise UserError(f"--observer must be one of {', '.join(observer_names())}, got {observer!r}")
    if rerun_path is not None and rerun_path.suffix != ".rrd":
        raise UserError(f"--rerun must name a .rrd file, got {rerun_path}")
    if video and not render:
        raise UserError("--video needs rendering; leave out --no-render")


def _finished_episodes(folder: Path, settings: dict[str, Any], episodes: int,
                       parts: Path | None) -> dict[int, tuple[dict[str, Any], float]]:
    """(record, wall seconds) of the episodes an interrupted run with the same settings finished.

    Each finished episode's record is kept in ``folder`` until the run completes; other settings
    discard them (and the rerun parts), so one folder never mixes two runs.
    """
    marker = folder / "settings.json"
    if marker.exists() and json.loads(marker.read_text()) != json.loads(json.dumps(settings)):
        shutil.rmtree(folder)
        if parts is not None:
            shutil.rmtree(parts, ignore_errors=True)
    write_json_atomic(marker, settings)
    done = {}
    for i in range(episodes):
        path = folder / f"{i:06d}.json"
        if path.exists() and (parts is None or (parts / f"{i:06d}.rrd").exists()):
            saved = json.loads(path.read_text())
            done[i] = (saved["record"], float(saved["wall_s"]))
    return done


def rollout(task: str, model_dir: str | Path, episodes: int, out: str | Path, seed: int = 0, workers: int = 1,
            observer: str = "oracle", confusion_path: str | Path | None = None,
            rerun_path: str | Path | None = None, video: bool = False, width: int | None = None,
            height: int | None = None, preset: str = "fast", render: bool = True, progress: bool = True,
            observer_model: str | Path | None = None, report: Callable[[str], None] | None = None,
            executor: Executor | None = None, frame_drop: float = 0.0,
            time_limit_s: float | None = None, grasp_slip: float = 0.0,
            action_end: str = "reported", perturb: PerturbSpec = NO_PERTURBATION_SPEC) -> dict[str, Any]:
    """Run ``episodes`` rollouts of the model in ``model_dir``; write ``out/eval_info.json``; return it.

    The episodes run on ``executor`` (default: ``workers`` local processes).

    Running again into the same ``out`` with the same settings completes an interrupted run; a run
    into an ``out`` that another run is writing is a UserError.

    ``render=False`` skips the camera (the oracle and noisy observers read the simulator's ground
    truth, not the frames), for speed; frames are rendered otherwise, at ``width x height``.

    A policy that watches the camera itself (a :class:`~learning.policies.pretrained.VisualPolicy`,
    the tea's ``maxent`` and ``bc``) runs with ``observer="learned"`` only: it is its own perception.
    ``frame_drop`` loses each frame with that probability before perception sees it;
    ``time_limit_s`` replaces the task's time limit; ``grasp_slip`` makes each grasp fail with
    that probability (tea: an injected fault, to measure recovery). ``action_end`` is how a window
    policy learns that its own action ended: ``"reported"`` by the executor, or ``"observed"`` in its
    windows (TR-LfD's two modes). ``perturb`` (:mod:`sim.perturb`) makes a harder world: each
    episode draws its values from its seed, and its record in eval_info.json holds them.
    """
    model_dir, out = Path(model_dir), Path(out)
    rerun_path = Path(rerun_path) if rerun_path is not None else None
    runtime = get_runtime(task)
    _check(episodes, observer, rerun_path, video, render)
    executor = resolve_executor(executor, workers)
    if not 0.0 <= frame_drop <= 1.0:
        raise UserError(f"--frame-drop must be in [0, 1], got {frame_drop}")
    if time_limit_s is not None and not 0 < time_limit_s < float("inf"):
        raise UserError(f"--time-limit must be a positive number of seconds, got {time_limit_s}")
    if not 0.0 <= grasp_slip <= 1.0:
        raise UserError(f"--grasp-slip must be in [0, 1], got {grasp_slip}")
    if grasp_slip > 0 and "grasp_slip" not in runtime.rollout_faults:
        raise UserError(f"grasp_slip: the {task} task has no grasps to make slip")
    if action_end not in ACTION_ENDS:
        raise UserError(f"--action-end must be one of {', '.join(ACTION_ENDS)}, got {action_end!r}")
    policy = make_policy(model_dir, action_end=action_end)
    if policy.task != task:
        raise UserError(f"{model_dir}: the model is for task {policy.task!r}, not {task!r}")
    visual = policy.inputs == "frames"
    if visual and observer != "learned":
        raise UserError(f"the {policy.type} policy watches the camera through its own features: "
                        "roll out with --observer learned")
    if visual and action_end != "reported":
        raise UserError(f"--action-end does not apply to the {policy.type} policy: it is told nothing of its "
                        "actions' ends (it sees the camera only)")
    if visual and observer_model is not None:
        raise UserError(f"--observer-model does not apply to the {policy.type} policy (its features are its perception)")
    if frame_drop > 0 and not render:
        raise UserError("--frame-drop loses camera frames: leave out --no-render")
    confusion = load_confusion(Path(confusion_path) if confusion_path is not None else None)
    required = policy.required_frame_size
    default_size = required or (policy.frame_size if visual else runtime.rollout_size)
    width = default_size[0] if width is None else width
    height = default_size[1] if height is None else height
    if width < 1 or height < 1:
        raise UserError(f"--width and --height must be at least 1, got {width}x{height}")
    if required is not None and (width, height) != tuple(required):
        raise UserError(f"the {policy.type} policy learned from {required[0]}x{required[1]} frames: roll out at "
                        f"that size (--width {required[0]} --height {required[1]}), not {width}x{height}")
    if render:
        from sim.rendering import check_size
        from sim.scenes import load_scene

        check_size(load_scene(task).model, width, height)
    if observer == "learned" and observer_model is None and not visual:
        observer_model = model_dir  # the perception trained with the policy (tlfd train --perception srl)
    if observer == "learned" and not render:
        raise UserError("--observer learned watches the camera: leave out --no-render")
    parts = out / ".rerun" if rerun_path is not None else None
    content = model_hash(model_dir)
    settings = {"task": task, "model": content, "observer": observer,
                "observer_model": None if observer_model is None else str(observer_model), "seed": seed,
                "confusion": confusion,
                "width": width, "height": height, "preset": preset, "render": render, "video": video,
                "rerun": rerun_path is not None, "frame_drop": frame_drop, "time_limit_s": time_limit_s}
    if grasp_slip > 0:  # absent at 0, so that runs from before the option resume
        settings["grasp_slip"] = grasp_slip
    if action_end != "reported":  # absent at the default, for the same reason
        settings["action_end"] = action_end
    if perturb.active:
        settings["perturb"] = perturb.to_json()
    with output_lock(out):
        remove_temporaries(out, out / ".episodes", out / "videos", parts)
        resumed = _finished_episodes(out / ".episodes", settings, episodes, parts)
        recording_id = f"rollout-{task}-{seed}"
        spec = ObserverSpec(observer, confusion, None if observer_model is None else str(observer_model), frame_drop)
        job = RolloutJob(task, str(model_dir), content, spec, width, height, preset, render,
                         str(parts) if parts else None, str(out / "videos") if video else None, recording_id,
                         time_limit_s, grasp_slip, action_end, perturb)

        seeds = rollout_seeds(seed, episodes)
        records = {i: record for i, (record, _) in resumed.items()}
        walls = {i: wall for i, (_, wall) in resumed.items()}
        todo = [i for i in range(episodes) if i not in resumed]
        began = time.perf_counter()
        bar = tqdm(total=episodes, initial=len(resumed), unit="episode", desc=f"rollout {task}", disable=not progress)

        def finished(index: int, result: tuple[dict[str, Any], float]) -> None:
            records[index], walls[index] = result
            write_json_atomic(out / ".episodes" / f"{index:06d}.json", {"record": result[0], "wall_s": result[1]})
            bar.set_postfix(success=f"{sum(r['success'] for r in records.values())}/{len(records)}", refresh=False)
            bar.update()

        try:
            executor.run_each(job, {i: (i, seeds[i]) for i in todo}, finished)
        finally:
            bar.close()
        eval_s = time.perf_counter() - began

        per_episode = [records[i] for i in range(episodes)]
        successes = sum(e["success"] for e in per_episode)
        info: dict[str, Any] = {
            "task": task, "model": str(model_dir), "policy": policy.type, "observer": observer, "seed": seed,
            "episodes": episodes, "frame_drop": frame_drop, "time_limit_s": time_limit_s, "grasp_slip": grasp_slip,
            "confusion": confusion if observer == "noisy" else None,
            "render": {"width": width, "height": height, "preset": preset} if render else None,
            "per_episode": per_episode,
            "aggregated": {
                "pc_success": 100.0 * successes / episodes,
                "avg_sum_reward": float(np.mean([e["sum_reward"] for e in per_episode])),
                "avg_max_reward": float(np.mean([e["max_reward"] for e in per_episode])),
                "n_episodes": episodes,
                "windows": sum(e["windows"] for e in per_episode),
                "windows_misread": sum(e["windows_misread"] for e in per_episode),
            },
        }
        if action_end != "reported":
            info["action_end"] = action_end
        if perturb.active:
            info["perturb"] = perturb.to_json()
        info.update(runtime.summarise(per_episode))
        if video:
            info["video_paths"] = [f"videos/episode_{i:06d}.mp4" for i in range(episodes)]
        write_json_atomic(out / "eval_info.json", info)
        sim_s = sum(e["duration_s"] for e in per_episode)
        write_json_atomic(out / "timing.json", {
            "eval_s": eval_s, "eval_ep_s": eval_s / episodes, "executor": executor.name,
            "workers": executor.workers, "simulated_s": sim_s,
            "realtime_factor_per_worker": sim_s / sum(walls.values()),
            "episode_wall_s": [walls[i] for i in range(episodes)],
        })
        if rerun_path is not None:
            from execution.blueprints import rollout_blueprint
            from sim.recording import merge_parts

            titles = [(e["episode_ix"], runtime.episode_title(e)) for e in per_episode]
            merge_parts([parts / f"{i:06d}.rrd" for i in range(episodes)], rerun_path, "temporal-lfd", recording_id,
                        rollout_blueprint(runtime.extra_views, titles))
            shutil.rmtree(parts, ignore_errors=True)
        shutil.rmtree(out / ".episodes", ignore_errors=True)
    if report is not None:
        seen = (f"the {policy.type} policy's own perception of the camera" if visual else
                f"{observer} observer; {info['aggregated']['windows_misread']}/{info['aggregated']['windows']} "
                "windows misread")
        lost = f"; {frame_drop:.0%} of frames lost" if frame_drop > 0 else ""
        report(f"{task}: {successes}/{episodes} rollouts successful, pc_success {info['aggregated']['pc_success']:.1f} "
               f"({seen}{lost})")
        runtime.report(info, report)
        report(f"results: {out / 'eval_info.json'}" + (f"; recording: {rerun_path}" if rerun_path else ""))
    return info
