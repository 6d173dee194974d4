"""The MSS paper's offline experiments (section IV-C) on a tea model's features, on held-out demonstrators.

``tlfd evaluate tea --model M --data D --experiments`` runs them into ``M/eval-experiments/``:

- **Fig. 4a**: accuracy against the number of top-ranked features (5 to 30), temporal (R-GCN
  erasure) against spatial (linear model) ranking, the max-entropy policy on every training
  demonstration;
- **Fig. 4b**: accuracy against the number of training demonstrations, both rankings, top 30;
- **Fig. 5**: the max-entropy policy against behaviour cloning, top 30 temporal features, against
  the number of demonstrations;
- **Table I**: accuracy with 0 to 40% of each held-out segment's frames removed (half from its
  start, half from its end), top 30 temporal.

The features themselves are learned once, from every training demonstrator (``tlfd train tea
--features``); only the policies see fewer demonstrations in Fig. 4b and 5. Each point with fewer
demonstrations than all is the mean over ``draws`` random subsets (seeded). Accuracy is the
paper's: correctly chosen next sub-tasks over sub-tasks executed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from learning.perception.modeling_itr import FeatureModel
from learning.tea_decisions import Decisions, accuracy, all_decisions, fit_policy

FEATURE_COUNTS = (5, 10, 15, 20, 25, 30)
DEMO_COUNTS = (3, 5, 8, 12, 15, 20, 25, 30, 36)
FRAME_LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4)
TOP = 30


def _subsets(episodes: Sequence[int], size: int, draws: int, rng: np.random.Generator) -> list[list[int]]:
    if size >= len(episodes):
        return [list(episodes)]
    return [sorted(rng.choice(episodes, size=size, replace=False).tolist()) for _ in range(draws)]


def run_experiments(model: FeatureModel, episodes_by_index: dict[int, Any], out: Path, draws: int = 5,
                    seed: int = 0, l2: float = 1e-2, report: Callable[[str], None] | None = None,
                    progress: bool = True) -> dict[str, Any]:
    """Every experiment of the module's docstring; writes ``out/experiments.json`` and the plots."""
    say = report or (lambda line: None)
    split = model.record["split"]
    train_ids = [i for i in split["train_episodes"] if i in episodes_by_index]
    test_ids = [i for i in split["test_episodes"] if i in episodes_by_index]
    if not train_ids or not test_ids:
        raise ValueError("the dataset lacks the model's training or held-out demonstrations")
    classes = len(model.labels)
    episodes = [episodes_by_index[i] for i in train_ids + test_ids]
    decisions = all_decisions(model, episodes, 0.0, progress)
    train, test = decisions.of(train_ids), decisions.of(test_ids)
    rankings = {kind: model.record["rankings"][kind]["overall"] for kind in ("temporal", "spatial")}
    rng = np.random.default_rng(seed)

    def score(kind: str, fit_on: Decisions, features: Sequence[int], evaluate_on: Decisions = test) -> float:
        return accuracy(fit_policy(kind, fit_on, features, classes, l2=l2, seed=seed), evaluate_on, features)

    top = min(TOP, model.config.bottleneck)
    results: dict[str, Any] = {"held_out_decisions": len(test), "training_demonstrations": len(train_ids),
                               "held_out_demonstrations": len(test_ids), "test_demonstrators": split["test"],
                               "top": top, "draws": draws, "l2": l2}
    counts = [n for n in FEATURE_COUNTS if n <= model.config.bottleneck]
    results["fig4a"] = {kind: {str(n): score("maxent", train, rankings[kind][:n]) for n in counts}
                        for kind in rankings}
    say(f"Fig. 4a (maxent, {len(train_ids)} demonstrations): " + "; ".join(
        f"{kind} " + ", ".join(f"{n}: {100 * v:.0f}%" for n, v in row.items()) for kind, row in results["fig4a"].items()))

    demo_counts = sorted({min(n, len(train_ids)) for n in DEMO_COUNTS})
    fig4b: dict[str, dict[str, float]] = {kind: {} for kind in rankings}
    fig5: dict[str, dict[str, float]] = {"maxent": {}, "bc": {}}
    for n in demo_counts:
        subsets = _subsets(train_ids, n, draws, rng)
        for kind in rankings:
            fig4b[kind][str(n)] = float(np.mean([score("maxent", train.of(s), rankings[kind][:top]) for s in subsets]))
        for policy in fig5:
            fig5[policy][str(n)] = float(np.mean([score(policy, train.of(s), rankings["temporal"][:top])
                                                  for s in subsets]))
    results["fig4b"], results["fig5"] = fig4b, fig5
    say(f"Fig. 4b (maxent, top {top}): " + "; ".join(
        f"{kind} " + ", ".join(f"{n}: {100 * v:.0f}%" for n, v in row.items()) for kind, row in fig4b.items()))
    say(f"Fig. 5 (top {top} temporal): " + "; ".join(
        f"{policy} " + ", ".join(f"{n}: {100 * v:.0f}%" for n, v in row.items()) for policy, row in fig5.items()))

    maxent = fit_policy("maxent", train, rankings["temporal"][:top], classes, l2=l2)
    table: dict[str, float] = {}
    for loss in FRAME_LOSSES:
        lossy = test if loss == 0 else all_decisions(model, [episodes_by_index[i] for i in test_ids], loss, progress)
        table[f"{loss:.0%}"] = accuracy(maxent, lossy, rankings["temporal"][:top])
    results["table1_frame_loss"] = table
    say(f"Table I (frame loss, maxent, top {top} temporal): " + ", ".join(f"{k}: {100 * v:.0f}%"
                                                                          for k, v in table.items()))
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "experiments.json", results)
    results["plots"] = draw_experiments(out, results)
    write_json_atomic(out / "experiments.json", results)
    return results


def draw_experiments(out: Path, results: dict[str, Any]) -> list[str]:
    """fig4a.png, fig4b.png, fig5.png and table1_frame_loss.png; none without matplotlib."""
    from learning.perception.itr_plots import _pyplot, _save

    plt = _pyplot()
    if plt is None:
        return []
    drawn = []
    panels = (("fig4a", "top-ranked features", "Fig. 4a: accuracy vs features (maxent)"),
              ("fig4b", "training demonstrations", f"Fig. 4b: accuracy vs demonstrations (top {results['top']})"),
              ("fig5", "training demonstrations", f"Fig. 5: maxent vs BC (top {results['top']} temporal)"))
    for name, xlabel, title in panels:
        figure, axis = plt.subplots(figsize=(6, 4))
        for series, row in results[name].items():
            axis.plot([int(k) for k in row], [100 * v for v in row.values()], marker="o", label=series)
        axis.set_xlabel(xlabel)
        axis.set_ylabel("accuracy on held-out demonstrators (%)")
        axis.set_ylim(0, 105)
        axis.set_title(title)
        axis.legend()
        figure.tight_layout()
        _save(figure, out / f"{name}.png")
        plt.close(figure)
        drawn.append(f"{name}.png")
    figure, axis = plt.subplots(figsize=(6, 4))
    row = results["table1_frame_loss"]
    axis.plot(list(row), [100 * v for v in row.values()], marker="o")
    axis.set_xlabel("frames removed from each held-out segment")
    axis.set_ylabel("accuracy (%)")
    axis.set_ylim(0, 105)
    axis.set_title("Table I: robustness to segmentation error")
    figure.tight_layout()
    _save(figure, out / "table1_frame_loss.png")
    plt.close(figure)
    drawn.append("table1_frame_loss.png")
    return drawn
