"""``tlfd generate``: synthetic demonstration datasets from the simulator."""

from __future__ import annotations

import argparse

from execution.commands.arguments import (add_executor_arguments, executor_from, non_negative_int, output_dir,
                                          positive_int)


def _common(parser: argparse.ArgumentParser, fps: int, width: int, height: int) -> None:
    parser.add_argument("--episodes", type=positive_int, required=True, help="number of episodes (sessions) to make")
    parser.add_argument("--out", type=output_dir, required=True,
                        help="dataset folder; a rerun with the same options into the same folder completes an interrupted one")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the seed of the whole dataset (default 0)")
    add_executor_arguments(parser, "the dataset is")
    parser.add_argument("--fps", type=positive_int, default=fps, help=f"video frame rate (default {fps})")
    parser.add_argument("--width", type=positive_int, default=width, help=f"video width (default {width})")
    parser.add_argument("--height", type=positive_int, default=height, help=f"video height (default {height})")
    parser.add_argument("--preset", choices=("fast", "full"), default="fast",
                        help="rendering look; recorded in dataset.json (default fast)")


def register(subparsers) -> None:
    from execution.tasks import runtimes
    from sim.tasks import tasks

    parser = subparsers.add_parser("generate", help="generate a demonstration dataset",
                                   description="Generate a synthetic demonstration dataset with exact labels.")
    task_parsers = parser.add_subparsers(dest="task", metavar="TASK", parser_class=type(parser))
    task_parsers.required = True
    known = runtimes()
    for name, task in tasks().items():
        sub = task_parsers.add_parser(name, help=task.description, description=task.description[0].upper()
                                      + task.description[1:] + ", filmed with exact labels.")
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
    metas = task.generate(args.out, args.episodes, seed=args.seed, executor=executor_from(args), fps=args.fps,
                          width=args.width, height=args.height, preset=args.preset, **options)
    line, status = (runtime.generate_summary if runtime is not None else generate_summary)(args.out, metas)
    print(line)
    return status
