"""The ``stress`` section of ``tlfd reproduce``: every method's closed loop under every perturbation.

For each task and method, a stage runs :func:`execution.stress.stress` (what ``tlfd evaluate TASK
--stress`` runs) on one trained model: ``pc_success`` with no perturbation, at each axis x level,
and at ``all=1..3``, every cell on the same participants or placements. Each learned method is
trained twice:

- ``level0``: on the level-0 demonstrations, the model of the paper's section (``greeting_model``,
  ``greeting_reactive``, ``drqn_model``, ``tea_model``);
- ``all1``: on demonstrations of the same counts generated with ``--perturb all=1`` (each episode's
  values drawn within level 1's ranges): ``stress_greeting_data``, ``stress_drqn_data`` and
  ``stress_tea_data``, and the models trained on them.

Levels 2 and 3 then lie outside every training range: the held-out shift. The oracle observer's
ITBN-RM (it reads the simulator's ground truth, not the camera) is the yardstick of what the
perturbed task still allows; it is run once, on its level-0 model, without rendering.

The methods:

- greeting: ``itbn`` (the ITBN-RM with TR-LfD's learned perception), ``reactive`` (no temporal
  reasoning, on the same perception), ``drqn`` (the DRQN, which reads the cameras and the
  microphone itself) and ``oracle``;
- tea: ``maxent`` (the MSS max-entropy policy on the learned features), ``bc`` (the behaviour-cloning
  baseline on the same features and state, fitted in the same training) and ``oracle`` (the
  ITBN-RM on the oracle observer). The GTI-like baseline is not run here: its closed loop is
  0/100 without perturbation (docs/mss.md), so no cell of it can tell anything apart.

Each stage's results hold its table's cells (successes, episodes, ``pc_success``, the Wilson 95%
interval, and for a learned greeting observer the share of windows read right); the report gives
one table per task (one row per method x training, one column per cell) and a plot per axis of
``pc_success`` against level, every method on it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from execution.reproduce.stages import Stage, StageContext, StageRecord
from execution.stress import cell_text
from formats.errors import UserError

TRAININGS = ("level0", "all1")
GREETING_METHODS = ("itbn", "reactive", "drqn", "oracle")
TEA_METHODS = ("maxent", "bc", "oracle")
# A learned method's model stage for each training; the oracle runs on its level-0 model only.
MODEL_STAGES: dict[tuple[str, str], dict[str, str]] = {
    ("greeting", "itbn"): {"level0": "greeting_model", "all1": "stress_greeting_model"},
    ("greeting", "reactive"): {"level0": "greeting_reactive", "all1": "stress_greeting_reactive"},
    ("greeting", "drqn"): {"level0": "drqn_model", "all1": "stress_drqn_model"},
    ("greeting", "oracle"): {"level0": "greeting_itbn"},
    ("tea", "maxent"): {"level0": "tea_model", "all1": "stress_tea_model"},
    ("tea", "bc"): {"level0": "tea_model", "all1": "stress_tea_model"},
    ("tea", "oracle"): {"level0": "tea_itbn"},
}
# The perception a reactive policy watches with: the SRL of the ITBN-RM trained on the same data.
REACTIVE_PERCEPTION = {"level0": "greeting_model", "all1": "stress_greeting_model"}
# Per task: rollouts a cell in the full run, --quick's axes, the rollout options a stress stage adds,
# and a rollout's wall time with 2 workers on 2 cores (learned, oracle; for the estimate).
EPISODES = {"greeting": 8, "tea": 4}
QUICK_AXES = {"greeting": ["lighting", "audio_noise"], "tea": ["lighting", "dynamics"]}
QUICK_EPISODES = {"greeting": 2, "tea": 1}
EXTRA = {"greeting": {}, "tea": {"time_limit_s": 300.0}}
EPISODE_S = {"greeting": (5.0, 1.5), "tea": (35.0, 12.0)}
# The dataset whose camera size a greeting method's rollouts use (tea: the model's own size).
SIZE_FROM = {("greeting", "drqn"): "drqn_data", ("greeting", "itbn"): "greeting_data",
             ("greeting", "reactive"): "greeting_data", ("greeting", "oracle"): "greeting_data"}
DATA_TASK = {"greeting": "greeting", "drqn": "greeting", "tea": "tea"}
TRAINING_TEXT = {"level0": "trained on level 0", "all1": "trained on all=1"}
METHOD_TEXT = {
    ("greeting", "itbn"): "ITBN-RM, learned perception", ("greeting", "reactive"): "reactive, learned perception",
    ("greeting", "drqn"): "DRQN", ("greeting", "oracle"): "ITBN-RM, oracle observer (yardstick)",
    ("tea", "maxent"): "max-entropy, learned features", ("tea", "bc"): "BC, learned features",
    ("tea", "oracle"): "ITBN-RM, oracle observer (yardstick)",
}


def stress_stage_names() -> list[tuple[str, str, str, str]]:
    """``(stage name, task, method, training)`` of every stress stage, in the report's order."""
    names = []
    for (task, method), models in MODEL_STAGES.items():
        for training in TRAININGS:
            if training in models:
                names.append((f"stress_{task}_{method}_{training}", task, method, training))
    return names


