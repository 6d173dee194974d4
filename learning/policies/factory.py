"""Choosing a policy class by name: ``tlfd train --policy NAME`` and the ``type`` field of ``config.json``.

A new policy adds a folder ``<name>/`` beside this file with ``configuration_<name>.py`` and
``modeling_<name>.py``, and one line to :data:`POLICY_CLASSES` (or calls :func:`register_policy` from
its own module).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from formats.errors import ModelError, UserError
from formats.jsonfile import read_json_object
from learning.policies.pretrained import PretrainedPolicy

# type -> "module:Class"; imported on first use so that the CLI starts without torch.
POLICY_CLASSES: dict[str, str] = {
    "itbn": "learning.policies.itbn.modeling_itbn:ItbnPolicy",
    "reactive": "learning.policies.reactive.modeling_reactive:ReactivePolicy",
    "drqn": "learning.policies.drqn.modeling_drqn:DrqnPolicy",
    "maxent": "learning.policies.maxent.modeling_maxent:MaxEntFeaturePolicy",
    "bc": "learning.policies.bc.modeling_bc:BcFeaturePolicy",
    "gti": "learning.policies.gti.modeling_gti:GtiPolicy",
}
DEFAULT_POLICY = "itbn"


def register_policy(type_name: str, target: str | type[PretrainedPolicy]) -> None:
    """Make ``type_name`` a policy type: ``target`` is the class or its ``"module:Class"`` path."""
    if isinstance(target, type):
        target = f"{target.__module__}:{target.__qualname__}"
    POLICY_CLASSES[type_name] = target


def policy_class(type_name: str) -> type[PretrainedPolicy]:
    """The policy class registered as ``type_name``."""
    try:
        target = POLICY_CLASSES[type_name]
    except KeyError:
        raise UserError(f"unknown policy type {type_name!r}; known: {', '.join(sorted(POLICY_CLASSES))}") from None
    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


def model_type(model_dir: str | Path) -> str:
    """The ``type`` field of ``model_dir/config.json``."""
    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise ModelError(f"{model_dir}: no such model directory")
    path = model_dir / "config.json"
    config = read_json_object(path, ModelError, hint="train a model with `tlfd train`")
    # A config.json without a type is an ITBN-RM's: the one policy whose models may lack the field.
    type_name = config.get("type", DEFAULT_POLICY)
    if not isinstance(type_name, str) or type_name not in POLICY_CLASSES:
        raise ModelError(f"{path}: field 'type' must be one of {', '.join(sorted(POLICY_CLASSES))}, got {type_name!r}")
    return type_name


def make_policy(model_dir: str | Path, **kwargs: Any) -> PretrainedPolicy:
    """The policy saved in ``model_dir``, of the class its ``config.json`` names."""
    return policy_class(model_type(model_dir)).from_pretrained(Path(model_dir), **kwargs)
