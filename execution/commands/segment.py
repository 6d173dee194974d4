"""``tlfd segment``: find the sub-task segments of a dataset's demonstrations, with few or no labels."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import non_negative_int, output_dir, positive_int


def register(subparsers) -> None:
    from learning.segmentation.run import SEGMENTERS
    from sim.tasks import tasks

    parser = subparsers.add_parser(
        "segment",
        help="predict every episode's segments (few-shot, label-free or oracle) into a segments folder",
        description="Write predicted segments of every episode of a dataset into a new folder, in the dataset's "
                    "own segments.json shape and rules (OUT/episodes/NNNNNN/segments.json, and OUT/segments.json "
                    "naming the method, the labelled episodes and the dataset's fingerprint), for "
                    "`tlfd train --segments OUT`. A rerun with the same options completes an interrupted one.",
        epilog="Methods: oracle copies the exact labels (the yardstick); few-shot reads the labels of K "
               "demonstrations only (a frame classifier of the skills decoded over time, the person detector's "
               "threshold); label-free reads none "
               "(the person's activity in video and sound, the robot's rest pose between skills; names from "
               "the robot's action log where it acts for itself, else from a skill library of one clip per "
               "skill). See docs/segmentation.md.",
    )
    parser.add_argument("task", choices=sorted(tasks()), help="the task of the dataset")
    parser.add_argument("--data", type=Path, required=True, help="the dataset directory (with dataset.json)")
    parser.add_argument("--out", type=output_dir, required=True,
                        help="the segments folder to write: new, or one this command wrote with the same options")
    parser.add_argument("--method", choices=tuple(SEGMENTERS), default="few-shot",
                        help="how the segments are found (default few-shot)")
    parser.add_argument("--labelled", type=positive_int, default=None, metavar="K",
                        help="few-shot: the number of labelled demonstrations (default 3)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="which successful episodes are labelled (few-shot) or film the skill library "
                             "(label-free): a seeded choice (default 0)")
    parser.add_argument("--score", action="store_true",
                        help="also score the segments against the dataset's own labels (MoF, Edit, F1@{10,25,50}, "
                             "with 95%% bootstrap intervals) into OUT/scores.json, leaving out the episodes whose "
                             "labels the method read")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from learning.segmentation.evaluate import score_folder
    from learning.segmentation.run import segment_dataset

    if args.out.resolve() == args.data.resolve():
        from formats.errors import UserError

        raise UserError(f"--out {args.out}: a segments folder of its own, not the dataset's folder")
    segment_dataset(args.task, args.data, args.out, method=args.method, labelled=args.labelled, seed=args.seed,
                    report=print)
    if args.score:
        result = score_folder(args.task, args.data, args.out, seed=args.seed)
        named, matched = result["named"], result["hungarian"]
        print(f"scored {named['episodes']} episodes ({' | '.join('+'.join(s) for s in result['streams'])}): "
              + ", ".join(f"{k} {named[k]:.1f}" for k in ("f1@10", "f1@25", "f1@50", "edit", "mof"))
              + f"; Hungarian-matched MoF {matched['mof']:.1f}, F1@50 {matched['f1@50']:.1f} "
              f"-> {args.out / 'scores.json'}")
    return 0
