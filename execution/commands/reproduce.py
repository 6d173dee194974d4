"""``tlfd reproduce``: every section's datasets, models, evaluations, rollouts and benchmarks, cached by stage."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import (add_executor_arguments, executor_from, non_negative_int, output_dir,
                                         positive_int)


def register(subparsers) -> None:
    from execution.reproduce.pipeline import DEFAULT_SECTIONS, SECTIONS

    parser = subparsers.add_parser(
        "reproduce", help="regenerate the papers' tables and figures from fresh seeds, beside the published numbers",
        description="Run the stages (generate, train, evaluate, roll out, benchmark) of every section, or of "
                    "--only SECTION, each cached by a hash of the code, its config, its seed and its upstream "
                    "stages; write OUT/REPORT.md, OUT/results.json and OUT/plots/.")
    parser.add_argument("--out", type=output_dir, required=True,
                        help="the output folder; a rerun into it runs only the stages whose inputs changed")
    parser.add_argument("--quick", action="store_true", help="smaller counts (the report states them)")
    parser.add_argument("--only", nargs="+", metavar="NAME", default=None,
                        help=f"run only these sections and their upstream stages ({', '.join(SECTIONS)}; "
                             f"default: {' '.join(DEFAULT_SECTIONS)}: stress and repeats run only when named)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="the seed every dataset's and rollout's own seed is derived from (default 0)")
    parser.add_argument("--seeds", type=positive_int, default=1, metavar="K",
                        help="run the sections once per seed, --seed to --seed+K-1, into OUT/seed-<s>/ (each an "
                             "ordinary output folder), then write every figure's value per seed, mean and range "
                             "to OUT/SEEDS.md and OUT/seeds.json (default 1: one seed, straight into OUT)")
    add_executor_arguments(parser, "the results are", jobs="the stages' episodes, folds and sweep cells")
    parser.add_argument("--config", type=Path, default=None,
                        help="a JSON file {stage: {field: value}} of counts over the defaults (or --quick's)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from execution.reproduce.run import reproduce

    argv = [f"--out {args.out}"] + (["--quick"] if args.quick else []) \
        + ([f"--only {' '.join(args.only)}"] if args.only else []) \
        + [f"--seed {args.seed}"] + ([f"--workers {args.workers}"] if args.workers is not None else []) \
        + ([f"--executor {args.executor}"] if args.executor != "local" else []) \
        + ([f"--address {args.address}"] if args.address else []) + ([f"--config {args.config}"] if args.config else [])
    if args.seeds > 1:
        from execution.reproduce.multiseed import reproduce_seeds

        # Each seed's folder records the command that reproduces it alone: its own --out and --seed.
        rest = [a for a in argv if not a.startswith(("--out ", "--seed "))]
        reproduce_seeds(args.out, args.seeds, seed=args.seed, quick=args.quick, only=args.only,
                        executor=executor_from(args), config_path=args.config, argv=rest)
        return 0
    reproduce(args.out, quick=args.quick, only=args.only, seed=args.seed, executor=executor_from(args),
              config_path=args.config, argv=argv)
    return 0
