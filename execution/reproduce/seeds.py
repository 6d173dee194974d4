"""The tea seeing policy over several data seeds and numbers of demonstrations (issue 39).

``python -m execution.reproduce.seeds --out DIR --data-seeds S1 S2 S3 --demonstrations 24 12
--rollouts 30 --policies maxent bc --workers 2`` measures closed-loop ``pc_success`` of the tea
feature policies, trained on the first N demonstrations of each data seed, on rollout placements of
a seed of their own (the data seed plus one, unless ``--rollout-seeds`` names them). Each cell is
ordinary ``tlfd`` work, run as its own process, so each is the command a user would type:

    DIR/data/<S>/                     tlfd generate tea --order varied --episodes max(N) --seed S
                                      --width 112 --height 112 (the reproduce tea section's data)
    DIR/data/<S>-<N>/                 its first N episodes (below)
    DIR/segments/<S>-<N>-<labels>/    tlfd segment tea --data DIR/data/<S>-<N> --method ... --score
                                      (``--labels`` other than ``exact``: issue 35's segments)
    DIR/models/<cell>/                tlfd train tea --features [--policy bc] --data DIR/data/<S>-<N>
                                      [--segments DIR/segments/...]
    DIR/rollouts/<cell>/              tlfd rollout tea --model ... --observer learned --episodes R
                                      --seed <rollout seed>
    DIR/seeds.json                    every cell's counts, Wilson 95% intervals, and its failures
    DIR/SEEDS.md                      the table: one row per policy x N, one column per seed, then
                                      the mean and range over seeds and the pooled count

**The first N episodes.** Episode ``i`` of a dataset draws every random number from
``SeedSequence(seed).spawn(n)[i]``, which does not depend on ``n``, and the demonstrators are drawn
from the seed alone (:mod:`sim.generation`). ``tlfd generate --episodes N --seed S`` therefore
writes exactly the first N episodes of ``--episodes 48 --seed S``. The folder ``<S>-<N>`` holds
those episodes as hard links (a copy where the file system has none) under a ``dataset.json`` whose
``episodes`` and ``failed_episodes`` say N, which is what that command writes; the smaller sets
cost no simulation. ``tlfd validate`` checks each before it is trained on.

**Labels.** ``--labels exact`` (the default) trains on the simulator's exact start and end of every
sub-task. ``few-shot-K`` and ``label-free`` train on what ``tlfd segment`` found instead (issue 35:
``--method few-shot --labelled K``, or ``--method label-free``), on the same demonstrations, and
roll out on the same placements, so each cell is paired with its exact-label twin; the segments'
own scores (F1@50, MoF) come with it. A cell is named ``<S>-<N>-<policy>`` with exact labels and
``<S>-<N>-<policy>-<labels>`` otherwise.

**Failures.** For each failed rollout the table says which sub-task was left undone and why:
``skipped`` (the policy never chose it and ended the task: it chose a terminal sub-task, as the
model's ``terminal`` list names them, with this one undone), ``not reached`` (never chosen, and the
episode's time limit came before the policy ended the task: it was busy elsewhere, for instance
choosing one sub-task again and again), ``failed`` (its skill failed and it was not done again), or
``no effect`` (the skill ran to its end and the effect was not reached). Issue 39's goal is no
``skipped``: no sub-task judged done that was not.

A rerun into the same ``DIR`` resumes: each finished cell is kept (generation and rollouts resume
episode by episode, a model is kept once its ``model.json`` is written) and only what is missing
runs. Nothing here is tuned: the seeds are chosen before any of them is looked at, and the table
reports every cell.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from execution.stress import wilson
from formats.atomic import write_json_atomic
from formats.errors import UserError
from formats.jsonfile import read_json_object

POLICIES = ("maxent", "bc")
LABELS = ("exact", "few-shot-1", "few-shot-3", "label-free")
SIZE = 112  # the reproduce tea section's camera size (its tea_data stage)


def tlfd(*argv: str) -> None:
    """Run one ``tlfd`` command as its own process; a failure stops the sweep with its exit code."""
    command = [sys.executable, "-m", "execution.cli", *argv]
    print("$ tlfd " + " ".join(argv), flush=True)
    done = subprocess.run(command, check=False)
    if done.returncode != 0:
        raise UserError(f"`tlfd {' '.join(argv)}` exited with {done.returncode}")


def first_episodes(source: Path, target: Path, count: int) -> Path:
    """Write ``target``: the first ``count`` episodes of the dataset at ``source`` (see the module
    docstring), as hard links; atomically (a temporary folder renamed into place)."""
    if (target / "dataset.json").is_file():
        return target
    header = read_json_object(source / "dataset.json", UserError)
    if int(header["episodes"]) < count:
        raise UserError(f"{source}: holds {header['episodes']} episodes, fewer than {count}")
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "episodes").mkdir(parents=True)
    for index in range(count):
        name = f"{index:06d}"
        shutil.copytree(source / "episodes" / name, tmp / "episodes" / name, copy_function=_link)
    header["episodes"] = count
    failed = [i for i in header.get("failed_episodes", []) if i < count]
    header.pop("failed_episodes", None)
    if failed:
        header["failed_episodes"] = failed
    write_json_atomic(tmp / "dataset.json", header)
    os.replace(tmp, target)
    return target


def _link(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def cell_name(seed: int, demonstrations: int, policy: str, labels: str = "exact") -> str:
    return f"{seed}-{demonstrations}-{policy}" + ("" if labels == "exact" else f"-{labels}")


def segments_dir(out: Path, seed: int, demonstrations: int, labels: str) -> Path:
    """Where ``tlfd segment`` writes a subset's segments (none is written for ``exact``)."""
    return out / "segments" / f"{seed}-{demonstrations}-{labels}"


