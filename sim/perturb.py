"""Perturbations: a harder world on demand (``--perturb``), declared per task as axes with levels.

An :class:`Axis` is one thing that varies (the lighting, the camera's pose, the image noise, the
participant's response latency), with a :class:`Range` per parameter at each level 1 to 3. Level 0
is the world as it is without perturbation, byte for byte: no value is drawn and no model, frame
or sound is touched. Level 1 is about robosuite's domain-randomisation defaults; level 2 a harder
world; level 3 a world where a person would still do the task but a camera-trained model should
struggle. A task declares its axes in its own package (``TaskDefinition.perturbations``, a
``"module:NAME"`` path to a tuple of axes); a new axis is a new entry there, not a branch here.

A :class:`PerturbSpec` says which axes are on at which level (``AXIS=LEVEL[,AXIS=LEVEL...]`` or
``all=LEVEL`` with overrides after it), optionally with custom ranges from a JSON file
(``--perturb-file``: ``{"AXIS": {"PARAMETER": [LOW, HIGH], ...}, ...}``; an axis named there is on
with those ranges). :func:`sample` draws one episode's values (a :class:`Perturbation`) from the
episode's seed: each axis from a generator of its own, keyed by its name, so that turning one axis
on or off never changes what another draws, and no draw touches the generators the task already
uses (its layout and behaviour stay what they are without perturbation).

Where each axis acts (its ``stage``):

- ``spec``: the scene before it is compiled (geometry: sizes, distractors, occluders; lights added);
- ``model``: the compiled model (colours, lights, camera, friction, mass);
- ``frame``: each rendered RGB frame (the camera's noise, blur and compression);
- ``task``: values the task's own code reads (:meth:`Perturbation.value`): the demonstrator's
  timing, the participant's latency, the room's acoustics (a sound track is made as the session
  runs, so the task's sound code applies them where each sound is made).

dm_control's ``composer.variation`` is the library made for this, but dm-control >= 1.0.52 needs
mujoco >= 4.0.1, which changes the tea physics this project's datasets were made with (measured
when the dm_env environments were added, CHANGELOG); the draws here are numpy Generator calls
(uniform, integer and choice), the edits MjSpec and MjModel writes.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formats.errors import UserError

LEVELS = (0, 1, 2, 3)
STAGES = ("spec", "model", "frame", "task")
MODALITIES = ("vision", "audio", "physics", "behaviour")
PERTURB_KEY = 0x9E27  # the spawn-key element of every perturbation generator (no task uses it)


@dataclass(frozen=True)
class Range:
    """One parameter of an axis: its value without perturbation and its (low, high) at levels 1-3."""

    neutral: float
    levels: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    unit: str = ""
    integer: bool = False

    def __post_init__(self) -> None:
        if len(self.levels) != 3 or any(low > high for low, high in self.levels):
            raise ValueError(f"a range needs (low, high) with low <= high at levels 1, 2 and 3, got {self.levels}")

    def draw(self, bounds: tuple[float, float], rng: np.random.Generator) -> float | int:
        low, high = bounds
        if self.integer:
            return int(rng.integers(int(low), int(high) + 1))
        return float(rng.uniform(low, high))

    def describe(self, bounds: tuple[float, float]) -> str:
        low, high = bounds
        text = f"{int(low)}..{int(high)}" if self.integer else f"{low:g}..{high:g}"
        return f"{text}{' ' + self.unit if self.unit else ''}"


Values = dict[str, Any]


@dataclass(frozen=True)
class Axis:
    """One perturbation axis of a task: what it varies, where it acts and its ranges per level.

    ``apply`` acts at ``stage``: ``spec`` and ``model``: ``apply(spec_or_model, values)``;
    ``frame``: ``apply(image, values, frame_index) -> image``; ``task``: none (the task reads
    :meth:`Perturbation.value`).
    ``draw``, when given, replaces the plain draw of each range: ``draw(bounds, rng) -> values``
    (for values with structure, such as where each distractor stands). ``seed_key``, when given,
    adds one more draw after the ranges': an integer seed under that key, for an axis whose
    effect draws its own noise (per frame, per sound) deterministically.
    """

    name: str
    modality: str
    stage: str
    varies: str
    ranges: Mapping[str, Range]
    apply: Callable[..., Any] | None = None
    draw: Callable[[dict[str, tuple[float, float]], np.random.Generator], Values] | None = None
    seed_key: str = ""

    def __post_init__(self) -> None:
        if self.stage not in STAGES or self.modality not in MODALITIES:
            raise ValueError(f"axis {self.name}: stage {self.stage!r} of {STAGES}, modality {self.modality!r} of {MODALITIES}")
        if (self.apply is None) != (self.stage == "task"):
            raise ValueError(f"axis {self.name}: a {self.stage} axis {'needs' if self.stage != 'task' else 'takes no'} apply")

    def bounds(self, level: int) -> dict[str, tuple[float, float]]:
        return {name: r.levels[level - 1] for name, r in self.ranges.items()}

    def sample(self, bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
        if self.draw is not None:
            return self.draw(bounds, rng)
        values: Values = {name: self.ranges[name].draw(bounds[name], rng) for name in self.ranges}
        if self.seed_key:
            values[self.seed_key] = int(rng.integers(2**31))
        return values


@dataclass(frozen=True)
class PerturbSpec:
    """Which axes are on, at which level, with which custom ranges; empty is no perturbation."""

    levels: Mapping[str, int] = field(default_factory=dict)  # only axes above level 0
    custom: Mapping[str, Mapping[str, tuple[float, float]]] = field(default_factory=dict)
    text: str = ""

    @property
    def active(self) -> bool:
        return bool(self.levels) or bool(self.custom)

    def bounds(self, axis: Axis) -> dict[str, tuple[float, float]] | None:
        """The ranges ``axis`` draws from under this spec, or None when it is off."""
        level = self.levels.get(axis.name, 0)
        if level == 0 and axis.name not in self.custom:
            return None
        bounds = axis.bounds(level) if level else {n: (r.neutral, r.neutral) for n, r in axis.ranges.items()}
        bounds.update(self.custom.get(axis.name, {}))
        return bounds

    def to_json(self) -> dict[str, Any]:
        """As ``dataset.json`` records it (only when active): the text, each axis's level and ranges."""
        return {"spec": self.text, "levels": dict(sorted(self.levels.items())),
                "custom": {a: {p: list(b) for p, b in sorted(r.items())} for a, r in sorted(self.custom.items())}}


