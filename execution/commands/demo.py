"""``tlfd demo``: the main job end to end on a small default (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import non_negative_int, output_dir, positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the whole pipeline end to end on a small default",
        description=(
            "For every task: render the scene, generate a few demonstrations, learn a policy that perceives "
            "from the rendered camera, roll it out in closed loop beside the oracle observer (the yardstick); "
            "writes stills, datasets, models, eval_info.json, .rrd recordings and MP4s into --out."
        ),
    )
    parser.add_argument("--out", type=output_dir, default=Path("out/demo"), help="output folder (default out/demo)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed of everything (default 0)")
    parser.add_argument("--workers", type=positive_int, default=2, help="parallel processes (default 2)")
    parser.add_argument("--quick", action="store_true",
                        help="the oracle observer only: no perception is trained (a few minutes less)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from execution.demo import run_demo

    run_demo(args.out, seed=args.seed, workers=args.workers, sees=not args.quick)
    return 0
