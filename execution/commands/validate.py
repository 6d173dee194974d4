"""``tlfd validate DIR``: every problem of a dataset or a model folder, or a one-line summary."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "validate", help="check a dataset or a model folder; list every problem",
        description="Check a dataset (labels against the task's rules, times against durations and frame "
                    "counts, media files against meta.json, failed demonstrations by the same rules as the "
                    "others) or a model folder (its schema, waits and network). "
                    "Exit 0 and a one-line summary when valid; otherwise every problem, one a line, and exit 1.")
    parser.add_argument("path", type=Path, metavar="DIR", help="a dataset folder (dataset.json) or a model folder")
    parser.add_argument("--decode", action="store_true",
                        help="decode every video frame (default: count each video's frames from its packets)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from formats.errors import UserError

    root: Path = args.path
    if (root / "dataset.json").exists():
        return _dataset(root, args.decode)
    if (root / "config.json").exists():
        return _model(root)
    raise UserError(f"{root}: neither a dataset (no dataset.json) nor a model folder (no config.json)")


def _report(problems: list[str]) -> int:
    for problem in problems:
        print(problem)
    print(f"{len(problems)} problem{'s' if len(problems) != 1 else ''} found")
    return 1


def _dataset(root: Path, decode: bool) -> int:
    from formats.dataset import inspect_dataset
    from sim.perturb import check_dataset

    dataset, problems = inspect_dataset(root, media="decode" if decode else "headers")
    problems = problems + check_dataset(root)
    if problems or dataset is None:
        return _report(problems)
    frames = sum(int(e.meta.get("frames", 0)) for e in dataset.episodes)
    groups = len({e.group for e in dataset.episodes}) if dataset.group_by else len(dataset.episodes)
    print(f"{root}: a valid {dataset.task} dataset: {len(dataset.episodes)} episodes, {frames:,} frames, "
          f"{groups} {dataset.group_by or 'episode'} group(s), {sum(not e.success for e in dataset.episodes)} failed")
    return 0


def _model(root: Path) -> int:
    from learning.policies.factory import make_policy, model_type, policy_class

    type_name = model_type(root)
    problems = policy_class(type_name).check(root)
    if problems:
        return _report(problems)
    policy = make_policy(root)
    print(f"{root}: a valid {type_name} model for task {policy.task}, trained on "
          f"{policy.training.get('train_episodes')} episodes at {policy.fps:g} fps")
    return 0
