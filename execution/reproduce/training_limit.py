"""A training stage's network beside its own forward+backward rate on this machine.

The limit of a training stage is how fast the machine runs the network it trains, forward, backward
and optimiser step, on batches already in memory: the stage's achieved rate (samples it trained
on, per second of its training loop) over that rate is the share of the loop spent in the network;
the rest is augmentation, batching and Python (the decoding is timed apart). The rate is measured
when the report is first written, after every stage has finished (so on the machine the stages ran
on, not beside them),
with the threads the training used, and kept in ``OUT/training_limits.json`` beside the stage's
key: a report written again reads it, and a stage run again is measured again.

Which stages have one: those whose model records its samples, epochs and training-loop time. Today
that is the tea feature module's backbone (``features/features.json``: its training clips, the
frames drawn from each, one loss per epoch, and ``timings_s.backbone_s``), in every ``tlfd train tea
--features`` stage; its graph network and the policies fitted after it are seconds. The greeting's
SRL classifiers and the DRQN do not record their epochs' sample counts and loop time, so their
stages have no limit and say so.

The FLOP count is torch's own (``torch.utils.flop_counter.FlopCounterMode``, forward and backward
of one batch); the timed loop is written here, a few lines around the network's own training step.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from formats.atomic import write_json_atomic
from formats.errors import UserError
from formats.jsonfile import read_json_object

LIMITS_FILE = "training_limits.json"
# The timed loop: at least this many steps and this many seconds, after two warm-up steps.
MIN_STEPS, MIN_SECONDS, MAX_STEPS = 3, 1.5, 40
# A measurement whose threads got less than this share of their cores is on a busy machine.
BUSY_SHARE = 0.8
# A training loop faster than this multiple of the network alone means the measurement is wrong.
OUTRUN = 1.1


def backbone_work(features: Path) -> dict[str, Any] | None:
    """What a feature module's backbone trained on: ``{"samples", "loop_s", "config", "classes",
    "epochs"}``, from
    its ``features.json`` and ``config.json``; None when the record lacks any of it."""
    try:
        record = read_json_object(features / "features.json", UserError)
        config = read_json_object(features / "config.json", UserError)
    except UserError:
        return None
    metrics = record.get("metrics") or {}
    clips = (metrics.get("clips") or {}).get("train")
    losses = (metrics.get("losses") or {}).get("backbone")
    loop_s = (metrics.get("timings_s") or {}).get("backbone_s")
    per_clip = config.get("frames_per_clip")
    if not (isinstance(clips, int) and isinstance(losses, list) and isinstance(loop_s, (int, float))
            and isinstance(per_clip, int) and loop_s > 0 and isinstance(record.get("labels"), list)):
        return None
    return {"samples": clips * per_clip * len(losses), "loop_s": float(loop_s), "config": config,
            "classes": len(record["labels"]), "epochs": len(losses)}


def measure_backbone(config_fields: dict[str, Any], classes: int) -> dict[str, Any]:
    """The backbone's forward+backward+Adam step on random batches of its training size, with its
    training's threads: samples per second and FLOPs per sample (torch's count)."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from learning.perception.configuration_itr import ItrConfig
    from learning.perception.modeling_itr import build_backbone
    from learning.threads import torch_threads

    config = ItrConfig.from_dict(config_fields)
    with torch_threads(config.threads):
        generator = torch.Generator().manual_seed(0)
        network = build_backbone(config, classes)
        network.train()
        optimiser = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
        loss_fn = torch.nn.CrossEntropyLoss()
        size = config.image_size
        x = torch.rand(config.batch_size, config.input_channels, size, size, generator=generator) - 0.5
        y = torch.randint(0, classes, (config.batch_size,), generator=generator)

        def step() -> None:
            loss = loss_fn(network(x), y)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()

        counter = FlopCounterMode(display=False)
        with counter:
            loss_fn(network(x), y).backward()
        flops = counter.get_total_flops() / config.batch_size
        for _ in range(2):
            step()
        steps, began, cpu_began = 0, time.perf_counter(), time.process_time()
        while steps < MAX_STEPS and (steps < MIN_STEPS or time.perf_counter() - began < MIN_SECONDS):
            step()
            steps += 1
        seconds = time.perf_counter() - began
        cpu = time.process_time() - cpu_began
    return {"samples_per_s": steps * config.batch_size / seconds, "flops_per_sample": flops,
            "threads": config.threads, "batch": config.batch_size, "steps": steps, "seconds": round(seconds, 3),
            "cpu_per_wall": round(cpu / seconds, 3)}


def training_limit(record: Any, result: dict[str, Any], model_out: str | None) -> dict[str, Any]:
    """Fill ``result`` (:func:`execution.reproduce.limits.stage_limit`'s) for a training stage whose
    command's ``--out`` is ``model_out`` (relative to the run's folder, or absolute)."""
    out = record.folder.parent.parent  # OUT/stages/NAME
    model_json = out / model_out / "model.json" if model_out is not None else None
    try:
        taken = (read_json_object(model_json, UserError).get("training", {}).get("features") or {}).get("from") \
            if model_json is not None and model_json.is_file() else None
    except UserError:
        taken = None
    if taken:  # --features-from: the backbone's loop ran in the stage it came from, not here
        result["note"] = f"no limit: its features were copied from {Path(taken).parent.name}'s model, not trained here"
        return result
    work = backbone_work(out / model_out / "features") if model_out is not None else None
    if work is None:
        result["note"] = ("no limit: its trainer does not record its samples, epochs and loop time (only the "
                          "tea feature module's backbone does)")
        return result
    cache_path = out / LIMITS_FILE
    try:
        cache = read_json_object(cache_path, UserError) if cache_path.is_file() else {}
    except UserError:
        cache = {}
    measured = cache.get(record.name)
    if not isinstance(measured, dict) or measured.get("key") != record.key:
        measured = {"key": record.key, **measure_backbone(work["config"], work["classes"])}
        if not _busy(measured):  # a busy machine's figure is not kept: the next report measures again
            cache[record.name] = measured
            try:
                write_json_atomic(cache_path, cache)
            except OSError:
                pass  # a read-only folder: the report still gets the figure, measured again next time
    rate = work["samples"] / work["loop_s"]
    limit = measured["samples_per_s"]
    result.update(rate=rate, unit="backbone frames per s")
    if _busy(measured):
        # Its threads did not get their cores: the machine was busy while it measured.
        result["note"] = (f"no limit: the network's own rate, {limit:.1f} frames per s at "
                          f"{measured['cpu_per_wall']:.2f} CPUs of its {measured['threads']} threads, was measured "
                          "on a busy machine (write the report again on an idle one)")
        return result
    if rate > OUTRUN * limit:
        result["note"] = f"no limit: the loop outran the network alone ({limit:.1f} frames per s); the measurement is wrong"
        return result
    result.update(limit=limit, part_s=work["loop_s"], flops_per_sample=measured["flops_per_sample"],
                  note=(f"the backbone's {work['samples']} frames over {work['epochs']} epochs in "
                        f"{work['loop_s']:.0f} s of its loop, against the same network's forward+backward+step "
                        f"on batches in memory, {measured['flops_per_sample'] * limit / 1e9:.1f} GFLOP/s at "
                        f"{measured['threads']} threads, measured when the report was written"))
    return result


def _busy(measured: dict[str, Any]) -> bool:
    return measured.get("cpu_per_wall", measured["threads"]) < BUSY_SHARE * measured["threads"]
