"""``tlfd export lerobot DATA OUT`` and ``tlfd import lerobot IN DATA``: our datasets to and from LeRobot v3.0."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import output_dir


def _format_command(subparsers, name: str, help: str, description: str):
    """``tlfd NAME FORMAT ...``: a command whose sub-command names the other project's format."""
    parser = subparsers.add_parser(name, help=help, description=description)
    formats = parser.add_subparsers(dest="format", metavar="FORMAT", parser_class=type(parser))
    formats.required = True
    return formats


def register(subparsers) -> None:
    formats = _format_command(subparsers, "export", "write a dataset in another project's format",
                              "Write a dataset in another project's format.")
    sub = formats.add_parser(
        "lerobot", help="a LeRobot v3.0 dataset: video, robot states and actions, SARM sub-task columns",
        description="Write DATA as a LeRobot v3.0 dataset at OUT: the camera as a video feature (each "
                    "episode's video copied into a file of its own, not re-encoded), observation.state, observation.velocity, action (and observation.ee_pose for "
                    "tea), the task, the sub-tasks as SARM's episode columns and a per-frame subtask_index. "
                    "Depth, where every episode has it, becomes observation.images.depth (8 bits over 0-4080 mm, "
                    "16 mm a level), and its lossless depth.npz goes beside, as the sound does (LeRobot has no "
                    "audio feature). A dataset without states "
                    "(version 2) exports video and sub-tasks only. Needs pip install 'temporal-lfd[lerobot]'.")
    sub.add_argument("data", type=Path, metavar="DATA", help="the dataset folder")
    sub.add_argument("out", type=output_dir, metavar="OUT", help="the LeRobot dataset folder to write")
    sub.add_argument("--repo-id", metavar="NAME", default=None,
                     help="the repo id to load it by, LeRobotDataset(NAME, root=OUT) (default tlfd/TASK)")
    sub.add_argument("--overwrite", action="store_true", help="replace a LeRobot dataset already at OUT")
    sub.set_defaults(func=run_export)

    formats = _format_command(subparsers, "import", "read a dataset of another project's format",
                              "Read a dataset of another project's format into ours.")
    sub = formats.add_parser(
        "lerobot", help="a LeRobot v3.0 dataset whose episodes carry SARM sub-task columns",
        description="Write the LeRobot v3.0 dataset IN, whose episodes carry SARM sub-task columns "
                    "(sparse_subtask_names, _start_times, _end_times), as our dataset DATA: one camera's video "
                    "(copied, or cut by remuxing where a file holds several episodes), the sub-tasks as segments, and states where IN has observation.state, "
                    "observation.velocity and action. An export of ours comes back as it was.")
    sub.add_argument("source", type=Path, metavar="IN", help="the LeRobot dataset folder (meta/info.json)")
    sub.add_argument("data", type=output_dir, metavar="DATA", help="the dataset folder to write (new or empty)")
    sub.add_argument("--camera", metavar="KEY", default=None,
                     help="the video feature that becomes video.mp4 (default: ours for an export of ours, "
                          "else the first)")
    sub.add_argument("--task", metavar="NAME", default=None, help="the task's name (default: IN's folder name)")
    sub.set_defaults(func=run_import)


def run_export(args: argparse.Namespace) -> int:
    import functools

    from formats.lerobot import export_lerobot
    from sim.video import write_video

    summary = export_lerobot(args.data, args.out, repo_id=args.repo_id, overwrite=args.overwrite,
                             encode_video=functools.partial(write_video, crf=0))
    if not summary.states:
        print(f"{args.data}: no per-frame states (a version 2 dataset): exported video and sub-tasks only")
    print(f"{summary.out}: a LeRobot v3.0 dataset of {summary.episodes} episodes, {summary.frames:,} frames "
          f"({', '.join(summary.video_keys)})")
    return 0


def run_import(args: argparse.Namespace) -> int:
    from formats.lerobot import import_lerobot

    summary = import_lerobot(args.source, args.data, camera=args.camera, task=args.task)
    print(f"{summary.out}: {summary.episodes} episodes, {summary.frames:,} frames"
          f"{'' if summary.states else ' (no states: IN has no observation.state, observation.velocity and action)'}")
    return 0
