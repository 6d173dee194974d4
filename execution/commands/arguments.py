"""Argument types shared by the sub-commands: each refuses a bad value in one line naming the option.

argparse prefixes the message with ``argument --NAME:``, so ``--seed -1`` reads
``tlfd generate tea: error: argument --seed: must be an integer >= 0, got '-1'``.
"""

from __future__ import annotations

import argparse
from pathlib import Path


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