NO_PERTURBATION_SPEC = PerturbSpec()


def task_axes(task: str) -> tuple[Axis, ...]:
    """The perturbation axes ``task`` declares (none for a task that declares none)."""
    from sim.tasks import _resolve, get_task

    definition = get_task(task)
    return tuple(_resolve(definition.perturbations)) if definition.perturbations else ()


def _level(text: str, where: str) -> int:
    try:
        level = int(text)
    except ValueError:
        raise UserError(f"--perturb {where}: the level must be an integer 0-3, got {text!r}") from None
    if level not in LEVELS:
        raise UserError(f"--perturb {where}: the level must be 0-3, got {level}")
    return level


def parse_spec(task: str, text: str | None, file: str | Path | None = None) -> PerturbSpec:
    """``--perturb TEXT`` and ``--perturb-file FILE`` for ``task``, checked; a UserError names what is wrong."""
    axes = {axis.name: axis for axis in task_axes(task)}
    levels: dict[str, int] = {}
    parts = [p.strip() for p in text.split(",")] if text else []
    for index, part in enumerate(parts):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UserError(f"--perturb: {part!r} is not AXIS=LEVEL (the form is AXIS=LEVEL[,AXIS=LEVEL...] or all=LEVEL)")
        if name == "all":
            if index != 0:
                raise UserError("--perturb: all=LEVEL comes first, the axes it overrides after it")
            level = _level(value, "all")
            levels = dict.fromkeys(axes, level)
            continue
        if name not in axes:
            raise UserError(f"--perturb: unknown axis {name!r} for {task}; expected one of "
                            f"{', '.join(sorted(axes)) or '(none: this task declares no axes)'} or all")
        levels[name] = _level(value, name)
    custom = _read_custom(axes, task, file) if file is not None else {}
    levels = {name: level for name, level in levels.items() if level}
    canonical = ",".join(f"{name}={level}" for name, level in sorted(levels.items()))
    if custom:
        canonical += ("," if canonical else "") + f"file={Path(file).name}"
    return PerturbSpec(levels, custom, canonical)


