"""The feature policies' accuracy on held-out demonstrations (``tlfd evaluate tea --model M`` of a
feature model): the max-entropy policy and BC from the model's ``features/``, and the GTI-like
baseline where the model is one, on the same decisions."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from formats.dataset import Episode
from formats.errors import DatasetError
from learning.demonstrations import load_dataset
from learning.perception.modeling_itr import FeatureModel
from learning.policies.feature_policy import (POLICIES_FILE, demonstrated_counts, instance_requirements,
                                              load_policies)
from learning.policies.feature_state import all_decisions, allowed_choices, demonstrated_precedence


def evaluate_policies(model_dir: Path, episodes: Sequence[Episode], frame_loss: float = 0.0) -> dict[str, Any]:
    """The saved policies' accuracy on the held-out demonstrators' decisions, with ``frame_loss``;
    beside it, how often the choice was one the training demonstrations' partial order allows
    (with varied orders the next sub-task is the demonstrator's habit, not the task's rule)."""
    folder = Path(model_dir) / "features"
    model = FeatureModel.load(folder)
    # A GTI-like model's features folder holds the encoder it trained on, not the feature policies
    # (those are fitted by `tlfd train tea --features` with the maxent or bc policy): it is scored alone.
    has_gti = (Path(model_dir) / "gti.pt").is_file()
    gti_only = has_gti and not (folder / POLICIES_FILE).exists()
    features, scorers = [], {}
    if not gti_only:
        features, maxent, bc, _ = load_policies(folder, model.labels, model.config.bottleneck)
        scorers = {"maxent": maxent, "bc": bc}
    by_index = {e.index: e for e in episodes}
    test_ids = [i for i in model.record["split"]["test_episodes"] if i in by_index]
    if not test_ids:
        raise DatasetError("the dataset holds none of the model's held-out demonstrations "
                           f"({', '.join(model.record['split']['test'])}); evaluate on the dataset it was trained on")
    decisions = all_decisions(model, [by_index[i] for i in test_ids], frame_loss, progress=True)
    chosen = {name: policy.probabilities(decisions.states(features)).argmax(axis=1)
              for name, policy in scorers.items()}
    train_ids = set(model.record["split"]["train_episodes"])
    training = [e for e in episodes if e.index in train_ids]
    before = demonstrated_precedence(training, model.labels)
    counts = demonstrated_counts(training)  # a recipe's repeats: the second sugar is allowed, in its turn
    allowed = allowed_choices(decisions, before, model.labels, [counts.get(label, 1) for label in model.labels],
                              instance_requirements(training, first=1))
    rows = np.arange(len(decisions))
    if has_gti:  # a GTI-like baseline's model: its choices on the same decisions
        from learning.policies.gti.modeling_gti import GtiPolicy, gti_choices

        gti = GtiPolicy.from_pretrained(Path(model_dir))
        chosen["gti"] = gti_choices(gti.model, [by_index[i] for i in test_ids], frame_loss)
    return {
        "frame_loss": frame_loss, "test_demonstrators": model.record["split"]["test"],
        "test_episodes": test_ids, "decisions": len(decisions), "features": features,
        "accuracy": {name: float((c == decisions.actions).mean()) for name, c in chosen.items()},
        "allowed": {name: float(allowed[rows, c].mean()) for name, c in chosen.items()},
        "chance": 1.0 / len(model.labels),
    }


def evaluate_features(model_dir: str | Path, data_dir: str | Path, task: str, frame_loss: float | None = None,
                      experiments: bool = False, out_dir: str | Path | None = None, executor: Any = None,
                      report: Callable[[str], None] = print) -> dict[str, Any]:
    """The feature policies of ``model_dir`` on ``data_dir``'s held-out demonstrations: with
    ``frame_loss``, their accuracy (``OUT/metrics.json``, default ``MODEL/eval-features``); with
    ``experiments``, the MSS paper's offline experiments (``MODEL/eval-experiments``). Returns
    ``{"metrics": ..., "experiments": ...}`` for what was run."""
    from learning.policies.feature_experiments import run_experiments

    model_dir = Path(model_dir)
    dataset = load_dataset(data_dir, task)
    successful = [e for e in dataset.episodes if e.success]
    done: dict[str, Any] = {}
    if experiments:
        out = Path(out_dir) if out_dir is not None else model_dir / "eval-experiments"
        model = FeatureModel.load(model_dir / "features")
        done["experiments"] = run_experiments(model, {e.index: e for e in successful}, out, report=report,
                                              executor=executor)
        report(f"experiments: {out / 'experiments.json'}")
    if frame_loss is not None:
        metrics = evaluate_policies(model_dir, successful, frame_loss)
        out = Path(out_dir) if out_dir is not None else model_dir / "eval-features"
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "metrics.json", metrics)
        acc, allowed = metrics["accuracy"], metrics["allowed"]
        report(f"{task}: {metrics['decisions']} decisions of {len(metrics['test_episodes'])} held-out demonstrations "
               f"({', '.join(metrics['test_demonstrators'])}), {frame_loss:.0%} of each segment's frames lost: "
               f"max-entropy {100 * acc['maxent']:.1f}%, BC {100 * acc['bc']:.1f}% (chance {100 * metrics['chance']:.1f}%); "
               f"choices the demonstrated order allows: max-entropy {100 * allowed['maxent']:.1f}%, "
               f"BC {100 * allowed['bc']:.1f}%")
        if "gti" in acc:
            report(f"GTI-like baseline: {100 * acc['gti']:.1f}% (allowed {100 * allowed['gti']:.1f}%)")
        report(f"metrics: {out / 'metrics.json'}")
        done["metrics"] = metrics
    return done
