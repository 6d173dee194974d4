"""The stress table of one model (``tlfd evaluate TASK --stress``): closed-loop ``pc_success`` at
each perturbation axis and level, and with every axis at once.

Each cell is an ordinary rollout (:func:`execution.rollout.rollout`) into ``OUT/cells/<cell>/``,
with the cell's ``--perturb`` and the same seed, so every cell meets the same participants or
placements; a rerun resumes cell by cell and episode by episode. The table is computed from the
cells' ``eval_info.json`` files alone (:func:`stress_table`): each cell's successes of its
episodes, ``pc_success`` and its Wilson 95% interval (scipy's ``binomtest``), and where a learned
observer read windows (the greeting), the share of them it read right. A cell is
``none`` (no perturbation), ``AXIS=LEVEL`` or ``all=LEVEL``.

    OUT/cells/<cell>/eval_info.json   the cell's rollouts
    OUT/stress.json                   {"task", "model", "observer", "episodes", "seed", "training_levels",
                                       "cells": [...]}
    OUT/stress.md                     the table, one row per axis, one column per level
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from formats.atomic import write_json_atomic
from formats.errors import UserError
from sim.perturb import LEVELS, parse_spec, task_axes


def wilson(successes: int, trials: int) -> tuple[float, float]:
    """The Wilson score 95% interval of a proportion, in percent."""
    from scipy.stats import binomtest

    interval = binomtest(successes, trials).proportion_ci(confidence_level=0.95, method="wilson")
    return 100.0 * float(interval.low), 100.0 * float(interval.high)


def stress_cells(task: str, axes: Sequence[str] | None, levels: Sequence[int]) -> list[str]:
    """``none``, then each axis at each level, then ``all`` at each level."""
    known = [axis.name for axis in task_axes(task)]
    if not known:
        raise UserError(f"--stress: the {task} task declares no perturbation axes")
    chosen = list(axes) if axes else known
    unknown = [a for a in chosen if a not in known]
    if unknown:
        raise UserError(f"--stress-axes: unknown axis {unknown[0]!r} for {task}; expected one of {', '.join(known)}")
    bad = [level for level in levels if level not in LEVELS[1:]]
    if bad or not levels:
        raise UserError(f"--stress-levels must be levels 1-3, got {','.join(map(str, levels)) or 'none'}")
    return ["none"] + [f"{axis}={level}" for axis in chosen for level in levels] + [f"all={level}" for level in levels]


def training_levels(model_dir: str | Path) -> dict[str, int]:
    """Each axis's level in the ``--perturb`` of the data the model was trained on (``model.json``'s
    ``training.perturb``; none for level-0 data). An axis given custom ranges counts as level 3."""
    from formats.jsonfile import read_json_object

    training = read_json_object(Path(model_dir) / "model.json", UserError).get("training") or {}
    perturb = training.get("perturb") or {}
    levels = {axis: int(level) for axis, level in (perturb.get("levels") or {}).items()}
    levels.update({axis: LEVELS[-1] for axis in perturb.get("custom") or {}})
    return levels


def held_out_only(cells: Sequence[str], trained: dict[str, int], model_dir: str | Path) -> None:
    """Refuse a cell inside the training range (an axis at a level at or below the one it was trained
    at; ``all=L`` when any axis was trained at L or above): a held-out table has only unseen levels."""
    for cell in cells:
        axis, _, level = cell.partition("=")
        if not level:
            continue
        inside = (any(trained_level >= int(level) for trained_level in trained.values()) if axis == "all"
                  else trained.get(axis, 0) >= int(level))
        if inside:
            spec = ",".join(f"{a}={k}" for a, k in sorted(trained.items()))
            raise UserError(f"--stress-held-out: cell {cell} lies inside the training range of {model_dir} "
                            f"(trained on --perturb {spec}); choose higher --stress-levels")


def stress_table(out: str | Path) -> dict[str, Any]:
    """The table of the cells in ``OUT/cells/`` (each from its eval_info.json alone)."""
    cells = []
    for info_path in sorted(Path(out).glob("cells/*/eval_info.json")):
        info = json.loads(info_path.read_text())
        successes = sum(bool(e["success"]) for e in info["per_episode"])
        trials = len(info["per_episode"])
        low, high = wilson(successes, trials)
        name = info_path.parent.name
        axis, _, level = name.partition("=")
        cell = {"cell": name, "axis": axis, "level": int(level) if level else 0, "successes": successes,
                "episodes": trials, "pc_success": 100.0 * successes / trials, "wilson_95": [low, high]}
        windows = info.get("aggregated", {}).get("windows")
        if windows and info.get("observer") == "learned" and _reads_windows(info.get("policy")):
            cell.update(windows=windows, window_accuracy=1.0 - info["aggregated"]["windows_misread"] / windows)
        cells.append(cell)
    return {"cells": sorted(cells, key=lambda c: (c["axis"] != "none", c["axis"] == "all", c["axis"], c["level"]))}


def _reads_windows(policy_type: str | None) -> bool:
    """Whether a policy decides from an observer's windows (whose misreadings a rollout counts); a
    policy that watches the camera through its own features has none misread by construction."""
    from learning.policies.factory import policy_class

    try:
        return policy_class(str(policy_type)).inputs == "windows"
    except UserError:  # an eval_info of a policy this code does not know: no window accuracy
        return False


def cell_text(cell: dict[str, Any] | None) -> str:
    """A cell as the tables print it: successes/episodes (pc_success; Wilson interval); empty for none."""
    if cell is None:
        return ""
    low, high = cell["wilson_95"]
    return f"{cell['successes']}/{cell['episodes']} ({cell['pc_success']:.0f}%; {low:.0f}-{high:.0f})"


def _markdown(table: dict[str, Any]) -> str:
    levels = sorted({c["level"] for c in table["cells"] if c["level"]})
    rows: dict[str, dict[int, dict[str, Any]]] = {}
    for cell in table["cells"]:
        rows.setdefault(cell["axis"], {})[cell["level"]] = cell
    plain = rows.pop("none", {}).get(0)
    lines = [f"# Stress table: {table['task']}, {table['observer']} observer", "",
             f"Model `{table['model']}`; {table['episodes']} rollouts a cell, seed {table['seed']} (the same "
             "participants or placements in every cell). A cell: successes/rollouts (pc_success; Wilson 95% interval).",
             "", f"Without perturbation: {cell_text(plain) or 'not run'}.", "",
             "| axis | " + " | ".join(f"level {k}" for k in levels) + " |",
             "|---|" + "---|" * len(levels)]
    lines += [f"| {axis} | " + " | ".join(cell_text(by_level.get(k)) for k in levels) + " |"
              for axis, by_level in rows.items()]
    return "\n".join(lines) + "\n"


def stress(task: str, model_dir: str | Path, out: str | Path, episodes: int = 10, seed: int = 0,
           levels: Sequence[int] = (1, 2, 3), axes: Sequence[str] | None = None, observer: str = "learned",
           report: Callable[[str], None] | None = None, held_out: bool = False,
           **rollout_options: Any) -> dict[str, Any]:
    """Roll the model out in every cell (resuming what a run before finished); write and return the table.

    ``held_out``: refuse, before any rollout, a cell inside the model's training range
    (:func:`held_out_only`). The table records the training's levels either way."""
    from execution.rollout import rollout

    out = Path(out)
    cells = stress_cells(task, axes, levels)
    trained = training_levels(model_dir)
    if held_out:
        held_out_only(cells, trained, model_dir)
    for index, cell in enumerate(cells):
        spec = parse_spec(task, None if cell == "none" else cell)
        info = rollout(task, model_dir, episodes, out / "cells" / cell, seed=seed, observer=observer, perturb=spec,
                       **rollout_options)
        if report is not None:
            successes = sum(bool(e["success"]) for e in info["per_episode"])
            report(f"stress {index + 1}/{len(cells)} {cell}: {successes}/{episodes}")
    table = {"task": task, "model": str(model_dir), "observer": observer, "episodes": episodes, "seed": seed,
             "training_levels": trained, **stress_table(out)}
    write_json_atomic(out / "stress.json", table)
    tmp = out / ".stress.md.tmp"
    tmp.write_text(_markdown(table))
    tmp.replace(out / "stress.md")
    if report is not None:
        report(f"stress table: {out / 'stress.md'}")
    return table
