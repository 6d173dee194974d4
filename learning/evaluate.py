"""Evaluating an ITBN-RM policy on held-out sessions, as TR-LfD's section VI-A reports it.

Each test session is replayed as a stream of observation windows (20 frames every 7, at 15 fps
by default) and the policy decides, window by window, when to take which action. The replay is
a closed loop around the recorded person: an action the policy takes starts when it takes it,
lasting as long as the recorded one, and the person's recorded response keeps its latency to the
robot action it followed. A window shows the actor of the segment that overlaps it most (at least
``window_min_overlap_frames``), or NULL. Observations are that class exactly (``oracle``) or drawn
through a confusion matrix (``noisy``).

Two criteria, chosen by the task's nature:

- ``exact`` (an interaction, where the person's events are in the labels: the greeting): a
  session is correct when the policy takes exactly the recorded robot actions in order; an
  action is correct when the policy took it at its turn.
- ``partial_order`` (the robot's own sub-tasks only: tea): demonstrations differ in order, so a
  session is correct when the policy performs every recorded sub-task once, each only after the
  sub-tasks that precede it in every demonstration of the evaluated dataset (the partial order
  the demonstrations show); an action is correct when it was admissible when taken. Each action
  lasts as long as the recorded segment of the same label.

After a wrong action the session stops, and the actions left count as missed. Reported:
session-level accuracy and the accuracy for each atomic action, in ``metrics.json`` and a
printed table.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.errors import ParameterError, UserError
from learning.demonstrations import Episode, load_dataset, split_key
from learning.perception.confusion import confuser, load_confusion
from learning.observations import OBSERVATION_CLASSES
from learning.perception.labels import window_class
from learning.policies.factory import make_policy
from learning.policies.pretrained import ObservationWindow, Policy

OBSERVATION_MODES = ("oracle", "noisy", "learned")
SPLITS = ("test", "all")
CRITERIA = ("exact", "partial_order")

Observer = Callable[[str], str]


@dataclass
class SessionResult:
    """What the policy did in one replayed session."""

    episode: int
    participant: str | None
    expected: list[str]
    taken: list[str]
    windows: int
    windows_misread: int
    taken_correct: list[bool]  # each taken action: at its turn (exact) or admissible (partial order)

    @property
    def correct(self) -> bool:
        return sorted(self.taken) == sorted(self.expected) and all(self.taken_correct)


def demonstrated_precedence(episodes: Sequence[Episode]) -> dict[str, set[str]]:
    """For each robot label, the labels that start before it in every demonstration having both."""
    before: dict[str, set[str]] = {}
    seen_together: dict[tuple[str, str], int] = {}
    ordered: dict[tuple[str, str], int] = {}
    for episode in episodes:
        starts = {s.label: s.start_s for s in episode.segments if s.actor == "robot"}
        for a in starts:
            before.setdefault(a, set())
            for b in starts:
                if a != b:
                    seen_together[(a, b)] = seen_together.get((a, b), 0) + 1
                    ordered[(a, b)] = ordered.get((a, b), 0) + int(starts[a] < starts[b])
    for (a, b), together in seen_together.items():
        if ordered[(a, b)] == together:
            before[b].add(a)
    return before


def recorded_observer(perception, episode: Episode, fps: float,
                      outputs: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None = None) -> Observer:
    """The learned classifiers' class of each recorded window of ``episode``, window after window
    (the replay asks once per window, in order); NULL past the recording's end, where no video is.

    ``outputs`` collects (labels, video class, audio class, fused class) of the episode's windows."""
    from learning.perception.modeling_srl import episode_windows

    windows = episode_windows(episode, fps, perception.config)
    video, audio = perception.probabilities(windows.flow, windows.spectrogram)
    fused = perception.fuse(video, audio)
    if outputs is not None:
        outputs.append((windows.labels, video.argmax(1), audio.argmax(1), fused))
    classes = [OBSERVATION_CLASSES[k] for k in fused]
    asked = itertools.count()
    return lambda true_class: classes[j] if (j := next(asked)) < len(classes) else "NULL"


def make_observer(mode: str, confusion: dict[str, dict[str, float]], rng: np.random.Generator) -> Observer:
    """The window classifier: exact (oracle) or drawn from P(observed | true) (noisy)."""
    if mode == "oracle":
        return lambda true_class: true_class
    if mode != "noisy":
        raise ParameterError("observations", f"must be one of {', '.join(OBSERVATION_MODES)}, got {mode!r}")
    return confuser(confusion, rng)


