"""The ``repeats`` section of ``tlfd reproduce``: tasks whose events recur (issue 36).

Two parts, each on datasets and rollout seeds of its own (none of the other sections' data):

- **tea recipes** (:mod:`sim.tasks.tea.recipes`): for each recipe that repeats a sub-task
  (``two_sugars``: ``add_sugar`` and ``stir`` twice; ``double_stir``: ``stir`` twice) and each
  number of training demonstrations (5 and 15), a varied-order dataset of that recipe, the MSS
  features and max-entropy policy trained on it (``tlfd train tea --features``, as the tea
  section's ``tea_model``), and closed loops with learned perception on fresh placements. A
  rollout succeeds when every count is the recipe's, in an order it allows (a cup stirred once on
  ``double_stir`` fails); the section also gives the share of rollouts whose counts alone were
  right, whatever their order.
- **greeting prompts**: sessions with up to 2 and up to 3 prompts (``tlfd generate greeting
  --max-prompts N``; compliant participants answer after the SD or after any prompt, some only
  after the last), the ITBN-RM with TR-LfD's learned perception trained on them (as
  ``greeting_model``), and closed loops on unseen participants, with TR-LfD's Table I rows beside
  the paper's (whose protocol had one prompt) and the rate by when the participant answered.

A dataset's size is the demonstrations its training split keeps: the training holds out a quarter
of the episodes (``test_fraction`` 0.25), so 20 episodes train on 15 and 7 on 5; the number a model
was trained on is read back from its ``model.json`` and printed beside every figure.

The section runs when named (``--only repeats``): at its full counts it is about an hour and a half
on 2 cores (``docs/recipes.md`` gives the measured figure), beyond the hour issue 34 sets for the
four default sections.
"""

from __future__ import annotations

from typing import Any

from execution.reproduce.stages import Stage, StageContext, StageRecord
from formats.errors import UserError
from formats.jsonfile import read_json_object

RECIPES = ("two_sugars", "double_stir")
DEMONSTRATIONS = (5, 15)
PROMPTS = (2, 3)
# Episodes generated for a training split of N demonstrations (a quarter held out, at least one).
EPISODES_FOR = {5: 7, 15: 20}


def tea_names() -> list[tuple[str, str, int]]:
    """``(stage prefix, recipe, demonstrations)`` of the tea part, in the report's order."""
    return [(f"repeats_tea_{recipe}_{n}", recipe, n) for recipe in RECIPES for n in DEMONSTRATIONS]


def greeting_names() -> list[tuple[str, int]]:
    """``(stage prefix, prompts)`` of the greeting part."""
    return [(f"repeats_greeting_{p}prompts", p) for p in PROMPTS]


def full_configs() -> dict[str, dict[str, Any]]:
    configs: dict[str, dict[str, Any]] = {}
    for prefix, recipe, n in tea_names():
        configs[f"{prefix}_data"] = {"recipe": recipe, "order": "varied", "episodes": EPISODES_FOR[n],
                                     "demonstrators": 4, "width": 112, "height": 112}
        configs[f"{prefix}_model"] = {"features": {}, "maxent": {}}
        configs[f"{prefix}_rollout"] = {"episodes": 30, "time_limit_s": 300.0}
    for prefix, prompts in greeting_names():
        configs[f"{prefix}_data"] = {"sessions": 72, "participants": 6, "max_prompts": prompts,
                                     "width": 160, "height": 120}
        configs[f"{prefix}_model"] = {"itbn": {}, "srl": {}}
        configs[f"{prefix}_rollout"] = {"episodes": 30}
    return configs


def quick_changes() -> dict[str, dict[str, Any]]:
    """``--quick``: one recipe size and one prompt count, tiny trainings, one rollout each."""
    changes: dict[str, dict[str, Any]] = {}
    for prefix, _, n in tea_names():
        changes[f"{prefix}_data"] = {"episodes": 4}
        changes[f"{prefix}_model"] = {"features": {"epochs": 4, "gcn_epochs": 20, "spatial_epochs": 20}}
        changes[f"{prefix}_rollout"] = {"episodes": 1 if n == DEMONSTRATIONS[-1] and "two_sugars" in prefix else 0}
    for prefix, prompts in greeting_names():
        changes[f"{prefix}_data"] = {"sessions": 12, "participants": 3}
        changes[f"{prefix}_model"] = {"itbn": {}, "srl": {"epochs": 3}}
        changes[f"{prefix}_rollout"] = {"episodes": 1 if prompts == PROMPTS[-1] else 0}
    return changes