def segment_options(labels: str) -> list[str]:
    """``tlfd segment``'s options for a ``--labels`` value other than ``exact``."""
    if labels == "label-free":
        return ["--method", "label-free"]
    if labels.startswith("few-shot-") and labels.removeprefix("few-shot-").isdigit():
        return ["--method", "few-shot", "--labelled", labels.removeprefix("few-shot-")]
    raise UserError(f"--labels: expected one of {', '.join(LABELS)}, got {labels!r}")


def run_sweep(out: Path, data_seeds: Sequence[int], demonstrations: Sequence[int], rollouts: int,
              policies: Sequence[str], workers: int, rollout_seeds: Sequence[int] | None = None,
              labels: Sequence[str] = ("exact",)) -> dict[str, Any]:
    """Run every missing cell into ``out`` (seed by seed, the largest N first, labels and policies
    in order) and write ``seeds.json`` and ``SEEDS.md``; returns the summary."""
    for label in labels:
        if label != "exact":
            segment_options(label)
    rollout_seeds = list(rollout_seeds) if rollout_seeds else [s + 1 for s in data_seeds]
    if len(rollout_seeds) != len(data_seeds):
        raise UserError("--rollout-seeds must name one seed per data seed")
    largest = max(demonstrations)
    timings: dict[str, float] = {}
    for seed, rollout_seed in zip(data_seeds, rollout_seeds):
        data = out / "data" / str(seed)
        began = time.perf_counter()
        tlfd("generate", "tea", "--order", "varied", "--episodes", str(largest), "--seed", str(seed),
             "--width", str(SIZE), "--height", str(SIZE), "--workers", str(workers), "--out", str(data))
        timings[f"generate {seed}"] = time.perf_counter() - began
        for n in sorted(demonstrations, reverse=True):
            subset = data
            if n != largest:
                subset = out / "data" / f"{seed}-{n}"
                if not (subset / "dataset.json").is_file():  # checked once, when it is written
                    first_episodes(data, subset, n)
                    tlfd("validate", str(subset))
            for label, policy in [(label, policy) for label in labels for policy in policies]:
                name = cell_name(seed, n, policy, label)
                model = out / "models" / name
                source = []
                if label != "exact":
                    segments = segments_dir(out, seed, n, label)
                    if not (segments / "scores.json").is_file():
                        tlfd("segment", "tea", "--data", str(subset), "--out", str(segments), *segment_options(label),
                             "--score")
                    source = ["--segments", str(segments)]
                if not (model / "model.json").is_file():
                    began = time.perf_counter()
                    tlfd("train", "tea", "--features", "--policy", policy, "--data", str(subset), *source,
                         "--out", str(model))
                    timings[f"train {name}"] = time.perf_counter() - began
                if not _rolled_out(out / "rollouts" / name, rollouts, rollout_seed):
                    began = time.perf_counter()
                    tlfd("rollout", "tea", "--model", str(model), "--observer", "learned", "--episodes", str(rollouts),
                         "--seed", str(rollout_seed), "--workers", str(workers), "--out", str(out / "rollouts" / name))
                    timings[f"rollout {name}"] = time.perf_counter() - began
                summary = summarise(out, data_seeds, rollout_seeds, demonstrations, policies, labels)
                _merge_timings(out, timings)
                write_summary(out, summary)
    return summarise(out, data_seeds, rollout_seeds, demonstrations, policies, labels)


