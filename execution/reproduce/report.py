"""What ``tlfd reproduce`` writes at the end: ``results.json``, ``REPORT.md`` and ``plots/*.png``.

Every number comes from a stage's ``stage.json`` (what a command wrote, read back); the published
numbers come from :data:`execution.reproduce.published.PUBLISHED`. A figure whose stage did not run
(``--only`` another section) is listed as not run, never filled in.
"""

from __future__ import annotations

import io
import math
import os
import platform
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from execution.reproduce.published import DRQN, MSS, PUBLISHED, TRLFD, response_id
from execution.reproduce.code import CodeSnapshot, snapshot
from execution.reproduce.limits import limit_text, slowest_lines, stage_limit
from execution.reproduce.stages import Stage, StageRecord, with_upstream
from execution.reproduce.repeats_section import repeats_figures
from execution.reproduce.stress_section import stress_figures, stress_plots, stress_tables
from formats.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic

RESULTS_FORMAT = "tlfd-reproduce-results"
RESULTS_VERSION = 1
SECTION_PAPERS = {"greeting": TRLFD, "drqn": DRQN, "tea": MSS, "speed": "Speed (this stack)",
                  "stress": "Stress (perturbations)", "repeats": "Repeated events (recipes, several prompts)"}
# Figures the papers report that no stage of tlfd reproduce measures yet, though a command exists.
NOT_WIRED = (
    ("greeting", "stress: --observer noisy with TR-LfD's audio confusion matrix (tlfd rollout greeting --confusion)"),
    ("tea", "BC and GTI-like closed loops (tlfd rollout tea with a --policy bc or gti model)"),
)