def replay_session(policy: Policy, fps: float, episode: Episode, observe: Observer, horizon_s: float = 30.0,
                   step_times: list[float] | None = None,
                   precedence: dict[str, set[str]] | None = None) -> SessionResult:
    """Replay one recorded session around the policy (see the module docstring); the policy is
    reset first and must take the ends of its actions as reported (``action_end="reported"``).

    With ``precedence`` (see :func:`demonstrated_precedence`) the ``partial_order`` criterion
    applies; without it, ``exact``.
    """
    if policy.action_end != "reported":
        raise ValueError("replay_session needs a policy with action_end='reported'")
    policy.reset()
    spec = policy.windows
    robot = [segment for segment in episode.segments if segment.actor == "robot"]
    placed: list[tuple[str, float, float]] = []
    anchored: dict[int, list[tuple[float, float]]] = {}
    for segment in episode.segments:
        if segment.actor != "human":
            continue
        anchor = max((i for i, r in enumerate(robot) if r.start_s <= segment.start_s), default=None)
        if anchor is None:
            placed.append(("human", segment.start_s, segment.end_s))
        else:
            offset = segment.start_s - robot[anchor].start_s
            anchored.setdefault(anchor, []).append((offset, segment.end_s - segment.start_s))
    expected = [segment.label for segment in robot]
    recorded = {segment.label: segment for segment in robot}
    taken: list[str] = []
    taken_correct: list[bool] = []
    running_end: float | None = None
    last_end = max((s.end_s for s in episode.segments), default=0.0)
    windows = misread = 0
    min_overlap = spec.min_overlap_frames / fps
    while True:
        start = windows * spec.stride_frames / fps
        end = start + spec.window_frames / fps
        if end > last_end + horizon_s:
            break
        windows += 1
        if running_end is not None and running_end <= end:
            policy.action_finished(running_end)
            running_end = None
        truth = window_class(placed, start, end, min_overlap)
        observed = observe(truth)
        misread += observed != truth
        began = time.perf_counter()
        action = policy.step(ObservationWindow(start, end, observed))
        if step_times is not None:
            step_times.append(time.perf_counter() - began)
        if action is not None:
            k = len(taken)
            if precedence is None:
                ok = k < len(robot) and action == robot[k].label
            else:
                ok = action in recorded and action not in taken and precedence.get(action, set()) <= set(taken)
            taken.append(action)
            taken_correct.append(ok)
            if not ok:
                break
            if precedence is not None:
                k = robot.index(recorded[action])
            running_end = end + robot[k].end_s - robot[k].start_s
            placed.append(("robot", end, running_end))
            placed.extend(("human", end + offset, end + offset + duration) for offset, duration in anchored.get(k, []))
            last_end = max(last_end, running_end)
        if policy.finished:
            break
    return SessionResult(episode.index, episode.group, expected, taken, windows, misread, taken_correct)


def select_episodes(training: dict[str, Any], episodes: Sequence[Episode], split: str,
                    data_dir: Path) -> list[Episode]:
    """The episodes to evaluate: the successful ones of the model's held-out groups (``test``) or
    every successful one (``all``); a failed demonstration shows no task to replay."""
    episodes = [e for e in episodes if e.success]
    if split == "all":
        return list(episodes)
    if split != "test":
        raise ParameterError("split", f"must be one of {', '.join(SPLITS)}, got {split!r}")
    held_out = set(training.get("test_groups", []))
    chosen = [e for e in episodes if split_key(e) in held_out]
    if not chosen:
        raise ParameterError(
            "split", f"'test': no episode of {data_dir} belongs to the model's held-out group(s) "
            f"({', '.join(sorted(held_out)) or 'none recorded'}); 'all' evaluates every episode")
    return chosen


def summarise(results: Sequence[SessionResult]) -> dict[str, Any]:
    """Session-level accuracy and the accuracy of each atomic action."""
    atomic: dict[str, dict[str, float]] = {}
    for result in results:
        good = {label for label, ok in zip(result.taken, result.taken_correct) if ok}
        for label in result.expected:
            entry = atomic.setdefault(label, {"correct": 0, "total": 0})
            entry["total"] += 1
            entry["correct"] += int(label in good)
    for entry in atomic.values():
        entry["accuracy"] = entry["correct"] / entry["total"]
    correct = sum(r.correct for r in results)
    actions = sum(e["total"] for e in atomic.values())
    windows = sum(r.windows for r in results)
    return {
        "sessions": len(results),
        "sessions_correct": correct,
        "session_accuracy": correct / len(results) if results else 0.0,
        "atomic": atomic,
        "atomic_accuracy": sum(e["correct"] for e in atomic.values()) / actions if actions else 0.0,
        "windows": windows,
        "windows_misread": sum(r.windows_misread for r in results),
    }