def _rolled_out(folder: Path, episodes: int, seed: int) -> bool:
    """Whether ``folder`` holds the finished rollouts of a cell (``tlfd rollout`` resumes an
    interrupted run, but runs a finished one again)."""
    path = folder / "eval_info.json"
    if not path.is_file():
        return False
    info = read_json_object(path, UserError)
    return info.get("episodes") == episodes and info.get("seed") == seed


def _merge_timings(out: Path, timings: dict[str, float]) -> None:
    """Add this invocation's step times to ``timings.json``; a step already there keeps its time (a
    rerun's ``tlfd generate`` into a finished dataset returns at once, and that is not its cost)."""
    path = out / "timings.json"
    known = json.loads(path.read_text()) if path.is_file() else {}
    known.update({k: round(v, 1) for k, v in timings.items() if k not in known})
    write_json_atomic(path, known)


def undone(episode: dict[str, Any], terminal: Sequence[str]) -> list[dict[str, str]]:
    """Each sub-task a failed rollout left undone, and why (see the module docstring); ``terminal``
    names the sub-tasks that end the task (the model's ``terminal`` list)."""
    state = episode.get("task_state") or {}
    failed_skills = {name for name, _ in episode.get("failed_skills", [])}
    chosen = set(episode.get("actions", []))
    ended = bool(chosen & set(terminal))
    reasons = []
    for subtask, reached in state.items():
        if reached:
            continue
        if subtask not in chosen:
            why = "skipped" if ended else "not reached"
        else:
            why = "failed" if subtask in failed_skills else "no effect"
        reasons.append({"subtask": subtask, "why": why})
    return reasons


