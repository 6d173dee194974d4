"""The stages of ``tlfd reproduce``, by section, with their full and ``--quick`` counts.

Each stage calls the library function behind one ``tlfd`` command (or a ``benchmarks/`` script's
function) and returns what that command wrote, read back from its JSON files. Sections:

- ``greeting`` (TR-LfD): the greeting dataset, the ITBN-RM with TR-LfD's learned perception,
  VI-A replay of the held-out participants, VI-B closed loops on unseen participants with the
  oracle and the learned observer, and the reactive policy (no temporal reasoning) on the same
  perception;
- ``drqn``: the two-prompt dataset with depth, the DRQN, its leave-one-participant-out folds and
  its closed loop on the greeting rollouts' participants (Table I's DR-LfD column);
- ``tea`` (MSS): two tea datasets. On canonical-order demonstrations (the paper's setting): the
  features and max-entropy policy, the paper's experiments (compared with its numbers), the
  GTI-like baseline and a closed loop (which should perform the canonical order). On varied-order
  demonstrations (ours, where the next sub-task is often a free choice, so that offline accuracy
  against one demonstrator's choice is capped below 100%): the same experiments, and closed loops
  with learned perception with and without frame drops;
- ``speed``: generation rate, ITBN decision latency and closed-loop real-time factors, each beside
  its raw limit measured in the same stage;
- ``stress``: every method's closed loop at each perturbation axis x level and at ``all=1..3``,
  trained on level-0 and on ``all=1`` demonstrations (:mod:`execution.reproduce.stress_section`);
- ``repeats``: tea recipes that repeat sub-tasks and greetings with up to 2 and 3 prompts, each
  trained and rolled out with learned perception (:mod:`execution.reproduce.repeats_section`).
"""

from __future__ import annotations

import copy
import importlib.util
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from execution.reproduce import repeats_section
from execution.reproduce.stages import Stage, StageContext
from execution.reproduce.stress_section import (build_stress_stages, check_stress_configs, config_classes,
                                                full_configs, quick_changes)
from formats.errors import UserError
from formats.jsonfile import read_json_object

SECTIONS = ("greeting", "drqn", "tea", "speed", "stress", "repeats")
# What ``tlfd reproduce`` without ``--only`` runs: the stress section (hours at its full counts on 2
# cores: each cell is a closed loop) and the repeats section (its own datasets, trainings and
# closed loops: about an hour and a half) run when named, ``--only stress``, ``--only repeats``.
DEFAULT_SECTIONS = ("greeting", "drqn", "tea", "speed")

# The full run: the seed tables' sizes (the README's commands).
FULL: dict[str, dict[str, Any]] = {
    "greeting_data": {"sessions": 108, "participants": 6, "width": 160, "height": 120},
    "greeting_model": {"itbn": {}, "srl": {}},
    "greeting_evaluate": {},
    "greeting_reactive": {},
    "greeting_rollout_oracle": {"episodes": 100},
    "greeting_rollout_learned": {"episodes": 100},
    "greeting_rollout_reactive": {"episodes": 100},
    "drqn_data": {"sessions": 220, "participants": 11, "width": 160, "height": 120},
    "drqn_model": {"drqn": {}},
    "drqn_loo": {"folds": 0},
    "drqn_rollout": {"episodes": 100},
    "tea_canonical_data": {"episodes": 24, "demonstrators": 4, "width": 112, "height": 112, "subtasks": 7},
    "tea_canonical_model": {"features": {}, "maxent": {}},
    "tea_canonical_experiments": {"draws": 5},
    "tea_gti": {"features": {}, "gti": {}},
    # The tea closed loops: 100 of them were 1,656 s of the 168-minute run (issue 34). Counts that
    # still separate the rates the section compares (Wilson intervals, in the report): 30 for the
    # main loop (99/100 before; 30 of 30 bounds the rate above 88.6%), 12 for each stress, 6 for
    # the canonical loop (which performs one order).
    "tea_canonical_rollout": {"episodes": 6, "time_limit_s": 300.0},
    "tea_data": {"episodes": 48, "demonstrators": 4, "width": 112, "height": 112, "subtasks": 7},
    "tea_model": {"features": {}, "maxent": {}},
    "tea_experiments": {"draws": 5},
    "tea_rollout": {"episodes": 30, "time_limit_s": 300.0},
    "tea_rollout_frame_drop": {"episodes": 12, "frame_drop": 0.2, "time_limit_s": 300.0},
    "tea_rollout_grasp_slip": {"episodes": 12, "grasp_slip": 0.1, "time_limit_s": 300.0},
    "tea_itbn": {"itbn": {}},
    "greeting_itbn": {"itbn": {}},
    "speed_generation": {"greeting_episodes": 4, "tea_episodes": 1, "raw_seconds": 3.0},
    "speed_latency": {"sessions": 12},
    "speed_loop": {"greeting_episodes": 4, "tea_episodes": 1, "raw_seconds": 3.0},
    "speed_perception": {"windows": 30, "episodes": 4, "raw_seconds": 3.0},
    "speed_tea_decisions": {"episodes": 1, "raw_seconds": 3.0},
    **full_configs(),
    **repeats_section.full_configs(),
}

