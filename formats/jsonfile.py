"""Reading JSON files a user may have edited, with errors that name the file and the line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from formats.errors import UserError


def read_json(path: str | Path, error: type[Exception] = UserError, hint: str = "") -> Any:
    """The JSON in ``path``, or ``error`` naming the file (``hint`` follows a missing file's message)."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such file{f' ({hint})' if hint else ''}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def read_json_object(path: str | Path, error: type[Exception] = UserError, hint: str = "") -> dict[str, Any]:
    """The JSON object in ``path``, or ``error`` naming the file."""
    data = read_json(path, error, hint)
    if not isinstance(data, dict):
        raise error(f"{path}: expected a JSON object")
    return data
