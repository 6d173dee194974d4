"""Errors a user can act on; the CLI prints them as one line ``tlfd: error: ...`` and exits 2.

Any other exception is a bug of ours: the CLI keeps its traceback and exits with
:data:`INTERNAL_ERROR_EXIT`.
"""

INTERNAL_ERROR_EXIT = 70  # EX_SOFTWARE of sysexits.h: an internal error, not the user's


class UserError(Exception):
    """An error caused by the user's input (a path, a file, an option), reported in one line."""


class DatasetError(UserError):
    """A dataset on disk is missing, malformed or of an unexpected format or version."""


class ModelError(UserError):
    """A saved model is missing, malformed or of an unexpected format or version."""


class ParameterError(UserError):
    """A bad value of a library function's parameter, named as the function names it
    (``workers must be at least 1, got 0``); a command line names its own option instead
    (:func:`execution.cli.main` maps ``parameter`` to the flag that set it)."""

    def __init__(self, parameter: str, problem: str):
        self.parameter, self.problem = parameter, problem
        super().__init__(f"{parameter} {problem}")

    def named(self, name: str) -> str:
        """The message with the parameter called ``name`` (a command-line flag)."""
        return f"{name} {self.problem}"
