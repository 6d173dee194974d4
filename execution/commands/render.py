"""``tlfd render``: a still image of a scene from one of its cameras."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import add_perturb_arguments, non_negative_int, perturb_from, positive_int



def register(subparsers) -> None:
    from sim.tasks import tasks

    parser = subparsers.add_parser(
        "render",
        help="render a still PNG of a scene",
        description="Render a still PNG of a scene from one of its cameras, offscreen.",
    )
    parser.add_argument("scene", choices=sorted(tasks()), help="which scene to render")
    parser.add_argument("--out", type=Path, required=True, help="the PNG file to write")
    parser.add_argument(
        "--camera",
        help="a camera of the scene (tea: demo, overhead; greeting: head_camera, side); "
        "default: the scene's demonstration camera",
    )
    parser.add_argument("--width", type=positive_int, default=640, help="image width in pixels (default 640)")
    parser.add_argument("--height", type=positive_int, default=480, help="image height in pixels (default 480)")
    parser.add_argument(
        "--seed", type=non_negative_int, default=None,
        help="randomise object placement, lighting and appearance with this seed (default: nominal scene)",
    )
    parser.add_argument(
        "--preset", choices=("fast", "full"), default="full",
        help="full: shadows, reflections, multisampling; fast: none of them (default full)",
    )
    add_perturb_arguments(parser, "the still (drawn from --seed, 0 without it)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from formats.errors import UserError
    from sim.stills import render_still

    if args.out.suffix.lower() != ".png":
        raise UserError(f"--out must name a .png file, got {args.out}")
    path = render_still(args.scene, args.out, camera=args.camera, width=args.width,
                        height=args.height, seed=args.seed, preset=args.preset,
                        perturb=perturb_from(args, args.scene))
    print(path)
    return 0