def full_configs() -> dict[str, dict[str, Any]]:
    """The section's stages in the full run. The perturbed datasets take their counts from the
    level-0 datasets' stages (``greeting_data``, ``drqn_data``, ``tea_data``) and add their spec."""
    configs: dict[str, dict[str, Any]] = {
        "stress_greeting_data": {"perturb": "all=1"},
        "stress_greeting_model": {"itbn": {}, "srl": {}},
        "stress_greeting_reactive": {},
        "stress_drqn_data": {"perturb": "all=1"},
        "stress_drqn_model": {"drqn": {}},
        "stress_tea_data": {"perturb": "all=1"},
        "stress_tea_model": {"features": {}, "maxent": {}},
    }
    for name, task, _, _ in stress_stage_names():
        configs[name] = {"episodes": EPISODES[task], "levels": [1, 2, 3], "axes": [], **EXTRA[task]}
    return configs


def quick_changes() -> dict[str, dict[str, Any]]:
    """``--quick``: two rollouts a cell, level 2 and ``all`` only for two axes of each task."""
    changes: dict[str, dict[str, Any]] = {
        "stress_greeting_model": {"itbn": {}, "srl": {"epochs": 3}},
        "stress_drqn_model": {"drqn": {"epochs": 2}},
        "stress_tea_model": {"features": {"epochs": 4, "gcn_epochs": 20, "spatial_epochs": 20}},
    }
    for name, task, _, _ in stress_stage_names():
        changes[name] = {"episodes": QUICK_EPISODES[task], "levels": [2], "axes": QUICK_AXES[task]}
    return changes


def config_classes() -> dict[tuple[str, str], str]:
    """The nested configs of the section's training stages: (stage, field) -> the level-0 stage's same field."""
    return {("stress_greeting_model", "itbn"): "greeting_model", ("stress_greeting_model", "srl"): "greeting_model",
            ("stress_drqn_model", "drqn"): "drqn_model", ("stress_tea_model", "features"): "tea_model",
            ("stress_tea_model", "maxent"): "tea_model"}


