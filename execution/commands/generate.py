"""``tlfd generate``: synthetic demonstration datasets from the simulator."""

from __future__ import annotations

import argparse

from execution.commands.arguments import (add_executor_arguments, add_perturb_arguments, executor_from,
                                          non_negative_int, output_dir, perturb_from, positive_int)
from formats.dataset import ATTEMPTS_PER_SUCCESSFUL


EXIT_STATUSES = (
    "Failed demonstrations are part of the dataset (meta.json's success false; dataset.json's failed_episodes) "
    "and are counted in the summary line. Exit status: 0 when the dataset asked for is written, failed "
    "demonstrations included; 1 when --successful N was asked and fewer than N had succeeded after "
    f"{ATTEMPTS_PER_SUCCESSFUL} N demonstrations (the dataset holds what was made); 2 on a bad option or "
    "folder (one line); 130 when interrupted (a rerun completes it)."
)


def _common(parser: argparse.ArgumentParser, fps: int, width: int, height: int) -> None:
    count = parser.add_mutually_exclusive_group(required=True)
    count.add_argument("--episodes", type=positive_int, help="number of episodes (sessions) to make, failed ones included")
    count.add_argument("--successful", type=positive_int, metavar="N",
                       help="make as many episodes as it takes for N to succeed: the first episodes of the seed "
                            f"that hold N successful ones (at most {ATTEMPTS_PER_SUCCESSFUL} N)")
    parser.add_argument("--out", type=output_dir, required=True,
                        help="dataset folder; a rerun with the same options into the same folder completes an interrupted one")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the seed of the whole dataset (default 0)")
    add_executor_arguments(parser, "the dataset is")
    parser.add_argument("--fps", type=positive_int, default=fps, help=f"video frame rate (default {fps})")
    parser.add_argument("--width", type=positive_int, default=width, help=f"video width (default {width})")
    parser.add_argument("--height", type=positive_int, default=height, help=f"video height (default {height})")
    parser.add_argument("--preset", choices=("fast", "full"), default="fast",
                        help="rendering look; recorded in dataset.json (default fast)")
    add_perturb_arguments(parser, "the demonstrations (dataset.json records the spec, each meta.json the values "
                                  "drawn; a rerun must ask for the same)")


def register(subparsers) -> None:
    from execution.tasks import runtimes
    from sim.tasks import tasks

    parser = subparsers.add_parser("generate", help="generate a demonstration dataset",
                                   description="Generate a synthetic demonstration dataset with exact labels.",
                                   epilog=EXIT_STATUSES)
    task_parsers = parser.add_subparsers(dest="task", metavar="TASK", parser_class=type(parser))
    task_parsers.required = True
    known = runtimes()
    for name, task in tasks().items():
        sub = task_parsers.add_parser(name, help=task.description, description=task.description[0].upper()
                                      + task.description[1:] + ", filmed with exact labels.", epilog=EXIT_STATUSES)
        _common(sub, fps=task.fps, width=task.size[0], height=task.size[1])
        if name in known:
            known[name].add_generate_arguments(sub)
        sub.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from execution.tasks import runtimes
    from execution.tasks.base import generate_summary
    from sim.tasks import get_task

    task = get_task(args.task)
    runtime = runtimes().get(args.task)
    options = runtime.generate_options(args) if runtime is not None else {}
    if args.successful is not None:
        options["successful"] = True
    perturb = perturb_from(args, args.task)
    if perturb.active:
        options["perturb"] = perturb
    metas = task.generate(args.out, args.successful or args.episodes, seed=args.seed, executor=executor_from(args),
                          fps=args.fps, width=args.width, height=args.height, preset=args.preset, **options)
    line, status = (runtime.generate_summary if runtime is not None else generate_summary)(args.out, metas)
    print(line)
    return status
