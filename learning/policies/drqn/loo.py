"""Evaluating the DRQN as its paper did: the chosen action against the demonstrator's at each decision point.

A decision point is a listening window of a recorded session (:mod:`learning.policies.drqn.features`):
after an sd or a prompt, what the demonstrator did next. The DRQN's choice there is the action with
the highest Q-value among those the protocol allows (prompt while prompts are left, reward,
abort); the random policy picks one of the same actions uniformly, so its accuracy at a point is
``1 / allowed`` and its accuracy over the points is exact, not sampled.

:func:`leave_one_participant_out` trains one DRQN per participant on everyone else's sessions
(with the model folder's configuration) and scores it on that participant's decision points; every
fold is written to ``OUT/folds/<participant>.json`` as it finishes, so that a rerun resumes after
the last finished fold (a fold saved under another configuration or dataset is redone). The folds
are the jobs of an executor (:mod:`parallel.executors`: here, a pool of local processes, or Ray),
each fold depending on its participant only (the DRQN seeds itself from its configuration), so the
folds' figures are the same wherever and in whatever order they run.
:func:`held_out_decisions` scores a trained model on its own held-out participants.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.errors import DatasetError, ParameterError, UserError
from parallel.executors import Executor, LocalExecutor
from formats.jsonfile import read_json_object
from learning.demonstrations import load_dataset, split_key
from learning.policies.drqn.features import ACTIONS, ListeningWindow, admissible
from learning.policies.drqn.configuration_drqn import saved_config
from learning.policies.factory import model_type
from learning.policies.drqn.modeling_drqn import (
    DrqnModel, best_admissible, dataset_windows, fit_drqn, max_prompts_in, q_values,
)
from learning.threads import torch_threads


def score_decisions(network, windows: Sequence[ListeningWindow], max_prompts: int) -> dict[str, Any]:
    """Accuracy of the network's choices and of the random policy's at the given decision points."""
    q = q_values(network, [w.images for w in windows], [w.prompts for w in windows])
    chosen = [best_admissible(row, w.prompts, max_prompts) for row, w in zip(q, windows)]
    per_action: dict[str, dict[str, int]] = {}
    for w, c in zip(windows, chosen):
        entry = per_action.setdefault(ACTIONS[w.action], {"correct": 0, "total": 0})
        entry["total"] += 1
        entry["correct"] += int(c == w.action)
    correct = sum(int(c == w.action) for w, c in zip(windows, chosen))
    n = len(windows)
    return {
        "decision_points": n,
        "correct": correct,
        "accuracy": correct / n if n else None,
        "random_accuracy": float(np.mean([1.0 / len(admissible(w.prompts, max_prompts)) for w in windows])) if n else None,
        "per_action": per_action,
        "chosen": [ACTIONS[c] for c in chosen],
        "demonstrated": [ACTIONS[w.action] for w in windows],
    }


def _drqn_model(model_dir: Path) -> None:
    if model_type(model_dir) != "drqn":
        raise UserError(f"{model_dir}: the leave-one-participant-out evaluation is of a DRQN, "
                        f"not of a {model_type(model_dir)} model")


def _model_task(model_dir: Path) -> str:
    """The task a DRQN model was trained on (its ``model.json``'s ``task``)."""
    path = Path(model_dir) / "model.json"
    task = read_json_object(path, UserError).get("task")
    if not isinstance(task, str) or not task:
        raise UserError(f"{path}: field 'task' must name the task the DRQN was trained on")
    return task


def leave_one_participant_out(model_dir: str | Path, data_dir: str | Path, folds: int | None = None,
                              out_dir: str | Path | None = None, report: Callable[[str], None] | None = None,
                              progress: bool = True, executor: Executor | None = None) -> dict[str, Any]:
    """Leave-one-participant-out over the participants of ``data_dir`` (the first ``folds`` of them,
    in sorted order, when given) with the configuration of the DRQN in ``model_dir``; writes
    ``metrics.json`` and ``loo_folds.png`` (when matplotlib is installed) into ``out_dir``
    (default ``MODEL/eval-loo``). The folds run on ``executor`` (default: one after another, here).
    Returns the metrics."""
    from tqdm import tqdm

    model_dir, data_dir = Path(model_dir), Path(data_dir)
    executor = executor or LocalExecutor(1)
    _drqn_model(model_dir)
    config = saved_config(model_dir)
    task = _model_task(model_dir)
    dataset = _dataset(data_dir, task)
    config = dataclasses.replace(config, fps=float(dataset.fps))
    episodes = [e for e in dataset.episodes if e.success]
    groups = sorted({split_key(e) for e in episodes})
    if len(groups) < 2:
        raise DatasetError(f"{data_dir}: leave-one-participant-out needs at least 2 participants, got {len(groups)}")
    if folds is not None and folds < 1:
        raise ParameterError("folds", f"must be at least 1, got {folds}")
    chosen = groups[:folds] if folds is not None else groups
    out = Path(out_dir) if out_dir is not None else model_dir / "eval-loo"
    fingerprint = {"config": config.to_dict(), "dataset": str(data_dir.resolve()),
                   "dataset_seed": dataset.header.get("seed"), "episodes": len(episodes)}
    results: dict[str, dict[str, Any]] = {}
    for group in chosen:
        path = out / "folds" / f"{group}.json"
        if path.is_file():
            try:
                record = read_json_object(path, UserError)
            except UserError:
                continue
            if record.get("fingerprint") == fingerprint:
                results[group] = record
    pending = [g for g in chosen if g not in results]
    if report is not None and results:
        report(f"resuming: {len(results)} of {len(chosen)} folds done in {out / 'folds'}")
    bar = tqdm(total=len(chosen), initial=len(results), desc="leave-one-participant-out", unit="fold",
               disable=not progress)

    def finished(group: str, record: dict[str, Any]) -> None:
        record = {**record, "fingerprint": fingerprint}
        write_json_atomic(out / "folds" / f"{group}.json", record)
        results[group] = record
        bar.update(1)
        bar.set_postfix(participant=group, accuracy=f"{record['accuracy']:.3f}")

    # A fold's own bars only where the folds run here, one after another (workers' would interleave).
    inner = progress and isinstance(executor, LocalExecutor) and executor.workers == 1
    try:
        executor.run_each(run_fold, {g: (str(model_dir), str(data_dir), g, inner) for g in pending}, finished)
    finally:
        bar.close()
        _WINDOWS.clear()
        _DATASETS.clear()
    metrics = summarise_folds([results[g] for g in chosen], len(groups))
    metrics.update({"task": task, "model": str(model_dir), "data": str(data_dir), "config": config.to_dict()})
    write_json_atomic(out / "metrics.json", metrics)
    png = plot_folds(metrics, out / "loo_folds.png")
    if report is not None:
        report(format_folds(metrics))
        report(f"metrics: {out / 'metrics.json'}" + (f"; plot: {png}" if png else "; no plot (matplotlib is not installed)"))
    return metrics


# What a process has read of a dataset, by (dataset folder, configuration): its successful sessions,
# their listening windows and its frame rate; a worker that runs several folds reads the dataset once.
_WINDOWS: dict[tuple[str, str], tuple[list[Any], list[ListeningWindow], float]] = {}
# The dataset itself, by folder: the driver's read serves the folds that run in its process.
_DATASETS: dict[str, Any] = {}


def _dataset(data_dir: str | Path, task: str) -> Any:
    key = str(Path(data_dir).resolve())
    if key not in _DATASETS:
        _DATASETS.clear()  # one dataset at a time
        _DATASETS[key] = load_dataset(data_dir, task)
    return _DATASETS[key]


def run_fold(model_dir: str, data_dir: str, group: str, progress: bool = False) -> dict[str, Any]:
    """One fold, as an executor's job: the DRQN of ``model_dir``'s configuration trained on every
    participant of ``data_dir`` but ``group``, scored at ``group``'s decision points. It trains and
    scores on one torch thread, however many folds run at once (:mod:`learning.threads`): two
    folds on two threads each spin against each other on two cores, and a fold's figures must not
    depend on the number of workers."""
    with torch_threads(1):
        return _run_fold(model_dir, data_dir, group, progress)


def _run_fold(model_dir: str, data_dir: str, group: str, progress: bool) -> dict[str, Any]:
    began = time.perf_counter()
    config = saved_config(model_dir)
    key = (str(Path(data_dir).resolve()), json.dumps(config.to_dict(), sort_keys=True))
    if key not in _WINDOWS:
        task = _model_task(model_dir)
        dataset = _dataset(data_dir, task)
        episodes = [e for e in dataset.episodes if e.success]
        fps = float(dataset.fps)
        windows = dataset_windows(episodes, fps, dataclasses.replace(config, fps=fps),
                                  "read listening windows" if progress else None)
        _WINDOWS.clear()  # one dataset at a time
        _WINDOWS[key] = (episodes, windows, fps)
    episodes, windows, fps = _WINDOWS[key]
    config = dataclasses.replace(config, fps=fps, threads=1)
    train = [w for w in windows if w.group != group]
    test = [w for w in windows if w.group == group]
    max_prompts = max_prompts_in([e for e in episodes if split_key(e) != group])
    network, log = fit_drqn(train, config, max_prompts, progress=f"fold {group}" if progress else None)
    return {"participant": group, **score_decisions(network, test, max_prompts),
            "train_windows": len(train), "seconds": round(time.perf_counter() - began, 3), "training": log}


def summarise_folds(folds: Sequence[dict[str, Any]], participants: int) -> dict[str, Any]:
    """Per-fold accuracy, mean and (population) standard deviation, the random policy's, the extremes."""
    scored = [f for f in folds if f["accuracy"] is not None]
    accuracy = np.array([f["accuracy"] for f in scored])
    random = np.array([f["random_accuracy"] for f in scored])
    points = sum(f["decision_points"] for f in scored)
    best = max(scored, key=lambda f: f["accuracy"]) if scored else None
    worst = min(scored, key=lambda f: f["accuracy"]) if scored else None
    return {
        "participants": participants,
        "folds": [{k: f[k] for k in ("participant", "decision_points", "correct", "accuracy", "random_accuracy",
                                     "per_action", "train_windows", "seconds")} for f in folds],
        "mean_accuracy": float(accuracy.mean()) if scored else None,
        "std_accuracy": float(accuracy.std()) if scored else None,
        "random_mean_accuracy": float(random.mean()) if scored else None,
        "pooled_accuracy": sum(f["correct"] for f in scored) / points if points else None,
        "best_fold": None if best is None else {"participant": best["participant"], "accuracy": best["accuracy"]},
        "worst_fold": None if worst is None else {"participant": worst["participant"], "accuracy": worst["accuracy"]},
        "fold_seconds": sum(f["seconds"] for f in scored),
    }


def format_folds(metrics: dict[str, Any]) -> str:
    """The folds as a small text table."""
    lines = [f"  {'participant':<12} {'points':>6} {'DRQN':>7} {'random':>7}"]
    for f in metrics["folds"]:
        accuracy = "n/a" if f["accuracy"] is None else f"{100 * f['accuracy']:.1f}%"
        random = "n/a" if f["random_accuracy"] is None else f"{100 * f['random_accuracy']:.1f}%"
        lines.append(f"  {f['participant']:<12} {f['decision_points']:>6} {accuracy:>7} {random:>7}")
    if metrics["mean_accuracy"] is not None:
        lines.append(f"  mean {100 * metrics['mean_accuracy']:.1f}% ± {100 * metrics['std_accuracy']:.1f}% over "
                     f"{len(metrics['folds'])} fold(s); random {100 * metrics['random_mean_accuracy']:.1f}%")
    return "\n".join(lines)


def plot_folds(metrics: dict[str, Any], path: Path) -> Path | None:
    """Each fold's accuracy, their mean and the random policy's, as the DRQN paper's Fig. 5 (PNG)."""
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    folds = [f for f in metrics["folds"] if f["accuracy"] is not None]
    if not folds:
        return None
    names = [f["participant"] for f in folds]
    x = np.arange(len(folds))
    figure, axes = plt.subplots(figsize=(max(4.0, 0.6 * len(folds) + 2), 3.2), dpi=120)
    axes.plot(x, [100 * f["accuracy"] for f in folds], "o-", color="black", label="DRQN, participant held out")
    axes.axhline(100 * metrics["mean_accuracy"], color="grey", label=f"mean {100 * metrics['mean_accuracy']:.1f}%")
    axes.plot(x, [100 * f["random_accuracy"] for f in folds], "s--", color="grey", alpha=0.7, label="random policy")
    axes.set_xticks(x, names, rotation=45, ha="right")
    axes.set_ylim(0, 100)
    axes.set_ylabel("accuracy (%)")
    axes.set_xlabel("held-out participant")
    axes.legend(loc="lower right", fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(tmp)
    plt.close(figure)
    os.replace(tmp, path)
    return path


def held_out_decisions(model_dir: str | Path, data_dir: str | Path, split: str = "test",
                       out_dir: str | Path | None = None,
                       report: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Score a trained DRQN at the decision points of its held-out participants (``test``) or of
    every session (``all``); writes ``metrics.json`` (default ``MODEL/eval-decisions``)."""
    model_dir, data_dir = Path(model_dir), Path(data_dir)
    _drqn_model(model_dir)
    model = DrqnModel.load(model_dir)
    dataset = load_dataset(data_dir, model.task)
    episodes = [e for e in dataset.episodes if e.success]
    if split == "test":
        held_out = set(model.training.get("test_groups", []))
        episodes = [e for e in episodes if split_key(e) in held_out]
        if not episodes:
            raise ParameterError("split", f"'test': no episode of {data_dir} belongs to the model's held-out "
                                 f"group(s) ({', '.join(sorted(held_out)) or 'none recorded'}); 'all' takes every episode")
    elif split != "all":
        raise ParameterError("split", f"must be 'test' or 'all', got {split!r}")
    windows = dataset_windows(episodes, dataset.fps, model.config)
    metrics = {"task": model.task, "model": str(model_dir), "data": str(data_dir), "split": split,
               **score_decisions(model.network, windows, model.max_prompts)}
    out = Path(out_dir) if out_dir is not None else model_dir / "eval-decisions"
    write_json_atomic(out / "metrics.json", metrics)
    if report is not None:
        report(f"{model.task}: DRQN at {metrics['decision_points']} decision points ({split}): "
               f"{100 * (metrics['accuracy'] or 0):.1f}%, random {100 * (metrics['random_accuracy'] or 0):.1f}%")
        report(f"metrics: {out / 'metrics.json'}")
    return metrics