def build_stress_stages(c: dict[str, dict[str, Any]], seed: int, run: dict[str, Any],
                        rollout_seed: int, tea_rollout_seed: int, seeds: dict[str, int]) -> list[Stage]:
    """The section's stages. ``run`` holds the pipeline's stage functions for data and training
    (``greeting_data``, ``drqn_data``, ``tea_data``, ``greeting_model``, ``greeting_reactive``,
    ``drqn_model``, ``tea_model``); ``seeds`` the perturbed datasets' own seeds."""
    g, d, t = c["greeting_data"], c["drqn_data"], c["tea_data"]
    size = "--width {width} --height {height}"
    spec = {name: c[f"stress_{name}_data"]["perturb"] for name in ("greeting", "drqn", "tea")}
    trained = [
        Stage("stress_greeting_data", "stress", run["greeting_data"], {**g, "perturb": spec["greeting"]},
              seeds["greeting"],
              f"tlfd generate greeting --episodes {g['sessions']} --participants {g['participants']} "
              f"--seed {seeds['greeting']} {size.format(**g)} --perturb {spec['greeting']} "
              "--out stages/stress_greeting_data/data", estimate_s=2.6 * g["sessions"]),
        Stage("stress_greeting_model", "stress", run["greeting_model"],
              {**c["stress_greeting_model"], "data": "stress_greeting_data"}, 0,
              "tlfd train greeting --perception srl --data stages/stress_greeting_data/data "
              "--out stages/stress_greeting_model/model", ("stress_greeting_data",), estimate_s=6 * g["sessions"]),
        Stage("stress_greeting_reactive", "stress", run["greeting_reactive"],
              {**c["stress_greeting_reactive"], "data": "stress_greeting_data"}, 0,
              "tlfd train greeting --policy reactive --data stages/stress_greeting_data/data "
              "--out stages/stress_greeting_reactive/model", ("stress_greeting_data",), estimate_s=10),
        Stage("stress_drqn_data", "stress", run["drqn_data"], {**d, "perturb": spec["drqn"]}, seeds["drqn"],
              f"tlfd generate greeting --max-prompts 2 --depth --episodes {d['sessions']} --participants "
              f"{d['participants']} --seed {seeds['drqn']} {size.format(**d)} --perturb {spec['drqn']} "
              "--out stages/stress_drqn_data/data", estimate_s=4.4 * d["sessions"]),
        Stage("stress_drqn_model", "stress", run["drqn_model"], {**c["stress_drqn_model"], "data": "stress_drqn_data"},
              0, "tlfd train greeting --policy drqn --data stages/stress_drqn_data/data "
              "--out stages/stress_drqn_model/model", ("stress_drqn_data",), estimate_s=180),
        Stage("stress_tea_data", "stress", run["tea_data"], {**t, "order": "varied", "perturb": spec["tea"]},
              seeds["tea"],
              f"tlfd generate tea --order varied --episodes {t['episodes']} --seed {seeds['tea']} "
              f"{size.format(**t)} --perturb {spec['tea']} --out stages/stress_tea_data/data",
              estimate_s=19 * t["episodes"]),
        Stage("stress_tea_model", "stress", run["tea_model"], {**c["stress_tea_model"], "data": "stress_tea_data"}, 0,
              "tlfd train tea --features --data stages/stress_tea_data/data --out stages/stress_tea_model/model",
              ("stress_tea_data",), estimate_s=6 * t["episodes"]),
    ]
    stages = []
    for name, task, method, training in stress_stage_names():
        if not c[name]["episodes"]:  # a stage of no rollouts is left out (with the trainings only it needs)
            continue
        config = dict(c[name])
        model = MODEL_STAGES[(task, method)][training]
        upstream = (model,)
        config.update({"task": task, "method": method, "training": training, "model": model})
        if (task, method) in SIZE_FROM:
            data = c[SIZE_FROM[(task, method)]]
            config.update({"width": data["width"], "height": data["height"]})
        if method == "reactive":
            config["perception"] = REACTIVE_PERCEPTION[training]
            upstream += (config["perception"],)
        cells = 1 + (len(config["axes"]) or _axis_count(task)) * len(config["levels"]) + len(config["levels"])
        episode_s = EPISODE_S[task][method == "oracle"]
        stage_seed = {"greeting": rollout_seed, "tea": tea_rollout_seed}[task]
        options = f"--episodes {config['episodes']} --seed {stage_seed}"
        options += f" --stress-levels {','.join(map(str, config['levels']))}"
        if config["axes"]:
            options += f" --stress-axes {','.join(config['axes'])}"
        if method == "oracle":
            options += " --observer oracle --no-render"
        elif method == "reactive":
            options += f" --observer-model stages/{config['perception']}/model"
        if "width" in config:
            options += f" --width {config['width']} --height {config['height']}"
        model_path = f"stages/{name}/model" if method == "bc" else f"stages/{model}/model"
        stages.append(Stage(name, "stress", _stress_stage, config, stage_seed,
                            f"tlfd evaluate {task} --stress --model {model_path} {options} --out stages/{name}",
                            upstream, estimate_s=cells * config["episodes"] * episode_s))
    needed = {name for stage in stages for name in stage.upstream}
    for stage in reversed(trained):  # downstream first, so that a needed model's data is needed too
        if stage.name in needed:
            needed.update(stage.upstream)
    return [stage for stage in trained if stage.name in needed] + stages


