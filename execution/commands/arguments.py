"""Argument types shared by the sub-commands: each refuses a bad value in one line naming the option.

argparse prefixes the message with ``argument --NAME:``, so ``--seed -1`` reads
``tlfd generate tea: error: argument --seed: must be an integer >= 0, got '-1'``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from parallel.executors import EXECUTORS, Executor, make_executor


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (counts, sizes, frame rates, workers)."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds, prompt limits)."""
    return _integer(text, 0)


def output_dir(text: str) -> Path:
    """A folder to write into: it may not exist yet, but must not be a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} exists and is not a folder")
    return path


def add_executor_arguments(parser: argparse.ArgumentParser, outcome: str, jobs: str = "the episodes") -> None:
    """``--workers``, ``--executor`` and ``--address``: where a command's ``jobs`` (episodes, folds,
    cells) run (read back with :func:`executor_from`); ``outcome`` names what stays the same
    whatever runs them."""
    parser.add_argument("--workers", type=positive_int, default=None,
                        help=f"{jobs} run at once; {outcome} the same for any number "
                             "(default 1; with --executor ray, this machine's cores)")
    parser.add_argument("--executor", choices=tuple(EXECUTORS), default="local",
                        help=f"where {jobs} run: local processes, or Ray tasks on this machine or on a "
                             "cluster (pip install 'temporal-lfd[ray]') (default local)")
    parser.add_argument("--address", metavar="ADDR", default=None,
                        help="with --executor ray: an existing Ray cluster (ray://HEAD:10001, or HEAD:6379 from "
                             "one of its nodes); its nodes need the project installed and the output folder "
                             "at the same path")


def executor_asked(args: argparse.Namespace) -> bool:
    """Whether the command line named ``--executor``, ``--workers`` or ``--address`` other than the defaults."""
    return args.executor != "local" or args.workers is not None or args.address is not None


def executor_from(args: argparse.Namespace) -> Executor:
    """The executor that ``--executor``, ``--workers`` and ``--address`` ask for."""
    return make_executor(args.executor, args.workers, args.address)


def add_perturb_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """``--perturb SPEC`` and ``--perturb-file F.json`` (read back with :func:`perturb_from`)."""
    parser.add_argument("--perturb", metavar="SPEC", default=None,
                        help=f"a harder world for {what}: AXIS=LEVEL[,AXIS=LEVEL...] or all=LEVEL (then overrides, "
                             "e.g. all=2,audio_noise=0), levels 0 (as without it, byte for byte) to 3; "
                             "tlfd perturb list TASK names the axes")
    parser.add_argument("--perturb-file", type=Path, metavar="F.json", default=None,
                        help='custom ranges per axis: {"AXIS": {"PARAMETER": [LOW, HIGH]}}; each axis named is on '
                             "with those ranges")


def perturb_from(args: argparse.Namespace, task: str):
    """The :class:`sim.perturb.PerturbSpec` that ``--perturb`` and ``--perturb-file`` ask for (checked)."""
    from sim.perturb import parse_spec

    return parse_spec(task, args.perturb, args.perturb_file)
