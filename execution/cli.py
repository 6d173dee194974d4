"""The ``tlfd`` command: a thin layer that parses arguments and calls one public function.

Each sub-command lives in a module under :mod:`execution.commands` exposing
``register(subparsers)``; errors a user can act on (:class:`formats.errors.UserError`) end as one
line ``tlfd: error: ...`` and exit status 2 (set ``TLFD_DEBUG=1`` to see the traceback instead);
any other exception is an internal error: its traceback is printed and the exit status is 70.
"""

from __future__ import annotations

import argparse
import importlib
import errno
import os
import sys
import traceback

# OS errors that come from where the user asked us to write, not from a bug of ours.
USER_ERRNOS = frozenset({errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.ENOTDIR,
                         errno.EISDIR, errno.EEXIST})

COMMAND_MODULES = (
    "execution.commands.render",
    "execution.commands.generate",
    "execution.commands.labels",
    "execution.commands.learn",
    "execution.commands.demo",
    "execution.commands.rollout",
    "execution.commands.validate",
    "execution.commands.reproduce",
    "execution.commands.perturb",
    "execution.commands.segment",
    "execution.commands.lerobot",
)


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (with a pointer to ``--help``)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _user_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that are the user's to fix (a bad path, file or option, no OpenGL)."""
    from formats.errors import UserError
    from sim.rendering import RenderingUnavailable

    return (UserError, RenderingUnavailable)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="tlfd",
        description=(
            "temporal-lfd: learn multi-step robot tasks from simulated video demonstrations by "
            "temporal reasoning, and perform them in MuJoCo."
        ),
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineErrorParser)
    subparsers.required = True
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a command whose module is not written yet
                continue
            raise
        module.register(subparsers)
    return parser


# Library parameters whose command-line option is not ``--`` + the parameter with dashes.
OPTION_OF_PARAMETER = {"time_limit_s": "--time-limit", "model_dir": "--model", "data_dir": "--data",
                       "out_dir": "--out", "observations": "--observations", "perception": "--perception"}


def option_name(parameter: str) -> str:
    """The ``tlfd`` option that sets a library function's ``parameter``."""
    return OPTION_OF_PARAMETER.get(parameter, "--" + parameter.replace("_", "-"))


def main(argv: list[str] | None = None) -> int:
    from formats.errors import ParameterError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except _user_errors() as exc:
        if os.environ.get("TLFD_DEBUG"):
            raise
        text = exc.named(option_name(exc.parameter)) if isinstance(exc, ParameterError) else str(exc)
        message = text.splitlines()[0] if text else type(exc).__name__
        print(f"tlfd: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tlfd: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if exc.errno not in USER_ERRNOS or os.environ.get("TLFD_DEBUG"):
            return _internal_error()
        # A folder the user named that cannot be written (read-only, full, a file in the way).
        where = exc.filename if exc.filename is not None else "a file"
        print(f"tlfd: error: {where}: {exc.strerror.lower() if exc.strerror else exc}"
              f"{'' if exc.errno == errno.ENOSPC else ' (choose another --out, or fix its permissions)'}",
              file=sys.stderr)
        return 2
    except Exception:
        return _internal_error()


def _internal_error() -> int:
    """Not the user's mistake: a bug of ours. Keep the traceback for the report."""
    from formats.errors import INTERNAL_ERROR_EXIT

    traceback.print_exc()
    print(f"tlfd: internal error (exit {INTERNAL_ERROR_EXIT}); please report it with the traceback above",
          file=sys.stderr)
    return INTERNAL_ERROR_EXIT


if __name__ == "__main__":
    sys.exit(main())