def config_classes() -> dict[tuple[str, str], str]:
    """The nested configs of the section's training stages: (stage, field) -> the same field's stage elsewhere."""
    classes = {}
    for prefix, _, _ in tea_names():
        classes[(f"{prefix}_model", "features")] = "tea_model"
        classes[(f"{prefix}_model", "maxent")] = "tea_model"
    for prefix, _ in greeting_names():
        classes[(f"{prefix}_model", "itbn")] = "greeting_model"
        classes[(f"{prefix}_model", "srl")] = "greeting_model"
    return classes


def check_repeats_configs(configs: dict[str, dict[str, Any]]) -> None:
    """Refuse an unknown recipe, a prompt count below 1 or a negative rollout count before any stage runs."""
    from sim.tasks.tea.recipes import load_recipe

    for prefix, _, _ in tea_names():
        try:
            load_recipe(configs[f"{prefix}_data"]["recipe"])
        except UserError as error:
            raise UserError(f"--config {prefix}_data.recipe: {error}") from None
    for prefix, _ in greeting_names():
        if int(configs[f"{prefix}_data"]["max_prompts"]) < 1:
            raise UserError(f"--config {prefix}_data.max_prompts must be >= 1")
    for name, config in configs.items():
        if name.startswith("repeats_") and name.endswith("_rollout") and config["episodes"] < 0:
            raise UserError(f"--config {name}.episodes must be >= 0 (0: the stage is left out), "
                            f"got {config['episodes']}")


def build_repeats_stages(c: dict[str, dict[str, Any]], derived_seed: Any, seed: int, run: dict[str, Any]) -> list[Stage]:
    """The section's stages. ``run`` holds the pipeline's stage functions for the datasets, the
    trainings and the greeting's closed loop (``tea_data``, ``greeting_data``, ``tea_model``,
    ``greeting_model``, ``greeting_rollout``); ``derived_seed``
    the pipeline's seed of a purpose, so that every dataset and rollout here has seeds of its own."""
    size = "--width {width} --height {height}"
    stages: list[Stage] = []
    for prefix, recipe, n in tea_names():
        data, rollout = c[f"{prefix}_data"], c[f"{prefix}_rollout"]
        if not rollout["episodes"]:
            continue
        data_seed, rollout_seed = derived_seed(seed, f"{prefix}_data"), derived_seed(seed, f"repeats_tea_{recipe}_rollouts")
        stages += [
            Stage(f"{prefix}_data", "repeats", run["tea_data"], data, data_seed,
                  f"tlfd generate tea --recipe {data['recipe']} --order varied --episodes {data['episodes']} "
                  f"--seed {data_seed} {size.format(**data)} --out stages/{prefix}_data/data",
                  estimate_s=17 * data["episodes"]),
            Stage(f"{prefix}_model", "repeats", run["tea_model"], {**c[f"{prefix}_model"], "data": f"{prefix}_data"}, 0,
                  f"tlfd train tea --features --data stages/{prefix}_data/data --out stages/{prefix}_model/model",
                  (f"{prefix}_data",), estimate_s=10 * data["episodes"]),
            Stage(f"{prefix}_rollout", "repeats", _recipe_rollout,
                  {**rollout, "model": f"{prefix}_model", "recipe": data["recipe"]}, rollout_seed,
                  f"tlfd rollout tea --model stages/{prefix}_model/model --observer learned --episodes "
                  f"{rollout['episodes']} --seed {rollout_seed} --out stages/{prefix}_rollout",
                  (f"{prefix}_model",), estimate_s=21 * rollout["episodes"]),
        ]
    for prefix, prompts in greeting_names():
        data, rollout = c[f"{prefix}_data"], c[f"{prefix}_rollout"]
        if not rollout["episodes"]:
            continue
        data_seed, rollout_seed = derived_seed(seed, f"{prefix}_data"), derived_seed(seed, "repeats_greeting_rollouts")
        stages += [
            Stage(f"{prefix}_data", "repeats", run["greeting_data"], data, data_seed,
                  f"tlfd generate greeting --max-prompts {data['max_prompts']} --episodes {data['sessions']} "
                  f"--participants {data['participants']} --seed {data_seed} {size.format(**data)} "
                  f"--out stages/{prefix}_data/data", estimate_s=2.8 * data["sessions"]),
            Stage(f"{prefix}_model", "repeats", run["greeting_model"],
                  {**c[f"{prefix}_model"], "data": f"{prefix}_data"}, 0,
                  f"tlfd train greeting --perception srl --data stages/{prefix}_data/data "
                  f"--out stages/{prefix}_model/model", (f"{prefix}_data",), estimate_s=6 * data["sessions"]),
            Stage(f"{prefix}_rollout", "repeats", run["greeting_rollout"],
                  {**rollout, "observer": "learned", "model": f"{prefix}_model", "width": data["width"],
                   "height": data["height"]}, rollout_seed,
                  f"tlfd rollout greeting --model stages/{prefix}_model/model --episodes {rollout['episodes']} "
                  f"--observer learned --seed {rollout_seed} {size.format(**data)} --out stages/{prefix}_rollout",
                  (f"{prefix}_model",), estimate_s=5.5 * rollout["episodes"]),
        ]
    return stages