def _axis_count(task: str) -> int:
    from sim.perturb import task_axes

    return len(task_axes(task))


def _bc_model(maxent_model: Path, folder: Path) -> Path:
    """The BC baseline's model folder: the feature training's folder (it fitted both policies,
    ``features/policies.json`` and ``bc.pt``) with a ``config.json`` that names ``bc``."""
    from learning.policies.bc.configuration_bc import BcConfig

    model = folder / "model"
    shutil.copytree(maxent_model, model)
    fields = json.loads((maxent_model / "config.json").read_text())
    fields["type"] = "bc"
    BcConfig.from_dict(fields, str(maxent_model / "config.json")).save(model / "config.json")
    return model


def _stress_stage(context: StageContext) -> dict[str, Any]:
    from execution.stress import stress

    c = context.config
    model = context.upstream[c["model"]].folder / "model"
    if c["method"] == "bc":
        model = _bc_model(model, context.folder)
    options: dict[str, Any] = {"executor": context.executor}
    options.update({key: c[key] for key in ("width", "height", "time_limit_s") if key in c})
    observer = "learned"
    if c["method"] == "oracle":
        observer, options["render"] = "oracle", False
    elif c["method"] == "reactive":
        options["observer_model"] = context.upstream[c["perception"]].folder / "model"
    elif c["method"] == "drqn":
        observer = "oracle"  # the DRQN reads the cameras and the microphone itself; no observer is asked
    table = stress(c["task"], model, context.folder / "stress", episodes=c["episodes"], seed=context.seed,
                   levels=c["levels"], axes=c["axes"] or None, observer=observer, report=context.report, **options)
    return {"task": c["task"], "method": c["method"], "training": c["training"], "cells": table["cells"]}


# ---------------------------------------------------------------------------------------------
# figures, tables and plots


def _records(records: dict[str, StageRecord]) -> list[tuple[StageRecord, str, str, str]]:
    return [(records[name], task, method, training) for name, task, method, training in stress_stage_names()
            if name in records]


def stress_figures(records: dict[str, StageRecord], figure: Any) -> list[dict[str, Any]]:
    """One figure for each stage's unperturbed cell and each ``all=K`` cell (the whole table is in
    REPORT.md): ``pc_success`` as a fraction, its count and Wilson interval in the text."""
    figures = []
    for record, task, method, training in _records(records):
        for cell in record.results["cells"]:
            if cell["axis"] not in ("none", "all"):
                continue
            where = "no perturbation" if cell["axis"] == "none" else cell["cell"]
            figures.append(figure(f"stress.{task}.{method}.{training}.{cell['cell']}", "stress", record,
                                  f"{task}, {METHOD_TEXT[(task, method)]}, {TRAINING_TEXT[training]}: "
                                  f"closed loop at {where}", cell["pc_success"] / 100, cell_text(cell),
                                  data=f"stress/cells/{cell['cell']}/eval_info.json"))
    return figures


def _cell_table(title: str, intro: str, task: str, rows: list[tuple[StageRecord, str, str]], cells: list[str],
                text: Callable[[dict[str, Any] | None], str]) -> list[str]:
    """One table of REPORT.md: a row per method x training, a column per cell, ``text`` of each
    cell (``None`` where the row has no such cell)."""
    lines = [f"### {task}: {title}", "", intro, "",
             "| method | training | " + " | ".join(cells) + " |", "|---|---|" + "---|" * len(cells)]
    for record, method, training in rows:
        by_cell = {c["cell"]: c for c in record.results["cells"]}
        lines.append(f"| {METHOD_TEXT[(task, method)]} | {TRAINING_TEXT[training]} | "
                     + " | ".join(text(by_cell.get(c)) for c in cells) + " |")
    return lines + [""]


def _window_text(cell: dict[str, Any] | None) -> str:
    if cell is None or "window_accuracy" not in cell:
        return ""
    return f"{100 * cell['window_accuracy']:.1f}% ({cell['windows']})"