def _read_custom(axes: dict[str, Axis], task: str, file: str | Path) -> dict[str, dict[str, tuple[float, float]]]:
    from formats.jsonfile import read_json_object

    path = Path(file)
    if not path.is_file():
        raise UserError(f"--perturb-file {path}: no such file")
    raw = read_json_object(path)
    custom: dict[str, dict[str, tuple[float, float]]] = {}
    for name, ranges in raw.items():
        if name not in axes:
            raise UserError(f"{path}: unknown axis {name!r} for {task}; expected one of {', '.join(sorted(axes))}")
        if not isinstance(ranges, dict) or not ranges:
            raise UserError(f"{path}: {name} must be an object of PARAMETER: [LOW, HIGH]")
        custom[name] = {}
        for parameter, bounds in ranges.items():
            where = f"{path}: {name}.{parameter}"
            if parameter not in axes[name].ranges:
                raise UserError(f"{where}: unknown parameter; {name} has {', '.join(sorted(axes[name].ranges))}")
            if (not isinstance(bounds, list) or len(bounds) != 2
                    or not all(isinstance(b, (int, float)) and not isinstance(b, bool) and np.isfinite(b) for b in bounds)):
                raise UserError(f"{where}: must be [LOW, HIGH], two finite numbers, got {json.dumps(bounds)}")
            low, high = float(bounds[0]), float(bounds[1])
            if low > high:
                raise UserError(f"{where}: LOW {low:g} is above HIGH {high:g}")
            widest = axes[name].ranges[parameter].levels[2]
            span = max(widest[1] - widest[0], abs(widest[0]), abs(widest[1]), 1.0)
            if low < widest[0] - 2 * span or high > widest[1] + 2 * span:
                raise UserError(f"{where}: [{low:g}, {high:g}] is far outside level 3's "
                                f"{axes[name].ranges[parameter].describe(widest)}; the world would break")
            custom[name][parameter] = (low, high)
    return custom


def axis_rng(seed_seq: np.random.SeedSequence, axis: str) -> np.random.Generator:
    """The generator of ``axis`` in an episode: a child of the episode's seed that no task draws from."""
    key = (*seed_seq.spawn_key, PERTURB_KEY, zlib.crc32(axis.encode()))
    return np.random.default_rng(np.random.SeedSequence(seed_seq.entropy, spawn_key=key))


@dataclass(frozen=True)
class Perturbation:
    """One episode's perturbation: the axes that are on and the values drawn for each."""

    axes: tuple[Axis, ...] = ()
    values: Mapping[str, Values] = field(default_factory=dict)
    spec: PerturbSpec = NO_PERTURBATION_SPEC

    @property
    def active(self) -> bool:
        return bool(self.axes)

    def _at(self, stage: str) -> list[Axis]:
        return [axis for axis in self.axes if axis.stage == stage]

    def edit_spec(self, spec: Any) -> None:
        """Change the scene before it is compiled (geometry)."""
        for axis in self._at("spec"):
            axis.apply(spec, self.values[axis.name])

    def edit_model(self, model: Any) -> None:
        """Change the compiled model (colours, lights, camera, dynamics)."""
        for axis in self._at("model"):
            axis.apply(model, self.values[axis.name])

    def frame(self, image: np.ndarray, index: int) -> np.ndarray:
        """The camera's frame ``index`` as the perturbed sensor delivers it."""
        for axis in self._at("frame"):
            image = axis.apply(image, self.values[axis.name], index)
        return image

    def value(self, axis: str, parameter: str, default: float) -> Any:
        """A value the task's code reads (``default``, the task's own, when the axis is off)."""
        return self.values.get(axis, {}).get(parameter, default)

    def to_json(self) -> dict[str, Any]:
        """The ``perturbation`` block of an episode's ``meta.json`` (and a rollout's episode record)."""
        return {"spec": self.spec.text, "levels": {a.name: self.spec.levels.get(a.name, "custom") for a in self.axes},
                "values": json.loads(json.dumps({a.name: self.values[a.name] for a in self.axes}))}


NO_PERTURBATION = Perturbation()


