"""Errors a user can act on (declared once in :mod:`formats.errors`), as the learning package raises them."""

from formats.errors import DatasetError, ModelError, UserError

__all__ = ["DatasetError", "ModelError", "UserError"]