def format_table(metrics: dict[str, Any]) -> str:
    """The metrics as a small text table."""
    lines = [
        f"{metrics['task']}: {metrics['sessions']} sessions ({metrics['observations']} observations, "
        f"{metrics['windows_misread']}/{metrics['windows']} windows misread)",
        f"  {'session':<10} {metrics['sessions_correct']:>4}/{metrics['sessions']:<4} "
        f"{100 * metrics['session_accuracy']:6.1f}%",
    ]
    for label, entry in metrics["atomic"].items():
        lines.append(f"  {label:<10} {entry['correct']:>4}/{entry['total']:<4} {100 * entry['accuracy']:6.1f}%")
    lines.append(f"  {'atomic':<10} {'':>9} {100 * metrics['atomic_accuracy']:6.1f}%")
    latency = metrics["step_latency_us"]
    lines.append(f"  policy step latency: median {latency['median']:.1f} us, p99 {latency['p99']:.1f} us "
                 f"({metrics['inference']} inference)")
    return "\n".join(lines)


def evaluate(model_dir: str | Path, data_dir: str | Path, observations: str = "oracle", seed: int = 0,
             confusion_path: str | Path | None = None, split: str = "test", task: str | None = None,
             inference: str = "fast", out_dir: str | Path | None = None,
             report: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Replay the sessions of ``data_dir`` under the model in ``model_dir``; write ``metrics.json``.

    ``out_dir`` defaults to ``MODEL_DIR/eval-<observations>``. Returns the metrics.
    """
    model_dir, data_dir = Path(model_dir), Path(data_dir)
    if observations not in OBSERVATION_MODES:
        raise ParameterError("observations", f"must be one of {', '.join(OBSERVATION_MODES)}, got {observations!r}")
    policy = make_policy(model_dir, inference=inference, action_end="reported")
    if task is not None and policy.task != task:
        raise UserError(f"{model_dir}: the model is for task {policy.task!r}, not {task!r}")
    dataset = load_dataset(data_dir, policy.task)
    if abs(dataset.fps - policy.fps) > 1e-9:
        raise UserError(f"{data_dir}: the dataset is filmed at {dataset.fps:g} fps, the model in {model_dir} "
                        f"was trained at {policy.fps:g} fps")
    confusion = load_confusion(Path(confusion_path) if confusion_path is not None else None)
    episodes = select_episodes(policy.training, dataset.episodes, split, data_dir)
    interactive = any(actor == "human" for actor in dataset.actors.values())
    criterion = "exact" if interactive else "partial_order"
    precedence = None if interactive else demonstrated_precedence(dataset.episodes)
    step_times: list[float] = []
    results = []
    perception, outputs = None, []
    if observations == "learned":
        from learning.perception.modeling_srl import SrlPerception

        perception = SrlPerception.load(model_dir / "perception")
    for episode in episodes:
        rng = np.random.default_rng([seed, episode.index])
        observer = recorded_observer(perception, episode, dataset.fps, outputs) if perception is not None \
            else make_observer(observations, confusion, rng)
        results.append(replay_session(policy, dataset.fps, episode, observer, step_times=step_times, precedence=precedence))
    latencies = np.asarray(step_times) * 1e6
    metrics = {
        "task": policy.task, "model": str(model_dir), "data": str(data_dir), "observations": observations,
        "seed": seed, "split": split, "inference": inference, "criterion": criterion,
        "failed_episodes_left_out": len(dataset.left_out),
        "precedence": {k: sorted(v) for k, v in precedence.items()} if precedence is not None else None,
        "confusion": confusion if observations == "noisy" else None,
        **summarise(results),
        "step_latency_us": {"mean": float(latencies.mean()), "median": float(np.median(latencies)),
                            "p99": float(np.percentile(latencies, 99)), "max": float(latencies.max())},
        "per_session": [{**asdict(r), "correct": r.correct} for r in results],
    }
    if outputs:
        from learning.perception.modeling_srl import confusion, per_class_accuracy

        labels, *predicted = (np.concatenate(column) for column in zip(*outputs))
        metrics["windows_learned"] = {
            name: {"accuracy": float(np.mean(classes == labels)), "per_class": per_class_accuracy(labels, classes),
                   "confusion": confusion(labels, classes)}
            for name, classes in zip(("video", "audio", "fused"), predicted)}
    out = Path(out_dir) if out_dir is not None else model_dir / f"eval-{observations}"
    write_json_atomic(out / "metrics.json", metrics)
    if report is not None:
        report(format_table(metrics))
        if dataset.left_out:
            report(f"{len(dataset.left_out)} failed demonstration(s) left out")
        report(f"metrics: {out / 'metrics.json'}")
    return metrics