def summarise(out: Path, data_seeds: Sequence[int], rollout_seeds: Sequence[int], demonstrations: Sequence[int],
              policies: Sequence[str], labels: Sequence[str] = ("exact",)) -> dict[str, Any]:
    """Every finished cell's counts and failures, and per labels x policy x N the mean, range and
    pooled count."""
    cells = []
    combos = [(label, policy, n) for label in labels for policy in policies for n in sorted(demonstrations)]
    for seed, rollout_seed in zip(data_seeds, rollout_seeds):
        for label, policy, n in combos:
            name = cell_name(seed, n, policy, label)
            path = out / "rollouts" / name / "eval_info.json"
            if not path.is_file():
                continue
            episodes = read_json_object(path, UserError)["per_episode"]
            successes = sum(1 for e in episodes if e["success"])
            model = read_json_object(out / "models" / name / "model.json", UserError)
            training, terminal = model.get("training", {}), model.get("terminal", [])
            cells.append({
                "data_seed": seed, "rollout_seed": rollout_seed, "demonstrations": n, "policy": policy,
                "labels": label, "segment_scores": _segment_scores(segments_dir(out, seed, n, label)),
                "successes": successes, "episodes": len(episodes),
                "pc_success": 100.0 * successes / len(episodes), "wilson95": wilson(successes, len(episodes)),
                "trained_on": _trained_on(training),
                "failed_skills": sum(len(e.get("failed_skills", [])) for e in episodes),
                "failures": [{"episode": e["episode_ix"], "actions": e["actions"], "undone": undone(e, terminal)}
                             for e in episodes if not e["success"]],
            })
    rows = []
    for label, policy, n in combos:
        mine = [c for c in cells if (c["labels"], c["policy"], c["demonstrations"]) == (label, policy, n)]
        if not mine:
            continue
        rates = [c["pc_success"] for c in mine]
        s, t = sum(c["successes"] for c in mine), sum(c["episodes"] for c in mine)
        rows.append({"policy": policy, "labels": label, "demonstrations": n, "seeds": len(mine),
                     "mean": sum(rates) / len(rates), "min": min(rates), "max": max(rates),
                     "pooled": [s, t], "pooled_wilson95": wilson(s, t),
                     **{key: sum(1 for c in mine for f in c["failures"] for u in f["undone"] if u["why"] == why)
                        for key, why in (("skipped", "skipped"), ("not_reached", "not reached"))}})
    return {"format": "tlfd-tea-seeds", "version": 1, "task": "tea", "data_seeds": list(data_seeds),
            "rollout_seeds": list(rollout_seeds), "demonstrations": sorted(demonstrations),
            "policies": list(policies), "labels": list(labels), "cells": cells, "rows": rows}


def _segment_scores(folder: Path) -> dict[str, Any] | None:
    """F1@50 and MoF of a segments folder's ``scores.json`` (None with exact labels)."""
    path = folder / "scores.json"
    if not path.is_file():
        return None
    named = read_json_object(path, UserError).get("named") or {}
    return {"f1@50": named.get("f1@50"), "mof": named.get("mof"), "edit": named.get("edit"),
            "episodes": named.get("episodes")}


def _trained_on(training: dict[str, Any]) -> Any:
    """How many demonstrations the policy was fitted on (the training split), as the model says."""
    split = (training.get("features") or {}).get("split") or training.get("split") or {}
    episodes = split.get("train_episodes")
    return len(episodes) if isinstance(episodes, list) else None


def write_summary(out: Path, summary: dict[str, Any]) -> None:
    write_json_atomic(out / "seeds.json", summary)
    tmp = out / f".SEEDS.md.tmp-{os.getpid()}"
    tmp.write_text(table(summary))
    os.replace(tmp, out / "SEEDS.md")