def machine() -> dict[str, Any]:
    """The machine the run measured: cores, CPU model, GPU (torch's view) or none."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = "none"
    try:
        import torch

        if torch.cuda.is_available():
            gpu = ", ".join(torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count()))
    except ImportError:
        pass
    return {"cores": os.cpu_count(), "cpu": model, "gpu": gpu, "python": platform.python_version(),
            "system": platform.platform()}


def _figure(figure_id: str, section: str, stage: StageRecord, figure: str, ours: float | None, text: str,
            unit: str = "fraction", data: str = "", published: str | None = None) -> dict[str, Any]:
    entry = PUBLISHED.get(published or figure_id)
    row: dict[str, Any] = {"id": figure_id, "section": section, "figure": figure, "ours": ours, "ours_text": text,
                           "unit": unit, "stage": stage.name, "command": stage.command,
                           "data": f"stages/{stage.name}/{data}" if data else f"stages/{stage.name}/stage.json"}
    if entry is not None:
        row.update({"paper": entry["paper"], "paper_figure": entry["figure"], "published": entry["published"],
                    "published_source": entry["source"], "bound": entry.get("bound")})
        # As printed in the paper: 97.48%, 92%, not rounded to one decimal.
        row["published_text"] = ("over " if entry.get("bound") == "over" else "") + \
            f"{100 * entry['published']:.2f}".rstrip("0").rstrip(".") + "%"
        if ours is not None:
            row["difference"] = ours - entry["published"]
            row["difference_text"] = f"{100 * row['difference']:+.1f} points"
    return row


def pct(value: float) -> str:
    return f"{100 * value:.1f}%"


def _fraction(correct: int, total: int) -> str:
    """A proportion with its count and its Wilson 95% interval."""
    from execution.stress import wilson

    if not total:
        return "no cases"
    low, high = wilson(correct, total)
    return f"{100 * correct / total:.1f}% ({correct}/{total}; Wilson 95% {low:.1f}-{high:.1f}%)"


def greeting_figures(records: dict[str, StageRecord]) -> list[dict[str, Any]]:
    figures = []
    evaluate = records.get("greeting_evaluate")
    if evaluate is not None:
        r = evaluate.results
        for modality, values in r["windows_learned"].items():
            figures.append(_figure(f"trlfd.windows.{modality}", "greeting", evaluate,
                                   f"window accuracy, {modality}, held-out participants ({r['windows']} windows)",
                                   values["accuracy"], pct(values["accuracy"]), data="metrics.json",
                                   published="trlfd.windows.fused"))
            for name, value in values["per_class"].items():
                if value is not None:
                    figures.append(_figure(f"trlfd.windows.{modality}.{name}", "greeting", evaluate,
                                           f"window accuracy, {modality}, class {name}", value, pct(value),
                                           data="metrics.json"))
        figures.append(_figure("trlfd.vi_a.session", "greeting", evaluate,
                               "VI-A: session accuracy, held-out participants, learned observations",
                               r["session_accuracy"], _fraction(r["sessions_correct"], r["sessions"]),
                               data="metrics.json"))
        figures.append(_figure("trlfd.vi_a.atomic", "greeting", evaluate, "VI-A: atomic action accuracy",
                               r["atomic_accuracy"], pct(r["atomic_accuracy"]), data="metrics.json"))
        for action, values in sorted(r["atomic"].items()):
            figures.append(_figure(f"trlfd.vi_a.atomic.{action}", "greeting", evaluate, f"VI-A: atomic action {action}",
                                   values["accuracy"], _fraction(values["correct"], values["total"]),
                                   data="metrics.json"))
    for stage_name, column, title in (
            ("greeting_rollout_learned", "trlfd", "TR-LfD (ITBN-RM, learned perception)"),
            ("greeting_rollout_oracle", "oracle", "ITBN-RM, oracle observer"),
            ("greeting_rollout_reactive", "reactive", "no temporal reasoning (reactive, learned perception)")):
        stage = records.get(stage_name)
        if stage is None:
            continue
        if column == "trlfd":
            a = stage.results["aggregated"]
            successes = round(a["pc_success"] * a["n_episodes"] / 100)
            figures.append(_figure("trlfd.vi_b.closed_loop", "greeting", stage,
                                   f"VI-B: closed loop, {a['n_episodes']} unseen participants, learned observer",
                                   successes / a["n_episodes"], _fraction(successes, a["n_episodes"]),
                                   data="eval_info.json"))
        figures += table_i_column(stage, "greeting", column, title)
    return figures


def table_i_column(stage: StageRecord, section: str, column: str, title: str) -> list[dict[str, Any]]:
    """One column of TR-LfD's Table I from a greeting rollout's ``eval_info.json``: the total and each
    response combination that had episodes."""
    a = stage.results["aggregated"]
    successes = round(a["pc_success"] * a["n_episodes"] / 100)
    figures = [_figure(f"trlfd.table_i.{column}.all", section, stage, f"Table I: {title}, total",
                       successes / a["n_episodes"], _fraction(successes, a["n_episodes"]), data="eval_info.json")]
    return figures + table_i_rows(stage, section, f"trlfd.table_i.{column}", f"Table I: {title}")


def table_i_rows(stage: StageRecord, section: str, prefix: str, title: str,
                 published: str | None = None) -> list[dict[str, Any]]:
    """A figure ``PREFIX.RESPONSE`` for each response combination of a greeting rollout's Table I that
    had episodes; ``published``: the prefix of the published rows to set beside them (default: the
    figure's own id)."""
    figures = []
    for row in stage.results["table_i"]:
        name = response_id(row["gaze"], row["gesture"], row["speech"])
        if row["episodes"]:
            figures.append(_figure(f"{prefix}.{name}", section, stage, f"{title}, response {name}", row["accuracy"],
                                   _fraction(row["successes"], row["episodes"]), data="eval_info.json",
                                   published=f"{published}.{name}" if published else None))
    return figures


def _repeats_table_i(stage: StageRecord, prefix: str, title: str) -> list[dict[str, Any]]:
    """A greeting rollout's Table I rows beside TR-LfD's (whose protocol had one prompt)."""
    return table_i_rows(stage, "repeats", f"{prefix}.table_i", f"Table I row: {title}", published="trlfd.table_i.trlfd")


def drqn_figures(records: dict[str, StageRecord]) -> list[dict[str, Any]]:
    figures = []
    if "drqn_rollout" in records:  # on the participants of the greeting rollouts
        figures += table_i_column(records["drqn_rollout"], "drqn", "drlfd", "DR-LfD (the DRQN, its own streams)")
    stage = records.get("drqn_loo")
    if stage is None or stage.results["mean_accuracy"] is None:
        return figures
    r = stage.results
    scored = [f for f in r["folds"] if f["accuracy"] is not None]
    figures += [
        _figure("drqn.loo.mean", "drqn", stage, f"leave-one-participant-out, mean over {len(scored)} folds",
                r["mean_accuracy"], f"{pct(r['mean_accuracy'])} ± {pct(r['std_accuracy'])}", data="metrics.json"),
        _figure("drqn.loo.random", "drqn", stage, "random policy on the same decision points",
                r["random_mean_accuracy"], pct(r["random_mean_accuracy"]), data="metrics.json"),
        _figure("drqn.loo.best", "drqn", stage, f"best fold ({r['best_fold']['participant']})",
                r["best_fold"]["accuracy"], pct(r["best_fold"]["accuracy"]), data="metrics.json"),
        _figure("drqn.loo.worst", "drqn", stage, f"worst fold ({r['worst_fold']['participant']})",
                r["worst_fold"]["accuracy"], pct(r["worst_fold"]["accuracy"]), data="metrics.json"),
    ]
    for fold in scored:
        figures.append(_figure(f"drqn.loo.fold.{fold['participant']}", "drqn", stage,
                               f"fold {fold['participant']} ({fold['decision_points']} decision points)",
                               fold["accuracy"], _fraction(fold["correct"], fold["decision_points"]),
                               data="metrics.json"))
    return figures


def _experiment_figures(experiments: StageRecord, prefix: str, order: str) -> list[dict[str, Any]]:
    """Fig. 4a, 4b, 5 and Table I of one experiments stage. The canonical-order stage's ids are the
    paper's (its demonstrations all follow one order); the varied-order stage's (``mss.varied.*``)
    have no published counterpart."""
    figures = []
    r = experiments.results
    n = r["training_demonstrations"]
    for kind, row in r["fig4a"].items():
        for count, value in row.items():
            figures.append(_figure(f"{prefix}.fig4a.{kind}.{count}", "tea", experiments,
                                   f"Fig. 4a ({order} order): {kind}, top {count} features, {n} demonstrations",
                                   value, pct(value), data="experiments.json"))
    for name in ("fig4b", "fig5"):
        for kind, row in r[name].items():
            for count, value in row.items():
                label = "Fig. 4b" if name == "fig4b" else "Fig. 5"
                published = f"{prefix}.{name}.{kind}.{count}"
                if name == "fig5" and kind == "bc" and int(count) == n:
                    published = f"{prefix}.fig5.bc.all"
                figures.append(_figure(f"{prefix}.{name}.{kind}.{count}", "tea", experiments,
                                       f"{label} ({order} order): {kind}, top {r['top']}, {count} demonstrations",
                                       value, pct(value), data="experiments.json", published=published))
    for loss, value in r["table1_frame_loss"].items():
        figures.append(_figure(f"{prefix}.table_i.{loss}", "tea", experiments,
                               f"Table I ({order} order): {loss} of each held-out segment's frames lost", value,
                               pct(value), data="experiments.json"))
    return figures


def tea_figures(records: dict[str, StageRecord]) -> list[dict[str, Any]]:
    from sim.tasks.tea.task import CANONICAL_ORDER

    figures = []
    for stage_name, prefix, order in (("tea_canonical_experiments", "mss", "canonical"),
                                      ("tea_experiments", "mss.varied", "varied")):
        if stage_name in records:
            figures += _experiment_figures(records[stage_name], prefix, order)
    gti = records.get("tea_gti")
    if gti is not None:
        r = gti.results
        for name in ("maxent", "bc", "gti"):
            if name in r["accuracy"]:
                figures.append(_figure(f"mss.gti.{name}", "tea", gti,
                                       f"next sub-task (canonical order), {name}, {r['decisions']} held-out decisions",
                                       r["accuracy"][name], pct(r["accuracy"][name]), data="stage.json"))
    canonical = " ".join(CANONICAL_ORDER)
    for stage_name, title in (
            ("tea_canonical_rollout", "closed loop, canonical-order demonstrations, learned perception"),
            ("tea_rollout", "closed loop, max-entropy policy, varied-order demonstrations, learned perception"),
            ("tea_rollout_frame_drop", "the same with frame drops"),
            ("tea_rollout_grasp_slip", "the same with grasps that slip (recovery)")):
        stage = records.get(stage_name)
        if stage is None:
            continue
        a = stage.results["aggregated"]
        successes = round(a["pc_success"] * a["n_episodes"] / 100)
        lost = stage.results["frames_lost"], stage.results["frames_filmed"]
        text = _fraction(successes, a["n_episodes"])
        orders = stage.results["orders"]
        performed = sum(o["successes"] for o in orders.values())
        in_canonical = sum(o["successes"] for order, o in orders.items() if order == canonical)
        text += (f"; {len([o for o in orders.values() if o['successes']])} order(s) among the successes, "
                 f"{in_canonical} of {performed} the canonical one" if performed else "")
        if stage.results["frame_drop"]:
            text += f"; {lost[0]} of {lost[1]} frames lost" if lost[1] else ""
            title = f"{title} (--frame-drop {stage.results['frame_drop']:g})"
        if stage.results.get("grasp_slip"):
            recovery = stage.results["recovery"]
            text += (f"; {recovery['episodes_with_failed_skill']} episode(s) with a failed skill, "
                     f"{recovery['recovered']} of them recovered")
            title = f"{title} (--grasp-slip {stage.results['grasp_slip']:g})"
        figures.append(_figure(f"mss.{stage_name}", "tea", stage, title, successes / a["n_episodes"], text,
                               data="eval_info.json"))
    return figures


def speed_figures(records: dict[str, StageRecord]) -> list[dict[str, Any]]:
    figures = []
    generation = records.get("speed_generation")
    if generation is not None:
        for task, r in generation.results.items():
            figures.append(_figure(f"speed.generation.{task}", "speed", generation,
                                   f"{task} generation at {r['width']}x{r['height']}, frames/s (one worker)",
                                   r["frames_per_s"], f"{r['frames_per_s']:.1f} frames/s "
                                   f"({r['episodes_per_min']:.2f} episodes/min)", unit="frames/s") |
                           {"raw_limit": r["raw_frames_per_s"], "ratio": r["ratio"],
                            "raw_text": f"{r['raw_frames_per_s']:.1f} frames/s raw physics+render"})
    latency = records.get("speed_latency")
    if latency is not None:
        r = latency.results
        for backend in ("fast", "pgmpy"):
            figures.append(_figure(f"speed.latency.{backend}", "speed", latency,
                                   f"ITBN decision latency, {backend}, median of {r[backend]['decisions']} decisions",
                                   r[backend]["median_ms"], f"{r[backend]['median_ms']:.3f} ms "
                                   f"(p99 {r[backend]['p99_ms']:.3f} ms)", unit="ms") |
                           {"raw_limit": r["window_period_ms"],
                            "ratio": r[backend]["median_ms"] / r["window_period_ms"],
                            "raw_text": f"{r['window_period_ms']:.0f} ms between windows"})
    loop = records.get("speed_loop")
    if loop is not None:
        for task, r in loop.results.items():
            look = f"{r['width']}x{r['height']}, rendering" if r["render"] else "no rendering"
            figures.append(_figure(f"speed.loop.{task}", "speed", loop,
                                   f"{task} closed loop ({look}, oracle, {r['episodes']} episode(s)), real-time factor",
                                   r["realtime_factor"], f"{r['realtime_factor']:.2f} simulated s per wall s",
                                   unit="x") |
                           {"raw_limit": r["raw_realtime_factor"], "ratio": r["ratio"],
                            "raw_text": f"{r['raw_realtime_factor']:.2f} raw physics"
                                        + ("+render" if r["render"] else "")})
    perception = records.get("speed_perception")
    if perception is not None:
        r = perception.results
        if "window_latency_ms" in r:
            figures.append(_figure("speed.latency.perception", "speed", perception,
                                   f"greeting perception, one window on one thread, median of {r['windows']}",
                                   r["window_latency_ms"], f"{r['window_latency_ms']:.1f} ms", unit="ms") |
                           {"raw_limit": r["window_period_ms"], "ratio": r["window_latency_ms"] / r["window_period_ms"],
                            "raw_text": f"{r['window_period_ms']:.0f} ms between windows"})
        if "learned_realtime_factor" in r:
            for observer in ("learned", "oracle"):
                value = r[f"{observer}_realtime_factor"]
                figures.append(_figure(f"speed.loop.greeting_{observer}", "speed", perception,
                                       f"greeting closed loop, {observer} observer ({r['width']}x{r['height']}, "
                                       f"{r['episodes']} episode(s)), real-time factor", value,
                                       f"{value:.2f} simulated s per wall s", unit="x") |
                               {"raw_limit": r["raw_realtime_factor"], "ratio": value / r["raw_realtime_factor"],
                                "raw_text": f"{r['raw_realtime_factor']:.2f} raw physics+render"})
    decisions = records.get("speed_tea_decisions")
    if decisions is not None:
        r = decisions.results
        if r["decisions"]:
            figures.append(_figure("speed.latency.tea_decision", "speed", decisions,
                                   f"tea decision (backbone on the clip, state, policy), mean of {r['decisions']}",
                                   r["latency_mean_ms"], f"{r['latency_mean_ms']:.0f} ms (p95 "
                                   f"{r['latency_p95_ms']:.0f} ms)", unit="ms") |
                           {"raw_limit": r["decision_period_ms"],
                            "ratio": r["latency_mean_ms"] / r["decision_period_ms"],
                            "raw_text": "1000 ms between decisions at most"})
        for policy in ("learned", "oracle"):
            value = r[f"{policy}_realtime_factor"]
            who = "the seeing policy" if policy == "learned" else "ITBN-RM on the oracle"
            figures.append(_figure(f"speed.loop.tea_{policy}", "speed", decisions,
                                   f"tea closed loop, {who} ({r['size']}x{r['size']}, {r['episodes']} episode(s)), "
                                   "real-time factor", value,
                                   f"{value:.2f} simulated s per wall s", unit="x") |
                           {"raw_limit": r["raw_realtime_factor"], "ratio": value / r["raw_realtime_factor"],
                            "raw_text": f"{r['raw_realtime_factor']:.2f} raw physics+render"})
    return figures


FIGURES_BY_SECTION: dict[str, Callable[[dict[str, StageRecord]], list[dict[str, Any]]]] = {
    "greeting": greeting_figures, "drqn": drqn_figures, "tea": tea_figures, "speed": speed_figures,
    "stress": lambda records: stress_figures(records, _figure),
    "repeats": lambda records: repeats_figures(records, _figure, _fraction, _repeats_table_i)}


def collect(records: dict[str, StageRecord], stages: Sequence[Stage], sections: Sequence[str], counts: str,
            changed: dict[str, Any], wall_s: float, ran: Sequence[str], argv: Sequence[str],
            code: CodeSnapshot | None = None) -> dict[str, Any]:
    """``results.json``: every figure that the finished stages of ``sections`` give (``stages``: those
    sections' stages and their upstream ones), the stages (each with the code files it runs and their
    hash), the machine and the run."""
    code = code or snapshot()
    runs = {s.name: s.run for s in stages}
    stage_files = {name: code.stage_files(runs[name]) for name in records if name in runs}
    figures = [f for name, section in FIGURES_BY_SECTION.items() if name in sections for f in section(records)]
    for f in figures:
        for key in ("ours", "difference", "raw_limit", "ratio"):
            if key in f and f[key] is not None and not math.isfinite(f[key]):
                raise ValueError(f"figure {f['id']}: {key} is not a finite number ({f[key]})")
    return {
        "format": RESULTS_FORMAT, "version": RESULTS_VERSION, "command": "tlfd reproduce " + " ".join(argv),
        "code_version": code.version,
        "counts": counts, "changed_counts": changed, "machine": machine(), "wall_s": wall_s,
        "stages_run": list(ran),
        "stages": {name: {"section": r.section, "key": r.key, "wall_s": r.wall_s, "cpu_s": r.cpu_s,
                          "peak_rss_mb": r.peak_rss_mb, "command": r.command,
                          "config": r.config, "seed": r.seed,
                          "code": code.stage_version(runs[name]) if name in runs else None,
                          "code_files": stage_files.get(name, [])} for name, r in records.items()},
        "code_files": {path: code.files[path] for files in stage_files.values() for path in files},
        "sections": {name: {"paper": SECTION_PAPERS[name],
                            "complete": all(s.name in records for s in with_upstream(stages, [
                                t.name for t in stages if t.section == name]))}
                     for name in SECTION_PAPERS if name in sections},
        "figures": figures,
        "not_wired": [{"section": section, "figure": text} for section, text in NOT_WIRED if section in sections],
    }


# ---------------------------------------------------------------------------------------------
# REPORT.md


def _table(figures: list[dict[str, Any]]) -> list[str]:
    published = [f for f in figures if "published" in f]
    measured = [f for f in figures if "published" not in f and "raw_limit" not in f]
    limited = [f for f in figures if "raw_limit" in f]
    lines = []
    if published:
        lines += ["| figure | published | ours | difference | stage |", "|---|---|---|---|---|"]
        for f in published:
            lines.append(f"| {f['figure']} | {f['published_text']} ({f['published_source']}) | "
                         f"{f['ours_text']} | {f['difference_text']} | {f['stage']} |")
        lines.append("")
    if measured:
        lines += ["Measured here, with no published counterpart:", "", "| figure | ours | stage |", "|---|---|---|"]
        lines += [f"| {f['figure']} | {f['ours_text']} | {f['stage']} |" for f in measured]
        lines.append("")
    if limited:
        lines += ["| figure | ours | raw limit, same run | ratio | stage |", "|---|---|---|---|---|"]
        lines += [f"| {f['figure']} | {f['ours_text']} | {f['raw_text']} | {f['ratio']:.3g} | {f['stage']} |"
                  for f in limited]
        lines.append("")
    return lines


def write_report(out: Path, results: dict[str, Any], stages: Sequence[Stage], records: dict[str, StageRecord],
                 plots: list[str]) -> Path:
    """``OUT/REPORT.md``: one section per paper, each figure with the published number, ours and the
    difference, the stages' commands and data, the machine and the wall time."""
    m = results["machine"]
    lines = ["# tlfd reproduce", "",
             f"Command: `{results['command']}`. Counts: {results['counts']}.", "",
             f"Machine: {m['cores']} cores, {m['cpu']}, GPU: {m['gpu']}; Python {m['python']}.", "",
             f"Wall time of this invocation: {results['wall_s']:.1f} s; stages run: "
             f"{', '.join(results['stages_run']) or 'none (every stage was cached)'}; sum of the stages' own "
             f"wall times when they ran: {sum(r.wall_s for r in records.values()):.1f} s.", ""]
    if results["changed_counts"]:
        lines += ["Counts that differ from the full run (stage: field full -> here):", ""]
        for name, fields in results["changed_counts"].items():
            lines.append(f"- {name}: " + "; ".join(f"{k} {v[0]!r} -> {v[1]!r}" for k, v in fields.items()))
        lines.append("")
    figures = results["figures"]
    by_stage = {s.name: s for s in stages}
    limits = {name: stage_limit(record, records) for name, record in records.items()}  # each read once
    for section, paper in SECTION_PAPERS.items():
        if section not in results["sections"]:
            continue
        lines += [f"## {paper}", ""]
        own = [f for f in figures if f["section"] == section]
        needed = with_upstream(stages, [s.name for s in stages if s.section == section])
        missing = [s.name for s in needed if s.name not in records]
        if own:
            lines += _table(own)
        if section == "stress":
            lines += stress_tables(records)
        if missing:
            lines += [f"Not run in this output folder: {', '.join(missing)} (`tlfd reproduce --only {section}`).", ""]
        if section == "greeting":
            lines += ["Table I's DR-LfD column, the DRQN on the same participants, is in the DRQN section"
                      + ("." if "drqn_rollout" in records else
                         " (not run in this output folder: `tlfd reproduce --only greeting drqn`)."), ""]
        used = [s.name for s in needed if s.name in records]
        lines += ["Stages, their commands (paths relative to the output folder; each stage's full config, nested "
                  "hyper-parameters included, is in its `stage.json`) and data:", ""]
        for name in used:
            record = records[name]
            lines.append(f"- `{name}` ({_usage_text(record)}{limit_text(limits[name])}): "
                         f"`{by_stage[name].command}`; data `stages/{name}/`")
        wired = [item["figure"] for item in results["not_wired"] if item["section"] == section]
        if wired:
            lines += ["", "Not wired into `tlfd reproduce` yet (a command exists): " + "; ".join(wired) + "."]
        lines.append("")
    if records:
        lines += ["## Where the time goes", "",
                  "The five slowest stages of this folder (each stage's limit, where it has one, is beside it in "
                  "its section's stage list: `execution/reproduce/limits.py` says what each limit is):", ""]
        lines += slowest_lines(records, limits) + [""]
    if plots:
        lines += ["## Plots", ""] + [f"![{p}](plots/{p})" for p in plots] + [""]
    return write_text_atomic(out / "REPORT.md", "\n".join(lines))


def _usage_text(record: StageRecord) -> str:
    """A stage's wall time, and where its stage.json keeps them, its CPU time (the share of the
    machine's cores it kept busy) and the peak memory of its process tree."""
    text = f"{record.wall_s:.1f} s"
    if record.cpu_s is not None and record.wall_s > 0:
        cores = os.cpu_count() or 1
        text += f", CPU {record.cpu_s:.0f} s ({record.cpu_s / (record.wall_s * cores):.0%} of {cores} cores)"
    if record.peak_rss_mb is not None:
        text += f", peak memory {record.peak_rss_mb / 1024:.1f} GB"
    return text


# ---------------------------------------------------------------------------------------------
# plots


def draw_plots(out: Path, records: dict[str, StageRecord], figures: list[dict[str, Any]]) -> list[str]:
    """``OUT/plots/*.png`` for the figures whose data this output folder holds; returns their names."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    folder = out / "plots"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    drawn: list[str] = []
    if "greeting_evaluate" in records:
        drawn.append(_confusion_plot(plt, folder, records["greeting_evaluate"].results["windows_learned"]))
    table = [f for f in figures if f["id"].startswith("trlfd.table_i.") and not f["id"].endswith(".all")]
    if table:
        drawn.append(_table_i_plot(plt, folder, table))
    if "drqn_loo" in records and records["drqn_loo"].results["mean_accuracy"] is not None:
        from learning.policies.drqn.loo import plot_folds

        plot_folds(records["drqn_loo"].results, folder / "drqn_folds.png")
        drawn.append("drqn_folds.png")
    for stage_name, prefix in (("tea_canonical_experiments", "mss"), ("tea_experiments", "mss_varied")):
        if stage_name not in records:
            continue
        from learning.policies.feature_experiments import draw_experiments

        with tempfile.TemporaryDirectory() as tmp:
            for name in draw_experiments(Path(tmp), records[stage_name].results):
                shutil.move(Path(tmp) / name, folder / f"{prefix}_{name}")
                drawn.append(f"{prefix}_{name}")
    drawn += stress_plots(plt, folder, records, _save)
    return drawn


def _save(plt, figure, path: Path) -> str:
    buffer = io.BytesIO()
    figure.tight_layout()
    figure.savefig(buffer, format="png", dpi=120)
    plt.close(figure)
    write_bytes_atomic(path, buffer.getvalue())
    return path.name


def _confusion_plot(plt, folder: Path, windows: dict[str, Any]) -> str:
    """TR-LfD Fig. 8: P(observed | true) of each classifier on the held-out participants' windows."""
    figure, axes = plt.subplots(1, len(windows), figsize=(4 * len(windows), 3.6))
    for axis, (name, values) in zip(list(axes), windows.items()):
        classes = list(values["confusion"])
        matrix = [[values["confusion"][t][p] for p in classes] for t in classes]
        axis.imshow(matrix, vmin=0, vmax=1, cmap="Blues")
        for i, row in enumerate(matrix):
            for j, p in enumerate(row):
                axis.text(j, i, f"{100 * p:.0f}", ha="center", va="center", color="white" if p > 0.5 else "black")
        axis.set_xticks(range(len(classes)), classes)
        axis.set_yticks(range(len(classes)), classes)
        axis.set_xlabel("observed")
        axis.set_ylabel("true")
        axis.set_title(f"{name}: {100 * values['accuracy']:.1f}%")
    return _save(plt, figure, folder / "trlfd_confusion.png")


def _table_i_plot(plt, folder: Path, table: list[dict[str, Any]]) -> str:
    """TR-LfD Table I as bars: each column's accuracy per response combination, the paper's beside ours."""
    import numpy as np

    rows = list(dict.fromkeys(f["id"].rsplit(".", 1)[1] for f in table))
    series: dict[str, dict[str, float]] = {}
    for f in table:
        column, row = f["id"].split(".")[2], f["id"].rsplit(".", 1)[1]
        series.setdefault(f"{column} (ours)", {})[row] = f["ours"]
        if "published" in f:
            series.setdefault(f"{column} (paper)", {})[row] = f["published"]
    x = np.arange(len(rows))
    width = 0.8 / len(series)
    figure, axis = plt.subplots(figsize=(max(6.0, 1.1 * len(rows) + 2), 4))
    for k, (name, values) in enumerate(sorted(series.items())):
        heights = [100 * values[r] if r in values else float("nan") for r in rows]
        bars = axis.bar(x + k * width - 0.4 + width / 2, heights, width, label=name)
        axis.bar_label(bars, labels=["" if math.isnan(h) else f"{h:.0f}" for h in heights], fontsize=6)
    axis.set_xticks(x, rows, rotation=30, ha="right")
    axis.set_ylim(0, 110)
    axis.set_ylabel("successful interventions (%)")
    axis.set_title("TR-LfD Table I by response (no bar: no episode)")
    axis.legend(fontsize=7)
    return _save(plt, figure, folder / "trlfd_table_i.png")


def write_results(out: Path, results: dict[str, Any]) -> Path:
    return write_json_atomic(out / "results.json", results)
