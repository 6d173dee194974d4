"""The stage engine of ``tlfd reproduce``: stages cached by a hash of their inputs.

A stage's key hashes the code it runs (the project files its function reaches, read from disk, so
an uncommitted change counts: :mod:`execution.reproduce.code`), its name, its config, its seed and
its upstream stages' keys. A stage writes into ``OUT/stages/NAME/`` and, last and atomically,
``OUT/stages/NAME/stage.json`` (its key, results, wall time and command line). A stage whose
``stage.json`` holds the right key is not run again; any other (changed, never run, or interrupted
before its ``stage.json``) is run again from an empty folder. Since every downstream key contains
its upstream keys, a changed stage reruns every stage after it.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from execution.reproduce.code import CodeSnapshot, snapshot
from execution.reproduce.usage import measure_usage
from formats.atomic import write_json_atomic
from formats.errors import UserError
from parallel.executors import Executor, LocalExecutor

STAGE_FILE = "stage.json"
STAGE_FORMAT = "tlfd-reproduce-stage"
STAGE_VERSION = 1


@dataclass(frozen=True)
class StageContext:
    """What a stage's function gets: its name, its empty folder, config, seed, the executor its
    episodes, folds and sweep cells run on, and its upstream stages."""

    name: str
    folder: Path
    config: dict[str, Any]
    seed: int
    executor: Executor
    upstream: dict[str, "StageRecord"]
    report: Callable[[str], None]


@dataclass(frozen=True)
class Stage:
    """One step of the pipeline: ``run(context)`` returns its results (JSON)."""

    name: str
    section: str
    run: Callable[[StageContext], dict[str, Any]]
    config: dict[str, Any]
    seed: int
    command: str  # the tlfd (or benchmarks/) command line that does the same
    upstream: tuple[str, ...] = ()
    # Its wall time with --workers 2 on 2 cores (the full run's, measured), for the overall estimate.
    estimate_s: float = 60.0


@dataclass(frozen=True)
class StageRecord:
    """A finished stage: what its ``stage.json`` holds, its folder, and whether this run ran it."""

    name: str
    section: str
    key: str
    folder: Path
    results: dict[str, Any]
    wall_s: float
    command: str
    config: dict[str, Any]
    seed: int
    ran: bool = field(default=False, compare=False)
    # CPU seconds (this process and its reaped workers) and the process tree's peak resident memory
    # while it ran (:mod:`execution.reproduce.usage`); None in a stage.json written before they were kept.
    cpu_s: float | None = field(default=None, compare=False)
    peak_rss_mb: float | None = field(default=None, compare=False)


def stage_key(stage: Stage, code: str, upstream_keys: dict[str, str]) -> str:
    """The hash of everything a stage's outputs depend on (``code``: the hash of the code it runs)."""
    payload = {"code": code, "name": stage.name, "config": stage.config, "seed": stage.seed,
               "upstream": {name: upstream_keys[name] for name in stage.upstream}}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def read_stage_file(folder: Path) -> dict[str, Any] | None:
    """A stage folder's ``stage.json``, or None when it is missing or unreadable (an interrupted stage)."""
    try:
        record = json.loads((folder / STAGE_FILE).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("format") != STAGE_FORMAT or record.get("version") != STAGE_VERSION:
        return None
    return record


def with_upstream(stages: Sequence[Stage], names: Sequence[str]) -> list[Stage]:
    """The stages named and every stage upstream of them, in the pipeline's order."""
    by_name = {s.name: s for s in stages}
    wanted: set[str] = set()
    todo = list(names)
    while todo:
        name = todo.pop()
        if name not in wanted:
            wanted.add(name)
            todo.extend(by_name[name].upstream)
    return [s for s in stages if s.name in wanted]


def run_stages(stages: Sequence[Stage], out: Path, executor: Executor | None = None, progress: bool = True,
               report: Callable[[str], None] = print, code: CodeSnapshot | None = None,
               cached_only: bool = False) -> dict[str, StageRecord]:
    """Run every stage of ``stages`` (upstream before downstream) whose ``stage.json`` is missing or
    holds another key; returns every stage's record. ``cached_only`` runs nothing and returns the
    records of the stages already finished with the right key. The stages' episodes, folds and sweep
    cells run on ``executor`` (default: here, one after another); the key holds no executor, since
    the results are the same on any."""
    code = code or snapshot()
    executor = executor or LocalExecutor(1)
    keys: dict[str, str] = {}
    records: dict[str, StageRecord] = {}
    plan = []
    for stage in stages:
        missing = [u for u in stage.upstream if u not in keys]
        if missing:
            raise ValueError(f"stage {stage.name}: upstream {', '.join(missing)} not before it")
        keys[stage.name] = stage_key(stage, code.stage_version(stage.run), keys)
        folder = out / "stages" / stage.name
        previous = read_stage_file(folder)
        cached = previous is not None and previous.get("key") == keys[stage.name]
        estimate = float(previous["wall_s"]) if previous is not None else stage.estimate_s
        plan.append((stage, folder, previous if cached else None, estimate))
    if cached_only:
        return {stage.name: _record(stage, folder, cached, ran=False)
                for stage, folder, cached, _ in plan if cached is not None}
    remaining = sum(estimate for _, _, cached, estimate in plan if cached is None)
    bar = tqdm(total=len(plan), unit="stage", desc="reproduce", disable=not progress)
    try:
        for stage, folder, cached, estimate in plan:
            if cached is not None:
                records[stage.name] = _record(stage, folder, cached, ran=False)
                bar.update()
                continue
            bar.set_postfix_str(f"{stage.name}; about {remaining / 60:.0f} min left", refresh=True)
            report(f"stage {stage.name}: {stage.command}")
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            context = StageContext(stage.name, folder, stage.config, stage.seed, executor,
                                   {u: records[u] for u in stage.upstream}, report)
            began = time.perf_counter()
            with measure_usage() as usage:
                results = stage.run(context)
            wall = time.perf_counter() - began
            record = {"format": STAGE_FORMAT, "version": STAGE_VERSION, "name": stage.name,
                      "section": stage.section, "key": keys[stage.name],
                      "code_version": code.stage_version(stage.run),
                      "config": stage.config, "seed": stage.seed, "upstream": list(stage.upstream),
                      "command": stage.command, "wall_s": wall, **usage.to_dict(), "finished_at": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                            time.gmtime()),
                      "results": results}
            write_json_atomic(folder / STAGE_FILE, record)
            records[stage.name] = _record(stage, folder, record, ran=True)
            remaining = max(0.0, remaining - estimate)
            bar.update()
    finally:
        bar.close()
    return records


