"""The MSS paper's offline experiments (section IV-C) on a tea model's features, on held-out demonstrators.

``tlfd evaluate tea --model M --data D --experiments`` runs them into ``M/eval-experiments/``:

- **Fig. 4a**: accuracy against the number of top-ranked features (5 to 30), temporal (R-GCN
  erasure) against spatial (linear model) ranking, the max-entropy policy on every training
  demonstration;
- **Fig. 4a by demonstrations** (``fig4a_demos``): the same with 3, 5 and 8 training
  demonstrations (Fig. 4b's subsets), where the accuracy has room to tell the rankings apart;
- **Fig. 4b**: accuracy against the number of training demonstrations, both rankings, top 30;
- **Fig. 5**: the max-entropy policy against behaviour cloning, top 30 temporal features, against
  the number of demonstrations;
- **The paper's state** (``paper_state``: Fig. 4a, 4a by demonstrations and 4b again): the
  policies fitted on the last clip's features alone (section III-C). Our state adds *history* and
  *done* (:mod:`learning.policies.feature_state`), and *done* (the sub-tasks the demonstrator did before the
  decision) tells what has been done whatever the features: on canonical-order tea it saturates the accuracy with few
  features of either ranking and few demonstrations, which leaves the rankings nothing to differ
  on. With the features alone, the ranking is what the policy sees;
- **Table I**: accuracy with 0 to 40% of each held-out segment's frames removed (half from its
  start, half from its end), top 30 temporal.

The features themselves are learned once, from every training demonstrator (``tlfd train tea
--features``); only the policies see fewer demonstrations in Fig. 4b and 5. Each point with fewer
demonstrations than all is the mean over ``draws`` random subsets (seeded). Accuracy is the
paper's: correctly chosen next sub-tasks over sub-tasks executed.

The sweep's cells (one policy fitted on one subset of demonstrations and features, scored on the
held-out ones) are the jobs of an executor (:mod:`parallel.executors`: local processes or Ray); the
subsets are drawn here, before any cell runs, so the figures are the same wherever the cells run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formats.atomic import write_json_atomic
from parallel.executors import Executor, LocalExecutor
from learning.perception.modeling_itr import FeatureModel
from learning.policies.feature_policy import fit_policy
from learning.policies.feature_state import Decisions, accuracy, all_decisions

FEATURE_COUNTS = (5, 10, 15, 20, 25, 30)
DEMO_COUNTS = (3, 5, 8, 12, 15, 20, 25, 30, 36)
FRAME_LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4)
TOP = 30
FIG4A_DEMO_COUNTS = (3, 5, 8)


def _subsets(episodes: Sequence[int], size: int, draws: int, rng: np.random.Generator) -> list[list[int]]:
    if size >= len(episodes):
        return [list(episodes)]
    return [sorted(rng.choice(episodes, size=size, replace=False).tolist()) for _ in range(draws)]


def _series(rows: dict[str, dict[str, float]]) -> str:
    """``temporal 5: 100%, 10: 96%; spatial ...``: a figure's series for the log."""
    return "; ".join(f"{name} " + ", ".join(f"{x}: {100 * v:.0f}%" for x, v in row.items())
                     for name, row in rows.items())


def score_cell(kind: str, fit_on: Decisions, features: Sequence[int], classes: int, l2: float, seed: int,
               evaluate_on: Decisions) -> float:
    """One cell of the sweep, as an executor's job: the accuracy on ``evaluate_on`` of a ``kind`` policy
    fitted on ``fit_on`` over ``features``."""
    return accuracy(fit_policy(kind, fit_on, features, classes, l2=l2, seed=seed), evaluate_on, features)