def stress_tables(records: dict[str, StageRecord]) -> list[str]:
    """REPORT.md's tables: per task one row per method x training, one column per cell; then, for
    the learned greeting observers, the share of windows read right in each cell beside it."""
    lines: list[str] = []
    for task in ("greeting", "tea"):
        rows = [(r, m, t) for r, task_, m, t in _records(records) if task_ == task]
        if not rows:
            continue
        cells = list(dict.fromkeys(c["cell"] for r, _, _ in rows for c in r.results["cells"]))
        lines += _cell_table("closed-loop successes a cell",
                             "A cell: successes/rollouts (pc_success; Wilson 95% interval); every cell of a row on "
                             "the same participants or placements. Levels 2 and 3 lie outside every training range.",
                             task, rows, cells, lambda cell: cell_text(cell) if cell is not None else "not run")
        # Only a policy that reads a learned observer's windows has their accuracy (execution.stress).
        seeing = [(r, m, t) for r, m, t in rows if any("window_accuracy" in c for c in r.results["cells"])]
        if seeing:
            lines += _cell_table("windows read right by the learned perception, a cell",
                                 "The share of the rollouts' observation windows whose fused class was the true one, "
                                 "beside the closed loop above: how much of a cell's drop the perception explains.",
                                 task, seeing, cells, _window_text)
    return lines


def stress_plots(plt: Any, folder: Path, records: dict[str, StageRecord], save: Any) -> list[str]:
    """``stress_<task>.png``: one panel per axis and one for ``all``, ``pc_success`` against level
    (level 0: the unperturbed cell), one line per method x training."""
    drawn = []
    for task in ("greeting", "tea"):
        rows = [(r, m, t) for r, task_, m, t in _records(records) if task_ == task]
        if not rows:
            continue
        axes_names = list(dict.fromkeys(c["axis"] for r, _, _ in rows for c in r.results["cells"]
                                        if c["axis"] not in ("none", "all"))) + ["all"]
        columns = min(4, len(axes_names))
        lines_of = -(-len(axes_names) // columns)
        figure, panels = plt.subplots(lines_of, columns, figsize=(3.2 * columns, 2.6 * lines_of), squeeze=False)
        for panel, axis_name in zip(panels.flat, axes_names):
            for record, method, training in rows:
                by_level = {0: c for c in record.results["cells"] if c["axis"] == "none"}
                by_level.update({c["level"]: c for c in record.results["cells"] if c["axis"] == axis_name})
                levels = sorted(by_level)
                panel.plot(levels, [by_level[k]["pc_success"] for k in levels], marker="o",
                           linestyle="-" if training == "level0" else "--", label=f"{method} ({training})")
            panel.set_title(axis_name, fontsize=9)
            panel.set_ylim(-5, 105)
            panel.set_xticks([0, 1, 2, 3])
            panel.set_xlabel("level", fontsize=8)
            panel.set_ylabel("pc_success", fontsize=8)
        for panel in list(panels.flat)[len(axes_names):]:
            panel.axis("off")
        panels.flat[0].legend(fontsize=6)
        figure.suptitle(f"{task}: closed loop against perturbation level")
        drawn.append(save(plt, figure, folder / f"stress_{task}.png"))
    return drawn


def check_stress_configs(configs: dict[str, dict[str, Any]]) -> None:
    """Refuse a stress stage's bad levels, axes or episodes, and a bad spec, before any stage runs."""
    from execution.stress import stress_cells
    from sim.perturb import parse_spec

    for task in ("greeting", "drqn", "tea"):
        spec = configs[f"stress_{task}_data"]["perturb"]
        try:
            parse_spec(DATA_TASK[task], spec)
        except UserError as error:
            raise UserError(f"--config stress_{task}_data.perturb: {error}") from None
    for name, task, _, _ in stress_stage_names():
        c = configs[name]
        if c["episodes"] < 0:
            raise UserError(f"--config {name}.episodes must be >= 0 (0: the stage is left out), got {c['episodes']}")
        try:
            stress_cells(task, c["axes"] or None, c["levels"])
        except UserError as error:
            raise UserError(f"--config {name}: {error}") from None