# --quick: smaller counts (the README's sizes cut so that the whole run aims at 30 minutes on 2 cores).
QUICK_CHANGES: dict[str, dict[str, Any]] = {
    "greeting_data": {"sessions": 24},
    "greeting_model": {"itbn": {}, "srl": {"epochs": 3}},
    "greeting_rollout_oracle": {"episodes": 4},
    "greeting_rollout_learned": {"episodes": 4},
    "greeting_rollout_reactive": {"episodes": 4},
    "drqn_data": {"sessions": 18, "participants": 3},
    "drqn_model": {"drqn": {"epochs": 2}},
    "drqn_loo": {"folds": 2},
    "drqn_rollout": {"episodes": 4},
    "tea_canonical_data": {"episodes": 4},  # one a demonstrator: three to train on, one held out
    "tea_canonical_model": {"features": {"epochs": 4, "gcn_epochs": 20, "spatial_epochs": 20}},
    "tea_canonical_experiments": {"draws": 1},
    "tea_canonical_rollout": {"episodes": 1},
    "tea_data": {"episodes": 4},
    "tea_model": {"features": {"epochs": 4, "gcn_epochs": 20, "spatial_epochs": 20}},
    "tea_experiments": {"draws": 1},
    "tea_gti": {"features": {"epochs": 4, "gcn_epochs": 20, "spatial_epochs": 20},
                "gti": {"encoder_epochs": 2, "cvae_epochs": 100}},
    "tea_rollout": {"episodes": 1},
    "tea_rollout_frame_drop": {"episodes": 1},
    "tea_rollout_grasp_slip": {"episodes": 1},
    "speed_generation": {"greeting_episodes": 2, "tea_episodes": 1, "raw_seconds": 2.0},
    "speed_latency": {"sessions": 6},
    "speed_loop": {"greeting_episodes": 1, "tea_episodes": 0, "raw_seconds": 2.0},  # tea: in speed_tea_decisions
    "speed_perception": {"windows": 10, "episodes": 1, "raw_seconds": 2.0},
    "speed_tea_decisions": {"episodes": 1, "raw_seconds": 2.0},
    **quick_changes(),
    **repeats_section.quick_changes(),
}


def _config_classes() -> dict[tuple[str, str], Any]:
    """The configuration dataclass behind each nested config field (its fields override the defaults)."""
    from learning.perception.configuration_itr import ItrConfig
    from learning.perception.configuration_srl import SrlConfig
    from learning.policies.drqn.configuration_drqn import DrqnConfig
    from learning.policies.gti.configuration_gti import GtiConfig
    from learning.policies.itbn.configuration_itbn import ItbnConfig
    from learning.policies.maxent.configuration_maxent import FeaturePolicyConfig

    classes = {("greeting_model", "itbn"): ItbnConfig, ("greeting_model", "srl"): SrlConfig,
            ("greeting_itbn", "itbn"): ItbnConfig, ("tea_itbn", "itbn"): ItbnConfig,
            ("drqn_model", "drqn"): DrqnConfig, ("tea_model", "features"): ItrConfig,
            ("tea_model", "maxent"): FeaturePolicyConfig, ("tea_canonical_model", "features"): ItrConfig,
            ("tea_canonical_model", "maxent"): FeaturePolicyConfig, ("tea_gti", "features"): ItrConfig,
            ("tea_gti", "gti"): GtiConfig}
    # The stress and repeats sections' trainings: the same classes as their counterparts' in the paper sections.
    others = {**config_classes(), **repeats_section.config_classes()}
    return {**classes, **{key: classes[(level0, key[1])] for key, level0 in others.items()}}


def check_nested_configs(configs: dict[str, dict[str, Any]]) -> None:
    """Build every nested configuration once, so that a bad field is refused before any stage runs."""
    for (stage, name), cls in _config_classes().items():
        _config(cls, configs[stage][name], f"{stage}.{name}")
    check_stress_configs(configs)
    repeats_section.check_repeats_configs(configs)


def derived_seed(seed: int, purpose: str) -> int:
    """A seed of its own for each purpose (datasets, rollouts), from ``--seed``: the greeting
    rollouts' participants differ from every dataset's and are shared by every greeting policy."""
    return int(np.random.SeedSequence([seed, zlib.crc32(purpose.encode())]).generate_state(1)[0] % 2**31)