def run_experiments(model: FeatureModel, episodes_by_index: dict[int, Any], out: Path, draws: int = 5,
                    seed: int = 0, l2: float = 1e-2, report: Callable[[str], None] | None = None,
                    progress: bool = True, executor: Executor | None = None) -> dict[str, Any]:
    """Every experiment of the module's docstring, the sweep's cells on ``executor`` (default: here,
    one after another); writes ``out/experiments.json`` and the plots."""
    say = report or (lambda line: None)
    split = model.record["split"]
    train_ids = [i for i in split["train_episodes"] if i in episodes_by_index]
    test_ids = [i for i in split["test_episodes"] if i in episodes_by_index]
    if not train_ids or not test_ids:
        raise ValueError("the dataset lacks the model's training or held-out demonstrations")
    classes = len(model.labels)
    episodes = [episodes_by_index[i] for i in train_ids + test_ids]
    rows: dict[int, np.ndarray] = {}  # each episode's reduced map, for every frame loss below
    decisions = all_decisions(model, episodes, 0.0, progress, rows)
    train, test = decisions.of(train_ids), decisions.of(test_ids)
    rankings = {kind: model.record["rankings"][kind]["overall"] for kind in ("temporal", "spatial")}
    top = min(TOP, model.config.bottleneck)
    results: dict[str, Any] = {"held_out_decisions": len(test), "training_demonstrations": len(train_ids),
                               "held_out_demonstrations": len(test_ids), "test_demonstrators": split["test"],
                               "top": top, "draws": draws, "l2": l2}
    results.update(run_sweep(train, test, train_ids, rankings, classes, top, model.config.bottleneck, draws, seed,
                             l2, progress, executor))
    paper = run_sweep(train.paper_state(), test.paper_state(), train_ids, rankings, classes, top,
                      model.config.bottleneck, draws, seed, l2, progress, executor, policies=())
    results["paper_state"] = {name: paper[name] for name in ("fig4a", "fig4a_demos", "fig4b")}
    paper_state = results["paper_state"]
    say(f"Fig. 4a (maxent, {len(train_ids)} demonstrations): {_series(results['fig4a'])}")
    for size, by_kind in results["fig4a_demos"].items():
        say(f"Fig. 4a ({size} demonstrations, mean of {draws} subsets): {_series(by_kind)}")
    for size, by_kind in paper_state["fig4a_demos"].items():
        say(f"Fig. 4a, the paper's state ({size} demonstrations): {_series(by_kind)}")
    say(f"Fig. 4a, the paper's state ({len(train_ids)} demonstrations): {_series(paper_state['fig4a'])}")
    say(f"Fig. 4b, the paper's state (top {top}): {_series(paper_state['fig4b'])}")
    say(f"Fig. 4b (maxent, top {top}): {_series(results['fig4b'])}")
    say(f"Fig. 5 (top {top} temporal): {_series(results['fig5'])}")

    maxent = fit_policy("maxent", train, rankings["temporal"][:top], classes, l2=l2)
    table: dict[str, float] = {}
    for loss in FRAME_LOSSES:
        lossy = test if loss == 0 else all_decisions(model, [episodes_by_index[i] for i in test_ids], loss, progress,
                                                     rows)
        table[f"{loss:.0%}"] = accuracy(maxent, lossy, rankings["temporal"][:top])
    results["table1_frame_loss"] = table
    say(f"Table I (frame loss, maxent, top {top} temporal): " + ", ".join(f"{k}: {100 * v:.0f}%"
                                                                          for k, v in table.items()))
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "experiments.json", results)
    results["plots"] = draw_experiments(out, results)
    write_json_atomic(out / "experiments.json", results)
    return results