# ---------------------------------------------------------------------------------------------
# the recipe closed loop (the datasets, trainings and greeting loops are the pipeline's stages)


def counts_right(episode: dict[str, Any], counts: dict[str, int]) -> bool:
    """Whether a recipe rollout's effects occurred as often as the recipe says, for every sub-task
    the recipe counts (its order aside)."""
    made = episode.get("effect_counts") or {}
    return all(made.get(label, 0) == count for label, count in counts.items())


def _recipe_rollout(context: StageContext) -> dict[str, Any]:
    from execution.rollout import rollout
    from sim.tasks.tea.recipes import load_recipe

    c = context.config
    model = context.upstream[c["model"]].folder / "model"
    recipe = load_recipe(c["recipe"])
    info = rollout("tea", model, c["episodes"], context.folder, seed=context.seed, executor=context.executor,
                   observer="learned", time_limit_s=c["time_limit_s"], report=context.report)
    training = read_json_object(model / "model.json", UserError).get("training", {})
    episodes = info["per_episode"]
    return {"policy": info["policy"], "aggregated": info["aggregated"], "recipe": recipe.name,
            "counts": dict(recipe.counts), "train_episodes": training.get("train_episodes"),
            "counts_right": sum(counts_right(e, recipe.counts) for e in episodes),
            "failures": sorted({e.get("failure") or "" for e in episodes} - {""}),
            "effect_counts": [e.get("effect_counts") for e in episodes]}


# ---------------------------------------------------------------------------------------------
# figures


def repeats_figures(records: dict[str, StageRecord], figure: Any, fraction: Any,
                    table_i_rows: Any) -> list[dict[str, Any]]:
    """The tea part: each recipe x size's closed loop and its counts-right share; the greeting part:
    each prompt count's closed loop, its Table I rows (with the paper's one-prompt rows beside) and
    its rate by when the participant answered."""
    figures = []
    for prefix, recipe, n in tea_names():
        record = records.get(f"{prefix}_rollout")
        if record is None:
            continue
        r = record.results
        a = r["aggregated"]
        total = a["n_episodes"]
        successes = round(a["pc_success"] * total / 100)
        trained = r.get("train_episodes")
        who = f"{recipe}, trained on {trained} demonstrations" if trained is not None else recipe
        figures.append(figure(f"repeats.tea.{recipe}.{n}.closed_loop", "repeats", record,
                              f"tea recipe {who}: closed loop, learned perception, every count right in an allowed "
                              "order", successes / total, fraction(successes, total), data="eval_info.json"))
        figures.append(figure(f"repeats.tea.{recipe}.{n}.counts_right", "repeats", record,
                              f"tea recipe {who}: rollouts whose effect counts are the recipe's (order aside)",
                              r["counts_right"] / total, fraction(r["counts_right"], total), data="eval_info.json"))
    for prefix, prompts in greeting_names():
        record = records.get(f"{prefix}_rollout")
        if record is None:
            continue
        a = record.results["aggregated"]
        total = a["n_episodes"]
        successes = round(a["pc_success"] * total / 100)
        figures.append(figure(f"repeats.greeting.{prompts}prompts.closed_loop", "repeats", record,
                              f"greeting with up to {prompts} prompts: closed loop, {total} unseen participants, "
                              "learned perception", successes / total, fraction(successes, total),
                              data="eval_info.json"))
        figures += table_i_rows(record, f"repeats.greeting.{prompts}prompts",
                                f"greeting with up to {prompts} prompts (ITBN-RM, learned perception)")
        for when, (won, of) in sorted(record.results.get("by_answer", {}).items()):
            answered = {"none": "never", "sd": "after the SD"}.get(when, f"after {when}")  # "after prompt 2"
            figures.append(figure(f"repeats.greeting.{prompts}prompts.answered.{when.replace(' ', '_')}", "repeats",
                                  record, f"greeting with up to {prompts} prompts: participants who answered "
                                  f"{answered}", won / of, fraction(won, of), data="eval_info.json"))
    return figures