def stage_configs(quick: bool, overrides: dict[str, dict[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """Every stage's config: the full run's, ``--quick``'s changes, then ``--config``'s (checked before)."""
    configs = copy.deepcopy(FULL)
    for changes in ([QUICK_CHANGES] if quick else []) + ([overrides] if overrides else []):
        for name, fields in changes.items():
            configs[name].update(copy.deepcopy(fields))
    check_nested_configs(configs)
    return configs


def build_stages(configs: dict[str, dict[str, Any]], seed: int) -> list[Stage]:
    """The whole pipeline, upstream before downstream."""
    c = configs
    greeting_seed, rollout_seed = derived_seed(seed, "greeting_data"), derived_seed(seed, "greeting_rollouts")
    drqn_seed, tea_seed = derived_seed(seed, "drqn_data"), derived_seed(seed, "tea_data")
    tea_rollout_seed, canonical_seed = derived_seed(seed, "tea_rollouts"), derived_seed(seed, "tea_canonical_data")
    g, d, t = c["greeting_data"], c["drqn_data"], c["tea_data"]
    size = "--width {width} --height {height}"
    stages = [
        Stage("greeting_data", "greeting", _greeting_data, g, greeting_seed,
              f"tlfd generate greeting --episodes {g['sessions']} --participants {g['participants']} "
              f"--seed {greeting_seed} {size.format(**g)} --out stages/greeting_data/data",
              estimate_s=2.3 * g["sessions"]),
        Stage("greeting_model", "greeting", _greeting_model, c["greeting_model"], 0,
              "tlfd train greeting --perception srl --data stages/greeting_data/data --out stages/greeting_model/model",
              ("greeting_data",), estimate_s=6 * g["sessions"]),
        Stage("greeting_evaluate", "greeting", _greeting_evaluate, c["greeting_evaluate"], 0,
              "tlfd evaluate greeting --observations learned --model stages/greeting_model/model "
              "--data stages/greeting_data/data --out stages/greeting_evaluate", ("greeting_data", "greeting_model"),
              estimate_s=30),
        Stage("greeting_reactive", "greeting", _greeting_reactive, c["greeting_reactive"], 0,
              "tlfd train greeting --policy reactive --data stages/greeting_data/data "
              "--out stages/greeting_reactive/model",
              ("greeting_data",), estimate_s=10),
    ]
    for observer, model in (("oracle", "greeting_model"), ("learned", "greeting_model"),
                            ("reactive", "greeting_reactive")):
        name = f"greeting_rollout_{observer}"
        extra = "--observer oracle" if observer == "oracle" else "--observer learned"
        if observer == "reactive":
            extra += " --observer-model stages/greeting_model/model"
        upstream = (model,) if observer != "reactive" else ("greeting_reactive", "greeting_model")
        stages.append(Stage(name, "greeting", _greeting_rollout,
                            {**c[name], "observer": observer, "model": model, "width": g["width"],
                             "height": g["height"]},
                            rollout_seed,
                            f"tlfd rollout greeting --model stages/{model}/model --episodes {c[name]['episodes']} "
                            f"{extra} --seed {rollout_seed} {size.format(**g)} --out stages/{name}", upstream,
                            estimate_s=(1.5 if observer == "oracle" else 4.7) * c[name]["episodes"]))
    stages += [
        Stage("drqn_data", "drqn", _drqn_data, d, drqn_seed,
              f"tlfd generate greeting --max-prompts 2 --depth --episodes {d['sessions']} --participants "
              f"{d['participants']} --seed {drqn_seed} {size.format(**d)} --out stages/drqn_data/data",
              estimate_s=4 * d["sessions"]),
        Stage("drqn_model", "drqn", _drqn_model, c["drqn_model"], 0,
              "tlfd train greeting --policy drqn --data stages/drqn_data/data --out stages/drqn_model/model",
              ("drqn_data",), estimate_s=180),
        Stage("drqn_loo", "drqn", _drqn_loo, c["drqn_loo"], 0,
              "tlfd evaluate greeting --loo --model stages/drqn_model/model --data stages/drqn_data/data"
              + (f" --folds {c['drqn_loo']['folds']}" if c["drqn_loo"]["folds"] else "") + " --out stages/drqn_loo",
              ("drqn_data", "drqn_model"), estimate_s=90 * (c["drqn_loo"]["folds"] or d["participants"])),
        Stage("drqn_rollout", "drqn", _greeting_rollout,
              {**c["drqn_rollout"], "observer": "drqn", "model": "drqn_model", "width": d["width"],
               "height": d["height"]}, rollout_seed,
              f"tlfd rollout greeting --model stages/drqn_model/model --episodes {c['drqn_rollout']['episodes']} "
              f"--seed {rollout_seed} {size.format(**d)} --out stages/drqn_rollout",
              ("drqn_model",), estimate_s=5.7 * c["drqn_rollout"]["episodes"]),
    ]
    for order, prefix in (("canonical", "tea_canonical"), ("varied", "tea")):
        data = c[f"{prefix}_data"]
        data_seed = canonical_seed if order == "canonical" else tea_seed
        stages += [
            Stage(f"{prefix}_data", "tea", _tea_data, {**data, "order": order}, data_seed,
                  f"tlfd generate tea --order {order} --episodes {data['episodes']} "
                  f"--seed {data_seed} {size.format(**data)} "
                  + (f"--demonstrators {data['demonstrators']} " if data["demonstrators"] != 4 else "")
                  + (f"--subtasks {data['subtasks']} " if data["subtasks"] != 7 else "")
                  + f"--out stages/{prefix}_data/data", estimate_s=17 * data["episodes"]),
            Stage(f"{prefix}_model", "tea", _tea_model, {**c[f"{prefix}_model"], "data": f"{prefix}_data"}, 0,
                  f"tlfd train tea --features --data stages/{prefix}_data/data --out stages/{prefix}_model/model",
                  (f"{prefix}_data",), estimate_s=6 * data["episodes"]),
            Stage(f"{prefix}_experiments", "tea", _tea_experiments,
                  {**c[f"{prefix}_experiments"], "data": f"{prefix}_data", "model": f"{prefix}_model"}, 0,
                  f"tlfd evaluate tea --experiments --model stages/{prefix}_model/model --data "
                  f"stages/{prefix}_data/data --out stages/{prefix}_experiments",
                  (f"{prefix}_data", f"{prefix}_model"), estimate_s=105),
        ]
        if order == "canonical":
            # The GTI-like baseline on the max-entropy policy's features when its features' config is
            # theirs: the same deterministic training, so its model is copied, not trained again.
            shared = c["tea_gti"]["features"] == c["tea_canonical_model"]["features"]
            stages.append(Stage(
                "tea_gti", "tea", _tea_gti, {**c["tea_gti"], "features_from": "tea_canonical_model" if shared else None},
                0, "tlfd train tea --features --policy gti --data stages/tea_canonical_data/data "
                + ("--features-from stages/tea_canonical_model/model " if shared else "")
                + "--out stages/tea_gti/model; tlfd evaluate tea --frame-loss 0 --model stages/tea_gti/model "
                "--data stages/tea_canonical_data/data",
                ("tea_canonical_data",) + (("tea_canonical_model",) if shared else ()),
                estimate_s=100 if shared else 200))
    rollouts = (("tea_canonical_rollout", "tea_canonical_model"), ("tea_rollout", "tea_model"),
                ("tea_rollout_frame_drop", "tea_model"), ("tea_rollout_grasp_slip", "tea_model"))
    for name, model in rollouts:
        drop, slip = c[name].get("frame_drop", 0.0), c[name].get("grasp_slip", 0.0)  # the stresses it has
        stages.append(Stage(name, "tea", _tea_rollout,
                            {**c[name], "frame_drop": drop, "grasp_slip": slip, "model": model},
                            tea_rollout_seed,
                            f"tlfd rollout tea --model stages/{model}/model --observer learned --episodes "
                            f"{c[name]['episodes']} --seed {tea_rollout_seed}"
                            + (f" --frame-drop {drop:g}" if drop else "") + (f" --grasp-slip {slip:g}" if slip else "")
                            + f" --out stages/{name}", (model,),
                            estimate_s=(33 if slip else 17) * c[name]["episodes"]))
    loop = c["speed_loop"]
    stages += [
        Stage("greeting_itbn", "speed", _itbn, {**c["greeting_itbn"], "task": "greeting"}, 0,
              "tlfd train greeting --data stages/greeting_data/data --out stages/greeting_itbn/model",
              ("greeting_data",), estimate_s=10),
        Stage("speed_generation", "speed", _speed_generation,
              {**c["speed_generation"], "greeting_size": [g["width"], g["height"]],
               "tea_size": [t["width"], t["height"]]},
              0, f"python benchmarks/generate_rate.py greeting --episodes {c['speed_generation']['greeting_episodes']} "
              f"{size.format(**g)}"
              + (f"; python benchmarks/generate_rate.py tea --episodes {c['speed_generation']['tea_episodes']} "
                 f"--width {t['width']} --height {t['height']}" if c["speed_generation"]["tea_episodes"] else ""),
              estimate_s=20 + 80 * c["speed_generation"]["tea_episodes"]),
        Stage("speed_latency", "speed", _speed_latency, c["speed_latency"], 0,
              "python benchmarks/itbn_latency.py --data stages/greeting_data/data "
              f"--sessions {c['speed_latency']['sessions']}", ("greeting_data", "greeting_itbn"), estimate_s=30),
    ]
    perception, decisions = c["speed_perception"], c["speed_tea_decisions"]
    if perception["windows"] or perception["episodes"]:
        stages.append(Stage("speed_perception", "speed", _speed_perception,
                            {**perception, "width": g["width"], "height": g["height"]}, derived_seed(seed, "speed"),
                            f"python benchmarks/perception_rate.py --model stages/greeting_model/model --episodes "
                            f"{perception['episodes']} {size.format(**g)}", ("greeting_model",),
                            estimate_s=20 + 30 * perception["episodes"]))
    speed_needs_tea_itbn = bool(loop["tea_episodes"] or decisions["episodes"])
    if speed_needs_tea_itbn or c["stress_tea_oracle_level0"]["episodes"]:
        # The speed section's stage, or, where only the stress section's tea oracle needs it, the stress section's.
        stages.append(Stage("tea_itbn", "speed" if speed_needs_tea_itbn else "stress", _itbn,
                            {**c["tea_itbn"], "task": "tea"}, 0,
                            "tlfd train tea --data stages/tea_data/data --out stages/tea_itbn/model",
                            ("tea_data",), estimate_s=10))
    stages.append(Stage("speed_loop", "speed", _speed_loop,
                        {**loop, "greeting_size": [g["width"], g["height"]], "tea_size": [t["width"], t["height"]]},
                        0, f"python benchmarks/loop_rate.py greeting --model stages/greeting_itbn/model --episodes "
                        f"{loop['greeting_episodes']} {size.format(**g)}"
                        + (f"; python benchmarks/loop_rate.py tea --model stages/tea_itbn/model --episodes "
                           f"{loop['tea_episodes']} --no-render" if loop["tea_episodes"] else ""),
                        ("greeting_itbn",) + (("tea_itbn",) if loop["tea_episodes"] else ()),
                        estimate_s=30 + 60 * loop["greeting_episodes"] + 150 * loop["tea_episodes"]))
    if decisions["episodes"]:
        stages.append(Stage("speed_tea_decisions", "speed", _speed_tea_decisions, decisions,
                            derived_seed(seed, "speed"),
                            "python benchmarks/tea_decision_rate.py --model stages/tea_model/model --oracle-model "
                            f"stages/tea_itbn/model --episodes {decisions['episodes']}", ("tea_model", "tea_itbn"),
                            estimate_s=300 * decisions["episodes"]))
    run = {"greeting_data": _greeting_data, "drqn_data": _drqn_data, "tea_data": _tea_data,
           "greeting_model": _greeting_model, "greeting_reactive": _greeting_reactive, "drqn_model": _drqn_model,
           "tea_model": _tea_model, "greeting_rollout": _greeting_rollout}
    seeds = {task: derived_seed(seed, f"stress_{task}_data") for task in ("greeting", "drqn", "tea")}
    stages += build_stress_stages(c, seed, run, rollout_seed, tea_rollout_seed, seeds)
    stages += repeats_section.build_repeats_stages(c, derived_seed, seed, run)
    return stages


# ---------------------------------------------------------------------------------------------
# The stages' functions: each calls a command's library function and reads back what it wrote.


def _model(context: StageContext, name: str) -> Path:
    return context.upstream[name].folder / "model"


def _data(context: StageContext, name: str) -> Path:
    return context.upstream[name].folder / "data"


def _config(cls: Any, overrides: dict[str, Any], source: str) -> Any:
    """A configuration dataclass with ``overrides`` on its defaults (a bad field is a one-line error)."""
    return cls.from_dict({**cls().to_dict(), **overrides}, f"--config {source}")


def _dataset_summary(metas: list[dict[str, Any]], group: str) -> dict[str, Any]:
    return {"episodes": len(metas), "successful": sum(bool(m.get("success", True)) for m in metas),
            "frames": sum(m["frames"] for m in metas), "groups": sorted({str(m.get(group)) for m in metas}),
            "duration_s": sum(m["duration_s"] for m in metas)}


def _greeting_data(context: StageContext) -> dict[str, Any]:
    from sim.tasks.greeting.dataset import generate_greeting

    c = context.config
    metas = generate_greeting(context.folder / "data", c["sessions"], participants=c["participants"],
                              seed=context.seed, executor=context.executor, width=c["width"], height=c["height"],
                              max_prompts=c.get("max_prompts", 1), perturb=_perturb("greeting", c))
    return _dataset_summary(metas, "participant")


def _perturb(task: str, config: dict[str, Any]) -> Any:
    """A data stage's ``--perturb`` (the stress section's perturbed datasets; none elsewhere)."""
    from sim.perturb import parse_spec

    return parse_spec(task, config.get("perturb"))


def _drqn_data(context: StageContext) -> dict[str, Any]:
    from sim.tasks.greeting.dataset import generate_greeting

    c = context.config
    metas = generate_greeting(context.folder / "data", c["sessions"], participants=c["participants"],
                              seed=context.seed, executor=context.executor, width=c["width"], height=c["height"],
                              max_prompts=2, depth=True, perturb=_perturb("greeting", c))
    return _dataset_summary(metas, "participant")


def _tea_data(context: StageContext) -> dict[str, Any]:
    from sim.tasks.tea.dataset import generate_tea

    c = context.config
    metas = generate_tea(context.folder / "data", c["episodes"], seed=context.seed, executor=context.executor,
                         width=c["width"], height=c["height"], order=c["order"], demonstrators=c["demonstrators"],
                         subtasks=c.get("subtasks"), perturb=_perturb("tea", c), recipe=c.get("recipe"))
    return _dataset_summary(metas, "demonstrator")


def _training(model: Path) -> dict[str, Any]:
    return read_json_object(model / "model.json", UserError).get("training", {})


def _greeting_model(context: StageContext) -> dict[str, Any]:
    from learning.perception.configuration_srl import SrlConfig
    from learning.policies.itbn.configuration_itbn import ItbnConfig
    from learning.train import train_model

    c = context.config
    model = train_model("greeting", _data(context, c.get("data", "greeting_data")), context.folder / "model",
                        _config(ItbnConfig, c["itbn"], f"{context.name}.itbn"), report=context.report,
                        perception="srl", perception_config=_config(SrlConfig, c["srl"], f"{context.name}.srl"))
    perception = read_json_object(model / "perception" / "perception.json", UserError)
    return {"fusion": perception["fusion"], "validation": perception["metrics"], "training": _training(model)}


def _greeting_reactive(context: StageContext) -> dict[str, Any]:
    from learning.train import train_model

    model = train_model("greeting", _data(context, context.config.get("data", "greeting_data")),
                        context.folder / "model", report=context.report, policy="reactive")
    return {"training": _training(model)}


def _itbn(context: StageContext) -> dict[str, Any]:
    from learning.train import train_model

    from learning.policies.itbn.configuration_itbn import ItbnConfig

    task = context.config["task"]
    model = train_model(task, _data(context, f"{task}_data"), context.folder / "model",
                        _config(ItbnConfig, context.config["itbn"], f"{task}_itbn.itbn"), report=context.report)
    return {"training": _training(model)}


def _greeting_evaluate(context: StageContext) -> dict[str, Any]:
    from learning.evaluate import evaluate

    metrics = evaluate(_model(context, "greeting_model"), _data(context, "greeting_data"), observations="learned",
                       task="greeting", out_dir=context.folder, report=context.report)
    return {key: metrics[key] for key in ("sessions", "sessions_correct", "session_accuracy", "atomic",
                                          "atomic_accuracy", "windows", "windows_misread", "windows_learned")}


def _greeting_rollout(context: StageContext) -> dict[str, Any]:
    from execution.rollout import rollout

    c = context.config
    observer = {"oracle": "oracle", "drqn": "oracle"}.get(c["observer"], "learned")
    observer_model = _model(context, "greeting_model") if c["observer"] == "reactive" else None
    info = rollout("greeting", _model(context, c["model"]), c["episodes"], context.folder, seed=context.seed,
                   executor=context.executor, observer=observer, observer_model=observer_model,
                   width=c["width"], height=c["height"], report=context.report)
    timing = read_json_object(context.folder / "timing.json", UserError)
    return {"policy": info["policy"], "observer": info["observer"], "aggregated": info["aggregated"],
            "table_i": info["table_i"], "by_answer": by_answer(info["per_episode"]), "eval_s": timing["eval_s"]}


def by_answer(per_episode: list[dict[str, Any]]) -> dict[str, list[int]]:
    """Successes and rollouts by when the participant answered: ``sd``, ``prompt K`` or ``none``."""
    table: dict[str, list[int]] = {}
    for episode in per_episode:
        row = table.setdefault(episode.get("responded_to") or "none", [0, 0])
        row[0] += bool(episode["success"])
        row[1] += 1
    return table


def _drqn_model(context: StageContext) -> dict[str, Any]:
    from learning.policies.drqn.configuration_drqn import DrqnConfig
    from learning.train import train_model

    model = train_model("greeting", _data(context, context.config.get("data", "drqn_data")), context.folder / "model",
                        _config(DrqnConfig, context.config["drqn"], f"{context.name}.drqn"), report=context.report,
                        policy="drqn")
    return {"training": _training(model)}


def _drqn_loo(context: StageContext) -> dict[str, Any]:
    from learning.policies.drqn.loo import leave_one_participant_out

    leave_one_participant_out(_model(context, "drqn_model"), _data(context, "drqn_data"),
                              context.config["folds"] or None, context.folder, report=context.report,
                              executor=context.executor)
    metrics = read_json_object(context.folder / "metrics.json", UserError)
    return {key: metrics[key] for key in ("participants", "folds", "mean_accuracy", "std_accuracy",
                                          "random_mean_accuracy", "pooled_accuracy", "best_fold", "worst_fold",
                                          "fold_seconds")}


def _tea_model(context: StageContext) -> dict[str, Any]:
    from learning.perception.configuration_itr import ItrConfig
    from learning.train import train_model
    from learning.policies.factory import policy_class

    c = context.config
    name = context.name
    model = train_model("tea", _data(context, c["data"]), context.folder / "model",
                        _config(type(policy_class("maxent").default_config()), c["maxent"], f"{name}.maxent"),
                        report=context.report, policy="maxent", features=True,
                        features_config=_config(ItrConfig, c["features"], f"{name}.features"))
    features = read_json_object(model / "features" / "features.json", UserError)
    return {"split": features.get("split"), "metrics": features.get("metrics")}


def _tea_episodes(data: Path) -> list[Any]:
    from learning.demonstrations import load_dataset

    return [e for e in load_dataset(data, "tea").episodes if e.success]


def _tea_experiments(context: StageContext) -> dict[str, Any]:
    from learning.perception.modeling_itr import FeatureModel
    from learning.policies.feature_experiments import run_experiments

    model = FeatureModel.load(_model(context, context.config["model"]) / "features")
    episodes = {e.index: e for e in _tea_episodes(_data(context, context.config["data"]))}
    results = run_experiments(model, episodes, context.folder, draws=context.config["draws"], report=context.report,
                              executor=context.executor)
    return {key: value for key, value in results.items() if key != "plots"}


def _tea_gti(context: StageContext) -> dict[str, Any]:
    from learning.perception.configuration_itr import ItrConfig
    from learning.policies.gti.configuration_gti import GtiConfig
    from learning.policies.feature_evaluation import evaluate_policies
    from learning.train import train_model

    c = context.config
    data = _data(context, "tea_canonical_data")
    model = train_model("tea", data, context.folder / "model", _config(GtiConfig, c["gti"], "tea_gti.gti"),
                        report=context.report, policy="gti", features=True,
                        features_config=_config(ItrConfig, c["features"], "tea_gti.features"),
                        features_from=_model(context, c["features_from"]) if c.get("features_from") else None)
    return evaluate_policies(model, _tea_episodes(data), 0.0)


def _tea_rollout(context: StageContext) -> dict[str, Any]:
    from execution.rollout import rollout

    c = context.config
    info = rollout("tea", _model(context, c["model"]), c["episodes"], context.folder, seed=context.seed,
                   executor=context.executor, observer="learned", frame_drop=c["frame_drop"],
                   time_limit_s=c["time_limit_s"], grasp_slip=c["grasp_slip"], report=context.report)
    return {"policy": info["policy"], "aggregated": info["aggregated"], "orders": info["orders"],
            "recovery": info["recovery"], "frame_drop": c["frame_drop"], "grasp_slip": c["grasp_slip"],
            "frames_lost": sum(e.get("frames_lost") or 0 for e in info["per_episode"]),
            "frames_filmed": sum(e.get("frames_filmed") or 0 for e in info["per_episode"])}


def benchmark(name: str) -> Any:
    """The ``benchmarks/NAME.py`` script of this checkout, imported as a module (its functions are used)."""
    path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
    if not path.is_file():
        raise UserError(f"{path}: not found; the speed section runs the benchmarks of a source checkout")
    module_name = f"tlfd_benchmarks.{name}"
    if module_name not in sys.modules:
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
    return sys.modules[module_name]


def _speed_generation(context: StageContext) -> dict[str, Any]:
    from sim.tasks import get_task

    rate = benchmark("generate_rate")
    c = context.config
    results = {}
    for task in ("greeting", "tea"):
        episodes = c[f"{task}_episodes"]
        if not episodes:
            continue
        fps, (width, height) = get_task(task).fps, c[f"{task}_size"]
        before, cpu_before = rate.raw_frame_rate(task, fps, width, height, c["raw_seconds"])
        per_minute, frames_per_s, realtime, frames_per_cpu_s = rate.generation_rate(task, episodes, fps, width,
                                                                                    height, 1)
        after, cpu_after = rate.raw_frame_rate(task, fps, width, height, c["raw_seconds"])
        raw, raw_cpu = (before + after) / 2, (cpu_before + cpu_after) / 2
        results[task] = {"episodes": episodes, "width": width, "height": height, "fps": fps,
                         "episodes_per_min": per_minute, "frames_per_s": frames_per_s,
                         "simulated_s_per_wall_s": realtime, "raw_frames_per_s": raw,
                         "raw_before": before, "raw_after": after, "ratio": frames_per_s / raw,
                         "frames_per_cpu_s": frames_per_cpu_s, "raw_frames_per_cpu_s": raw_cpu,
                         "cpu_ratio": frames_per_cpu_s / raw_cpu}
    return results


def _speed_latency(context: StageContext) -> dict[str, Any]:
    from learning.demonstrations import load_dataset
    from learning.evaluate import select_episodes
    from learning.policies.itbn.modeling_itbn import ItbnReasoningModel

    latency = benchmark("itbn_latency")
    data = _data(context, "greeting_data")
    model = ItbnReasoningModel.load(_model(context, "greeting_itbn"))
    episodes = select_episodes(model.training, load_dataset(data, "greeting").episodes, "test", data)
    episodes = episodes[: context.config["sessions"]]
    results: dict[str, Any] = {"sessions": len(episodes)}
    for backend in ("fast", "pgmpy"):
        (_, warm), _ = latency.decision_latencies(model, episodes, backend)
        results[backend] = {"decisions": len(warm), "median_ms": 1e3 * float(np.median(warm)),
                            "p99_ms": 1e3 * float(np.percentile(warm, 99))}
    # The limit of a decision: the time between two observation windows, when the next one arrives.
    results["window_period_ms"] = 1e3 * model.config.stride_frames / model.config.fps
    return results


def _speed_loop(context: StageContext) -> dict[str, Any]:
    rate = benchmark("loop_rate")
    c = context.config
    results = {}
    plans = [("greeting", "greeting_itbn", c["greeting_episodes"], c["greeting_size"], True),
             ("tea", "tea_itbn", c["tea_episodes"], c["tea_size"], False)]
    for task, model, episodes, (width, height), render in plans:
        if not episodes:
            continue
        before, cpu_before = rate.raw_realtime_factor(task, width, height, render, c["raw_seconds"])
        loop, loop_cpu, pc_success = rate.loop_realtime_factor(task, _model(context, model), episodes, width, height,
                                                               render, 1)
        after, cpu_after = rate.raw_realtime_factor(task, width, height, render, c["raw_seconds"])
        raw, raw_cpu = (before + after) / 2, (cpu_before + cpu_after) / 2
        results[task] = {"episodes": episodes, "render": render, "width": width, "height": height,
                         "realtime_factor": loop, "raw_realtime_factor": raw, "raw_before": before,
                         "raw_after": after, "ratio": loop / raw, "cpu_realtime_factor": loop_cpu,
                         "raw_cpu_realtime_factor": raw_cpu, "pc_success": pc_success}
    return results


def _speed_perception(context: StageContext) -> dict[str, Any]:
    """The learned greeting perception: one window's latency on one thread, and the loop's real-time
    factor with it beside the oracle's and the raw physics + render rate, in the same stage."""
    rate, loop = benchmark("perception_rate"), benchmark("loop_rate")
    c = context.config
    model = _model(context, "greeting_model")
    config = read_json_object(model / "config.json", UserError)
    results: dict[str, Any] = {"window_period_ms": 1e3 * config["stride_frames"] / config["fps"]}
    if c["windows"]:
        results["window_latency_ms"] = 1e3 * rate.window_latency(model, c["windows"])
        results["windows"] = c["windows"]
    if c["episodes"]:
        raw, _ = loop.raw_realtime_factor("greeting", c["width"], c["height"], True, c["raw_seconds"])
        results.update({"episodes": c["episodes"], "width": c["width"], "height": c["height"],
                        "learned_realtime_factor": rate.loop_realtime_factor(model, "learned", c["episodes"],
                                                                             c["width"], c["height"]),
                        "oracle_realtime_factor": rate.loop_realtime_factor(model, "oracle", c["episodes"],
                                                                            c["width"], c["height"]),
                        "raw_realtime_factor": raw})
    return results


def _speed_tea_decisions(context: StageContext) -> dict[str, Any]:
    """The tea loop that sees: each decision's latency (perception and policy), and the loop's real-time
    factor with the learned policy and with the ITBN-RM on the oracle, beside the raw rate."""
    from execution.rollout import rollout_seeds
    from learning.policies.factory import make_policy

    rate, loop = benchmark("tea_decision_rate"), benchmark("loop_rate")
    c = context.config
    learned = make_policy(_model(context, "tea_model"))
    oracle = make_policy(_model(context, "tea_itbn"), action_end="reported")
    size = learned.model.config.image_size
    seeds = rollout_seeds(context.seed, c["episodes"])
    raw, _ = loop.raw_realtime_factor("tea", size, size, True, c["raw_seconds"])
    learned_rtf, learned_s, learned_ok = rate.episodes_rate(learned, "learned", seeds, size)
    oracle_rtf, oracle_s, oracle_ok = rate.episodes_rate(oracle, "oracle", seeds, size)
    latency = np.array(learned.latencies_s) * 1e3
    return {"episodes": c["episodes"], "size": size, "decisions": len(latency),
            "latency_mean_ms": float(latency.mean()) if len(latency) else None,
            "latency_p95_ms": float(np.percentile(latency, 95)) if len(latency) else None,
            # A feature policy is asked for a sub-task once a second at most, while the robot is idle.
            "decision_period_ms": 1000.0, "raw_realtime_factor": raw,
            "learned_realtime_factor": learned_rtf, "learned_simulated_s": learned_s, "learned_successes": learned_ok,
            "oracle_realtime_factor": oracle_rtf, "oracle_simulated_s": oracle_s, "oracle_successes": oracle_ok}