def sample(task: str, spec: PerturbSpec, seed_seq: np.random.SeedSequence) -> Perturbation:
    """Draw one episode's perturbation from its seed (nothing is drawn when ``spec`` is empty)."""
    if not spec.active:
        return NO_PERTURBATION
    axes, values = [], {}
    for axis in task_axes(task):
        bounds = spec.bounds(axis)
        if bounds is None:
            continue
        axes.append(axis)
        values[axis.name] = axis.sample(bounds, axis_rng(seed_seq, axis.name))
    return Perturbation(tuple(axes), values, spec)


def check_block(block: Any, levels: Mapping[str, Any], axes: Mapping[str, Axis]) -> list[str]:
    """What is wrong with an episode's ``perturbation`` block against its dataset's levels ([] if nothing)."""
    if not isinstance(block, dict) or not isinstance(block.get("values"), dict) or not isinstance(block.get("levels"), dict):
        return ["perturbation must be an object with levels and values"]
    problems = []
    wanted = {name for name in levels} | set(block["levels"])
    for name in sorted(wanted):
        if name not in axes:
            problems.append(f"perturbation: unknown axis {name!r}")
            continue
        if name not in block["values"]:
            problems.append(f"perturbation: {name} has no values")
            continue
        level = levels.get(name)
        drawn = block["values"][name]
        if not isinstance(drawn, dict):
            problems.append(f"perturbation: {name}'s values must be an object")
            continue
        if not isinstance(level, int):
            continue  # custom ranges (--perturb-file): recorded, not checked against a level
        for parameter, r in axes[name].ranges.items():
            if parameter not in drawn and axes[name].draw is not None:
                continue  # an axis with its own draw records what it drew, not every range
            value = drawn.get(parameter)
            low, high = r.levels[level - 1]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low - 1e-9 <= value <= high + 1e-9:
                problems.append(f"perturbation: {name}.{parameter} {value!r} outside level {level}'s {r.describe((low, high))}")
    return problems


def check_dataset(root: str | Path) -> list[str]:
    """What is wrong with the perturbation records of the dataset at ``root`` (``tlfd validate``):
    ``dataset.json``'s ``perturb`` against the task's axes, and each episode's ``perturbation``
    block against it (present exactly when the dataset is perturbed; values inside their level's ranges)."""
    root = Path(root)
    try:
        header = json.loads((root / "dataset.json").read_text())
    except (OSError, ValueError):
        return []  # the dataset check reports an unreadable dataset.json
    recorded = header.get("perturb") if isinstance(header, dict) else None
    try:
        axes = {axis.name: axis for axis in task_axes(str(header.get("task", "")))}
    except (UserError, AttributeError):
        return []  # an unknown task: the dataset check says so
    problems = []
    if recorded is not None:
        levels = recorded.get("levels") if isinstance(recorded, dict) else None
        if not isinstance(levels, dict) or not all(isinstance(v, int) and v in LEVELS[1:] for v in levels.values()):
            return [f"{root / 'dataset.json'}: perturb.levels must map axes to levels 1-3"]
        problems += [f"{root / 'dataset.json'}: perturb: unknown axis {name!r}" for name in levels if name not in axes]
    for meta_path in sorted((root / "episodes").glob("[0-9]*/meta.json")):
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError):
            continue  # the dataset check reports an unreadable meta.json
        block = meta.get("perturbation") if isinstance(meta, dict) else None
        if recorded is None:
            if block is not None:
                problems.append(f"{meta_path}: a perturbation block in a dataset made without --perturb")
            continue
        if block is None:
            problems.append(f"{meta_path}: no perturbation block, though dataset.json records --perturb {recorded.get('spec')}")
            continue
        problems += [f"{meta_path}: {p}" for p in check_block(block, recorded.get("levels", {}), axes)]
    return problems


def describe_axes(task: str) -> list[str]:
    """``tlfd perturb list``'s lines for ``task``: each axis, its modality, stage and ranges per level."""
    lines = []
    for axis in task_axes(task):
        lines.append(f"{task} {axis.name} [{axis.modality}, {axis.stage}]: {axis.varies}")
        for parameter, r in axis.ranges.items():
            ranges = "; ".join(f"{level}: {r.describe(r.levels[level - 1])}" for level in (1, 2, 3))
            neutral = f"{int(r.neutral)}" if r.integer else f"{r.neutral:g}"
            lines.append(f"    {parameter}: 0: {neutral}; {ranges}")
    return lines