def _record(stage: Stage, folder: Path, record: dict[str, Any], ran: bool) -> StageRecord:
    return StageRecord(stage.name, stage.section, record["key"], folder, record["results"], float(record["wall_s"]),
                       stage.command, stage.config, stage.seed, ran, record.get("cpu_s"), record.get("peak_rss_mb"))


def check_config_overrides(overrides: Any, defaults: dict[str, dict[str, Any]], source: str) -> None:
    """Refuse a ``--config`` that names an unknown stage or field, or gives a field a value of another kind."""
    if not isinstance(overrides, dict):
        raise UserError(f"{source}: expected a JSON object of stage names, got {type(overrides).__name__}")
    for name, fields in overrides.items():
        if name not in defaults:
            raise UserError(f"{source}: unknown stage {name!r} (known: {', '.join(sorted(defaults))})")
        if not isinstance(fields, dict):
            raise UserError(f"{source}: stage {name!r}: expected an object of fields, got {fields!r}")
        for field_name, value in fields.items():
            if field_name not in defaults[name]:
                raise UserError(f"{source}: stage {name!r}: unknown field {field_name!r} "
                                f"(known: {', '.join(sorted(defaults[name]))})")
            default = defaults[name][field_name]
            if not _same_kind(default, value):
                raise UserError(f"{source}: stage {name!r}: field {field_name!r} must be like {default!r}, "
                                f"got {value!r}")


def _same_kind(default: Any, value: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        return isinstance(value, (int, float)) and (isinstance(default, float) or isinstance(value, int))
    return isinstance(value, type(default))