def table(summary: dict[str, Any]) -> str:
    """The Markdown table of a summary: per labels x policy x N, each seed's count and interval, then
    the mean and range over seeds and the pooled count with its interval; the segments' scores
    where they are predicted; then every failure."""
    seeds = summary["data_seeds"]
    by = {(c["labels"], c["policy"], c["demonstrations"], c["data_seed"]): c for c in summary["cells"]}
    lines = ["# The tea seeing policy over data seeds", "",
             "Closed-loop `pc_success` with the policy's own video features (`--observer learned`), varied "
             "order, 112x112; each cell: successes / rollouts (Wilson 95% interval). Data seeds "
             + ", ".join(map(str, seeds)) + "; rollout seeds " + ", ".join(map(str, summary["rollout_seeds"]))
             + " (the rollouts' placements are not the demonstrations'). Labels: `exact` is the simulator's; "
             "the others are what `tlfd segment` found.", "",
             "| labels | policy | demonstrations | " + " | ".join(f"seed {s}" for s in seeds)
             + " | mean (range) | pooled | undone: skipped | undone: not reached |",
             "|---|---|---|" + "---|" * len(seeds) + "---|---|---|---|"]
    for row in summary["rows"]:
        cells = []
        for s in seeds:
            c = by.get((row["labels"], row["policy"], row["demonstrations"], s))
            cells.append(f"{c['successes']}/{c['episodes']} ({c['wilson95'][0]:.1f}-{c['wilson95'][1]:.1f}%)"
                         if c else "not run")
        ps, pt = row["pooled"]
        lo, hi = row["pooled_wilson95"]
        lines.append(f"| {row['labels']} | {row['policy']} | {row['demonstrations']} | " + " | ".join(cells)
                     + f" | {row['mean']:.1f}% ({row['min']:.1f}-{row['max']:.1f}) | {ps}/{pt} ({lo:.1f}-{hi:.1f}%)"
                     + f" | {row['skipped']} | {row.get('not_reached', 0)} |")
    scored = {(c["labels"], c["demonstrations"], c["data_seed"]): c["segment_scores"] for c in summary["cells"]
              if c["segment_scores"]}
    if scored:
        lines += ["", "## The predicted segments (`tlfd segment --score`, on the episodes whose labels it did not read)",
                  "", "| labels | demonstrations | data seed | scored episodes | F1@50 | Edit | MoF |", "|---|---|---|---|---|---|---|"]
        for (label, n, seed), sc in sorted(scored.items()):
            lines.append(f"| {label} | {n} | {seed} | {sc['episodes']} | {sc['f1@50']:.1f} | {sc['edit']:.1f} | "
                         f"{sc['mof']:.1f} |")
    failures = [(c, f) for c in summary["cells"] for f in c["failures"]]
    lines += ["", "## Failed rollouts", ""]
    if not failures:
        lines.append("None.")
    for c, f in failures:
        left = ", ".join(f"{u['subtask']} ({u['why']})" for u in f["undone"]) or "none (out of order)"
        lines.append(f"- {c['labels']} labels, {c['policy']}, {c['demonstrations']} demonstrations, data seed "
                     f"{c['data_seed']}, episode {f['episode']}: chose {_runs(f['actions'])}; left undone: {left}")
    return "\n".join(lines) + "\n"


def _runs(actions: Sequence[str]) -> str:
    """``a -> b x3 -> c``: the choices, a repeated one once with its count."""
    parts: list[list[Any]] = []
    for action in actions:
        if parts and parts[-1][0] == action:
            parts[-1][1] += 1
        else:
            parts.append([action, 1])
    return " -> ".join(a if n == 1 else f"{a} x{n}" for a, n in parts)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m execution.reproduce.seeds", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=Path, help="the sweep's folder (a rerun resumes)")
    parser.add_argument("--data-seeds", required=True, type=int, nargs="+", help="one dataset per seed")
    parser.add_argument("--rollout-seeds", type=int, nargs="+", help="one per data seed (default: each plus one)")
    parser.add_argument("--demonstrations", type=int, nargs="+", default=[12, 24, 48],
                        help="train on the first N demonstrations of each dataset (default 12 24 48)")
    parser.add_argument("--rollouts", type=int, default=100, help="rollouts per cell (default 100)")
    parser.add_argument("--policies", nargs="+", default=["maxent"], choices=POLICIES)
    parser.add_argument("--labels", nargs="+", default=["exact"], choices=LABELS,
                        help="what the policies learn the sub-tasks' times from (default exact; see the docstring)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--report-only", action="store_true", help="write seeds.json and SEEDS.md from the "
                        "finished cells; run nothing")
    args = parser.parse_args(argv)
    try:
        if min(args.demonstrations) < 1 or args.rollouts < 1 or args.workers < 1:
            raise UserError("--demonstrations, --rollouts and --workers must be at least 1")
        if args.report_only:
            rollout_seeds = args.rollout_seeds or [s + 1 for s in args.data_seeds]
            write_summary(args.out, summarise(args.out, args.data_seeds, rollout_seeds, args.demonstrations,
                                              args.policies, args.labels))
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            run_sweep(args.out, args.data_seeds, args.demonstrations, args.rollouts, args.policies, args.workers,
                      args.rollout_seeds, args.labels)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print((args.out / "SEEDS.md").read_text() if (args.out / "SEEDS.md").is_file() else "no finished cell")
    return 0


if __name__ == "__main__":
    sys.exit(main())
