"""``reproduce()``: run the stages of the chosen sections into ``OUT`` and write the report."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from execution.reproduce.pipeline import DEFAULT_SECTIONS, FULL, SECTIONS, build_stages, stage_configs
from execution.reproduce.report import collect, draw_plots, write_report, write_results
from execution.reproduce.code import snapshot
from execution.reproduce.stages import check_config_overrides, run_stages, with_upstream
from formats.atomic import write_json_atomic
from formats.errors import UserError
from parallel.executors import Executor, resolve_executor
from formats.jsonfile import read_json
from parallel.locking import output_lock


def load_overrides(path: Path | None) -> dict[str, dict[str, Any]]:
    """A ``--config`` file: ``{stage: {field: value}}`` over the defaults; checked against them."""
    if path is None:
        return {}
    overrides = read_json(path, UserError)
    check_config_overrides(overrides, FULL, str(path))
    return overrides


def changed_counts(configs: dict[str, dict[str, Any]]) -> dict[str, dict[str, list[Any]]]:
    """Each stage's fields that differ from the full run's, as ``[full, here]``."""
    return {name: {k: [FULL[name].get(k), v] for k, v in config.items() if k in FULL[name] and FULL[name][k] != v}
            for name, config in configs.items()
            if any(k in FULL[name] and FULL[name][k] != v for k, v in config.items())}


def reproduce(out: str | Path, quick: bool = False, only: Sequence[str] | None = None, seed: int = 0,
              workers: int = 1, config_path: str | Path | None = None, progress: bool = True,
              report: Callable[[str], None] = print, argv: Sequence[str] = (),
              executor: Executor | None = None) -> dict[str, Any]:
    """Run the default sections (or those in ``only`` and their upstream stages) into ``out``; write
    ``results.json``, ``REPORT.md`` and ``plots/``; returns the results.

    The stages' episodes, folds and sweep cells run on ``executor`` (default: ``workers`` local
    processes); the results are the same on any. Stages already finished in ``out`` with the same
    key (code, config, seed, upstream) are not run again; ``OUT/run.json`` lists the stages this
    call ran and those it found cached. The report covers the sections asked for and any other
    section that an earlier call finished into ``out`` with the same code and counts.
    """
    out = Path(out)
    executor = resolve_executor(executor, workers)
    unknown = sorted(set(only or ()) - set(SECTIONS))
    if unknown:
        raise UserError(f"--only: unknown section(s) {', '.join(unknown)} (choose from {', '.join(SECTIONS)})")
    overrides = load_overrides(Path(config_path) if config_path is not None else None)
    configs = stage_configs(quick, overrides)
    stages = build_stages(configs, seed)
    sections = list(only) if only else list(DEFAULT_SECTIONS)
    chosen = with_upstream(stages, [s.name for s in stages if s.section in sections])
    counts = ("full" if not quick else "--quick") + (f", with --config {config_path}" if config_path else "")
    began = time.perf_counter()
    code = snapshot()  # once: an edit during the run does not mix two versions in one report
    with output_lock(out):
        records = run_stages(chosen, out, executor=executor, progress=progress, report=report, code=code)
        ran = [name for name, r in records.items() if r.ran]
        # Sections an earlier invocation finished into the same folder, with today's code, are reported too.
        earlier = run_stages(stages, out, cached_only=True, code=code)
        reported = [s for s in SECTIONS if s in sections or (any(t.section == s for t in stages) and all(
            t.name in earlier for t in stages if t.section == s))]
        records = {**earlier, **records}
        # Each stage's wall and CPU seconds and peak memory (when it ran, in this call or an earlier one).
        usage = {n: {"wall_s": round(r.wall_s, 1), "cpu_s": r.cpu_s, "peak_rss_mb": r.peak_rss_mb}
                 for n, r in records.items()}
        wall = time.perf_counter() - began
        write_json_atomic(out / "run.json", {"ran": ran, "cached": [n for n, r in records.items() if not r.ran],
                                             "wall_s": round(wall, 1), "stages": usage})
        shown = with_upstream(stages, [s.name for s in stages if s.section in reported])
        records = {s.name: records[s.name] for s in shown if s.name in records}
        changed = changed_counts({s.name: configs[s.name] for s in shown})
        results = collect(records, shown, reported, counts, changed, wall, ran, argv, code)
        plots = draw_plots(out, records, results["figures"])
        results["plots"] = plots
        write_results(out, results)
        write_report(out, results, shown, records, plots)
    report(f"reproduce: {len(ran)} stage(s) run, {len(records) - len(ran)} cached, {wall:.1f} s; "
           f"report: {out / 'REPORT.md'}")
    return results
