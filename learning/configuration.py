"""What every policy configuration shares: a dataclass saved as ``config.json`` and read back with
its fields' JSON kinds checked at the boundary, so that a wrongly typed field is one line naming it."""

from __future__ import annotations

from dataclasses import asdict, fields
from pathlib import Path
from typing import Any, TypeVar

from formats.atomic import write_json_atomic
from formats.errors import ModelError
from formats.jsonfile import read_json_object

# The JSON kinds of the dataclass's field types (a bool is never a number here).
_FIELD_KINDS: dict[str, type | tuple[type, ...]] = {"int": int, "float": (int, float), "str": str, "dict": dict,
                                                    "list": list, "bool": bool}
_KIND_NAMES = {int: "an integer", (int, float): "a number", str: "a string", dict: "an object", list: "a list",
               bool: "true or false"}

C = TypeVar("C", bound="ConfigFile")


class ConfigFile:
    """A mixin for a policy's configuration dataclass: ``to_dict``, ``from_dict``, ``save``, ``load``."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[C], data: dict[str, Any], source: str = "config") -> C:
        known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ModelError(f"{source}: unknown field(s) {', '.join(unknown)}")
        for name, value in data.items():
            expected = _FIELD_KINDS[str(known[name].type).split("[")[0]]
            if (isinstance(value, bool) and expected is not bool) or not isinstance(value, expected):
                raise ModelError(f"{source}: field '{name}' must be {_KIND_NAMES[expected]}, got {value!r}")
        try:
            return cls(**data)
        except (TypeError, ValueError) as exc:
            raise ModelError(f"{source}: {exc}") from None

    def save(self, path: Path) -> None:
        write_json_atomic(path, self.to_dict())

    @classmethod
    def load(cls: type[C], path: Path) -> C:
        return cls.from_dict(read_json_object(path, ModelError), source=str(path))
