"""``tlfd perturb list [TASK]``: every perturbation axis of a task, what it varies, its ranges per level."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from sim.tasks import tasks

    parser = subparsers.add_parser(
        "perturb", help="the perturbation axes of the tasks (for --perturb)",
        description="The axes that --perturb turns on (tlfd render, generate and rollout): what each varies, its "
                    "modality, where it acts (spec: the scene before compiling; model: the compiled model; frame: "
                    "each camera frame; task: values the task's own code reads) and its ranges at levels 1-3. "
                    "Level 0 is the world without perturbation.")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", parser_class=type(parser))
    actions.required = True
    listing = actions.add_parser("list", help="print every axis of a task (or of every task)",
                                 description="Print every perturbation axis of TASK (default: every task).")
    listing.add_argument("task", nargs="?", choices=sorted(tasks()), help="the task (default: every task)")
    listing.set_defaults(func=run_list)


def run_list(args: argparse.Namespace) -> int:
    from sim.perturb import describe_axes
    from sim.tasks import tasks

    for name in [args.task] if args.task else sorted(tasks()):
        lines = describe_axes(name)
        print("\n".join(lines) if lines else f"{name}: no perturbation axes")
    return 0
