"""``tlfd rollout``: run a trained policy in the simulator and report its success (eval_info.json)."""

from __future__ import annotations

import argparse
from pathlib import Path

from execution.commands.arguments import (add_executor_arguments, add_perturb_arguments, executor_from,
                                          non_negative_int, output_dir, perturb_from, positive_int)


def probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text!r}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _common(parser: argparse.ArgumentParser, runtime, observers: tuple[str, ...]) -> None:
    width, height = runtime.rollout_size
    parser.add_argument("--model", type=Path, required=True, help="the model directory written by tlfd train")
    parser.add_argument("--episodes", type=positive_int, required=True, help="number of rollouts")
    parser.add_argument("--out", type=output_dir, required=True, help="folder for eval_info.json (and videos); a rerun into the same folder "
                             "completes an interrupted one")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="the seed of all rollouts (default 0)")
    add_executor_arguments(parser, "the results are")
    parser.add_argument("--observer", choices=observers, default="oracle",
                        help="what classifies each window: oracle and noisy read the simulator's ground truth "
                             "(exactly, or through a confusion matrix), as yardsticks (default oracle)")
    parser.add_argument("--observer-model", type=Path, default=None,
                        help="the model folder of a learned observer")
    parser.add_argument("--confusion", type=Path, default=None,
                        help="JSON confusion matrix {true: {observed: p}} over ROBOT, HUMAN, NULL for the noisy "
                             "observer (default: about 5%% of windows wrong)")
    parser.add_argument("--rerun", type=Path, metavar="PATH.rrd",
                        help="record camera, observations, the policy's decisions and state to a .rrd file")
    parser.add_argument("--video", action="store_true", help="write each episode's camera to OUT/videos/")
    parser.add_argument("--width", type=positive_int, default=None,
                        help=f"camera width (default {width}; a policy that watches the camera: the size it learned from)")
    parser.add_argument("--height", type=positive_int, default=None,
                        help=f"camera height (default {height}; a policy that watches the camera: the size it learned from)")
    parser.add_argument("--frame-drop", type=probability, default=0.0, metavar="P",
                        help="lose each camera frame with probability P before perception sees it (a run-time fault; "
                             "default 0)")
    parser.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                        help="end an episode that has not finished after S simulated seconds (default "
                             f"{runtime.default_time_limit_s:g})")
    for fault, text in runtime.rollout_faults.items():
        parser.add_argument(f"--{fault.replace('_', '-')}", type=probability, default=0.0, metavar="P", help=text)
    parser.add_argument("--action-end", choices=("reported", "observed"), default="reported",
                        help="how the policy learns that its own action ended: reported by the executor, or "
                             "observed in its windows, as TR-LfD's 'observed' mode (default reported; "
                             "window policies only)")
    parser.add_argument("--preset", choices=("fast", "full"), default="fast", help="rendering look (default fast)")
    parser.add_argument("--no-render", dest="render", action="store_false",
                        help="do not film the camera: faster; the oracle and noisy observers read the "
                             "simulator's ground truth, not the frames")


def register(subparsers) -> None:
    from execution.observers import observer_names
    from execution.tasks import runtimes

    parser = subparsers.add_parser(
        "rollout", help="run a trained policy in closed loop in the simulator; report success",
        description="Run closed-loop rollouts: the simulator is filmed, windows are observed, the policy "
                    "decides, the executor performs; writes eval_info.json (pc_success, per-episode actions).")
    task_parsers = parser.add_subparsers(dest="task", metavar="TASK", parser_class=type(parser))
    task_parsers.required = True
    for name, runtime in runtimes().items():
        sub = task_parsers.add_parser(name, help=runtime.rollout_help, description=runtime.rollout_description)
        _common(sub, runtime, observers=observer_names())
        add_perturb_arguments(sub, "the rollouts (each episode draws its values from its seed; eval_info.json "
                                   "holds them)")
        runtime.add_rollout_arguments(sub)
        sub.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from execution.rollout import rollout
    from execution.tasks import get_runtime

    get_runtime(args.task).check_rollout(args)
    faults = {fault: getattr(args, fault) for fault in get_runtime(args.task).rollout_faults}
    perturb = perturb_from(args, args.task)
    if perturb.active:
        faults["perturb"] = perturb
    rollout(args.task, args.model, args.episodes, args.out, seed=args.seed, executor=executor_from(args),
            observer=args.observer, confusion_path=args.confusion, rerun_path=args.rerun, video=args.video,
            width=args.width, height=args.height, preset=args.preset, render=args.render,
            observer_model=args.observer_model, frame_drop=args.frame_drop, time_limit_s=args.time_limit,
            action_end=args.action_end, report=print, **faults)
    return 0
