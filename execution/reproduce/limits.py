"""Each stage's time beside its limit, for REPORT.md's stage lists and its slowest stages.

A stage's limit is what the machine does at best for the kind of work the stage does, as the same
run's speed section measured it (its ``stage.json`` results; nothing here is measured again):

- **generation** (``tlfd generate``): frames per CPU second against ``speed_generation``'s raw
  physics+render rate per CPU second for that task at the same camera size;
- **rollouts** (``tlfd rollout``): simulated seconds per CPU second against ``speed_loop``'s raw
  rate for that task (the greeting's with rendering, the tea's physics alone, as that stage
  measures them);
- **training**: the network's own forward+backward+step rate on this machine, on batches in memory
  with the training's threads, measured when the report is first written
  (:mod:`execution.reproduce.training_limit`: the one timing here that is not the speed
  section's), for the stages whose model records what its loop trained on (the tea feature
  module's backbone); per wall second of the training loop, at the same threads.

Per CPU second rather than per wall second: a stage runs on as many workers as ``--workers`` asks
and the raw rates on one process, so CPU time puts both on one footing. A stage whose task, size
or speed stage does not match (``--only`` without the speed section, a depth camera the limit does
not render) gets no ratio, and the reason.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping
from typing import Any

from execution.reproduce.stages import StageRecord
from execution.reproduce.training_limit import training_limit
from formats.errors import UserError
from formats.jsonfile import read_json_object


def _option(tokens: list[str], name: str) -> str | None:
    return tokens[tokens.index(name) + 1] if name in tokens and tokens.index(name) + 1 < len(tokens) else None


def stage_limit(record: StageRecord, records: Mapping[str, StageRecord]) -> dict[str, Any]:
    """``{"kind", "rate", "limit", "ratio", "unit", "limit_stage", "note"}`` of one stage (the rate,
    limit and ratio None where there is none)."""
    tokens = shlex.split(record.command.split(";")[0]) if record.command else []
    verb = tokens[1] if len(tokens) > 1 and tokens[0] == "tlfd" else None
    task = tokens[2] if len(tokens) > 2 else None
    result: dict[str, Any] = {"kind": "other", "rate": None, "limit": None, "ratio": None, "unit": None,
                              "limit_stage": None, "note": "no limit: evaluation or analysis"}
    cpu = record.cpu_s
    if verb == "generate":
        result.update(kind="generation", unit="frames per CPU s", limit_stage="speed_generation")
        frames = record.results.get("frames")
        speed = records.get("speed_generation")
        raw = speed.results.get(task) if speed is not None else None
        size = [int(_option(tokens, "--width") or 0), int(_option(tokens, "--height") or 0)]
        if not frames or not cpu:
            result["note"] = "no frame count or CPU time in its stage.json"
        elif raw is None:
            result["note"] = "no limit: the speed section did not run in this folder"
        elif [raw.get("width"), raw.get("height")] != size:
            result["note"] = f"no limit: the speed section measured {raw.get('width')}x{raw.get('height')}"
        elif "--depth" in tokens:
            result.update(rate=frames / cpu, note="no limit: it renders depth too, which the raw rate does not")
        else:
            result.update(rate=frames / cpu, limit=raw["raw_frames_per_cpu_s"],
                          note="physics+render at the same size")
    elif verb == "rollout":
        result.update(kind="rollouts", unit="simulated s per CPU s", limit_stage="speed_loop")
        simulated = _simulated_seconds(record)
        speed = records.get("speed_loop")
        raw = speed.results.get(task) if speed is not None else None
        if simulated is None or not cpu:
            result["note"] = "no eval_info.json or CPU time"
        elif raw is None:
            result.update(rate=simulated / cpu, note="no limit: the speed section did not run in this folder")
        else:
            result.update(rate=simulated / cpu, limit=raw["raw_cpu_realtime_factor"],
                          note="raw physics with rendering" if raw.get("render") else "raw physics alone")
    elif verb == "train":
        result.update(kind="training")
        training_limit(record, result, _option(tokens, "--out"))
    if result["rate"] is not None and result["limit"]:
        result["ratio"] = result["rate"] / result["limit"]
    return result


def _simulated_seconds(record: StageRecord) -> float | None:
    path = record.folder / "eval_info.json"
    if not path.is_file():
        return None
    try:
        info = read_json_object(path, UserError)
    except UserError:
        return None
    durations = [e.get("duration_s") for e in info.get("per_episode", [])]
    return float(sum(durations)) if durations and all(isinstance(d, (int, float)) for d in durations) else None


def limit_text(limit: dict[str, Any]) -> str:
    """The clause a stage line ends with."""
    if limit["kind"] == "other":
        return ""
    if limit["ratio"] is not None:
        where = f", `{limit['limit_stage']}`" if limit["limit_stage"] else ""
        return (f"; {limit['rate']:.1f} {limit['unit']}, {limit['ratio']:.2f} of its limit "
                f"({limit['limit']:.1f}, {limit['note']}{where})")
    if limit["rate"] is not None:
        return f"; {limit['rate']:.1f} {limit['unit']} ({limit['note']})"
    return f" ({limit['note']})"


WHY = {
    "generation": "the demonstrator's differential IK at every control step, the physics, the offscreen "
                  "rendering of every frame and the video encoding",
    "rollouts": "the physics, and beside it the skills' differential IK, the camera's rendering and the "
                "policy's perception of every window",
    "training": "the epochs of its networks on this CPU",
    "other": "replaying held-out sessions or sweeping settings",
}
# What an evaluation's time is, by an option of its command (the first that it has).
WHY_EVALUATION = (
    ("--loo", "a DRQN trained for each left-out participant on the others' sessions, then scored on the "
              "left-out one's decisions"),
    ("--experiments", "the backbone over every demonstration's frames, then the sweep's policies fitted over "
                      "feature counts, demonstration counts and draws"),
)


def _why(record: StageRecord, kind: str) -> str:
    if kind == "other":
        for option, why in WHY_EVALUATION:
            if option in (record.command or "").split():
                return why
    return WHY[kind]


def slowest_lines(records: Mapping[str, StageRecord], limits: Mapping[str, dict[str, Any]] | None = None,
                  count: int = 5) -> list[str]:
    """The ``count`` slowest stages, each with its share of the stage time and what its time is
    made of: for generation and rollouts, how many of its CPU seconds the raw limit would take.
    ``limits``: each stage's :func:`stage_limit`, where the caller has them already."""
    total = sum(r.wall_s for r in records.values()) or 1.0
    lines = []
    for record in sorted(records.values(), key=lambda r: r.wall_s, reverse=True)[:count]:
        limit = limits[record.name] if limits is not None else stage_limit(record, records)
        text = (f"- `{record.name}`: {record.wall_s / 60:.1f} min, {record.wall_s / total:.0%} of the stage time; "
                f"its time is {_why(record, limit['kind'])}")
        if limit["ratio"] is not None and limit.get("part_s"):
            text += (f". Its network's training loop took {limit['part_s']:.0f} s of it; at the network's own "
                     f"forward+backward rate that work would take {limit['part_s'] * limit['ratio']:.0f} s "
                     f"({limit['ratio']:.0%}); the rest of the loop is augmentation and batching")
        elif limit["ratio"] is not None and limit["ratio"] > 1 and record.cpu_s:
            text += (f". It ran at {limit['ratio']:.2f} of its raw limit: the limit is measured on one scene "
                     "state (generation's at the home keyframe), so it is approximate, not a bound")
        elif limit["ratio"] is not None and record.cpu_s:
            at_limit = record.cpu_s * limit["ratio"]
            text += (f". At the raw limit its work would take {at_limit:.0f} of its {record.cpu_s:.0f} CPU s "
                     f"({limit['ratio']:.0%}); the rest is what the limit does not do")
        elif limit["kind"] != "other":
            text += f" ({limit['note']})"
        lines.append(text + ".")
    return lines