def run_sweep(train: Decisions, test: Decisions, train_ids: Sequence[int], rankings: dict[str, Sequence[int]],
              classes: int, top: int, bottleneck: int, draws: int = 5, seed: int = 0, l2: float = 1e-2,
              progress: bool = False, executor: Executor | None = None,
              policies: Sequence[str] = ("maxent", "bc")) -> dict[str, Any]:
    """Fig. 4a, 4a by demonstrations, 4b and 5 from the decisions of the training and held-out
    demonstrations: each a mapping series -> x -> mean accuracy over the draws.

    ``fig4a_demos`` is Fig. 4a again with fewer demonstrations (``FIG4A_DEMO_COUNTS``), where the
    paper reads its claim ("for the same number of samples and task-features"; 5 temporal features
    from 5 demonstrations against 25 spatial ones): size -> ranking -> features -> accuracy. Its
    subsets are Fig. 4b's at the same size, so its top-``top`` column is Fig. 4b's point. Fig. 5
    compares ``policies`` (none: no Fig. 5); its max-entropy row is Fig. 4b's temporal one, the same
    fits.
    """
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    counts = [n for n in FEATURE_COUNTS if n <= bottleneck]
    # Every cell, keyed (figure, series, x, draw); the subsets drawn from ``rng`` one demonstration
    # count after another, so that a seed always draws the same ones.
    cells: dict[tuple[str, str, str, int], tuple[Any, ...]] = {}
    for kind in rankings:
        for n in counts:
            cells[("fig4a", kind, str(n), 0)] = ("maxent", train, rankings[kind][:n], classes, l2, seed, test)
    demo_counts = sorted({min(n, len(train_ids)) for n in DEMO_COUNTS})
    grid_sizes = sorted({n for n in FIG4A_DEMO_COUNTS if n < len(train_ids)})
    for n in demo_counts:
        subsets = _subsets(train_ids, n, draws, rng)
        for d, subset in enumerate(subsets):
            fit_on = train.of(subset)
            for kind in rankings:
                cells[("fig4b", kind, str(n), d)] = ("maxent", fit_on, rankings[kind][:top], classes, l2, seed, test)
                if n in grid_sizes:
                    for features in counts:
                        if features != top:  # the top column is Fig. 4b's cell
                            cells[(f"fig4a@{n}", kind, str(features), d)] = (
                                "maxent", fit_on, rankings[kind][:features], classes, l2, seed, test)
            for policy in policies:
                if policy != "maxent":  # Fig. 5's max-entropy policy is Fig. 4b's temporal cell
                    cells[("fig5", policy, str(n), d)] = (policy, fit_on, rankings["temporal"][:top], classes, l2,
                                                          seed, test)
    scores: dict[tuple[str, str, str, int], float] = {}
    bar = tqdm(total=len(cells), desc="experiment cells", unit="cell", disable=not progress)

    def finished(key: tuple[str, str, str, int], value: float) -> None:
        scores[key] = value
        bar.update(1)

    try:
        (executor or LocalExecutor(1)).run_each(score_cell, cells, finished)
    finally:
        bar.close()

    def mean(name: str, series: str, x: int) -> float:
        return float(np.mean([v for (f, s, x2, _), v in sorted(scores.items())
                              if f == name and s == series and x2 == str(x)]))

    def figure(name: str, series: Sequence[str], xs: Sequence[int]) -> dict[str, dict[str, float]]:
        """The mean over draws of each (series, x) of a figure, in the order of ``xs``."""
        return {s: {str(n): mean(name, s, n) for n in xs} for s in series}

    def grid_point(n: int, kind: str, features: int) -> float:
        return mean("fig4b", kind, n) if features == top else mean(f"fig4a@{n}", kind, features)

    fig4b = figure("fig4b", list(rankings), demo_counts)
    return {"fig4a": figure("fig4a", list(rankings), counts),
            "fig4a_demos": {str(n): {kind: {str(f): grid_point(n, kind, f) for f in counts} for kind in rankings}
                            for n in grid_sizes},
            "fig4b": fig4b,
            "fig5": {policy: dict(fig4b["temporal"]) if policy == "maxent"
                     else figure("fig5", [policy], demo_counts)[policy] for policy in policies}}


def draw_experiments(out: Path, results: dict[str, Any]) -> list[str]:
    """fig4a.png, fig4a_demos.png, paper_state_fig4a.png, fig4b.png, fig5.png and
    table1_frame_loss.png; none without matplotlib."""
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
    demos = results["training_demonstrations"]
    paper = results["paper_state"]
    grids = [("fig4a_demos", "Fig. 4a by demonstrations (maxent)", results["fig4a_demos"], results["fig4a"]),
             ("paper_state_fig4a", "Fig. 4a, the paper's state (last clip only)", paper["fig4a_demos"],
              paper["fig4a"])]
    for name, title, by_size, full in grids:
        if not by_size:
            continue
        figure, axis = plt.subplots(figsize=(6, 4))
        for colour, (size, by_kind) in enumerate([*by_size.items(), (str(demos), full)]):
            for kind, row in by_kind.items():
                axis.plot([int(k) for k in row], [100 * v for v in row.values()], marker="o", color=f"C{colour}",
                          linestyle="-" if kind == "temporal" else "--", label=f"{kind}, {size} demonstrations")
        axis.set_xlabel("top-ranked features")
        axis.set_ylabel("accuracy on held-out demonstrators (%)")
        axis.set_ylim(0, 105)
        axis.set_title(title)
        axis.legend(fontsize="x-small")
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
