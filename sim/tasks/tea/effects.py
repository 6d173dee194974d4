"""The tea task's visible effects and the task state read from the simulator.

Every effect follows a physical condition of the simulation, never what a script says it did:

- oven: the knob's hinge angle above :attr:`EffectParameters.knob_on` switches it on (indicator
  and plate light up), below :attr:`EffectParameters.knob_off` off again;
- water / milk: while the pitcher (the milk jug) is tilted past :attr:`EffectParameters.pour_tilt`
  with its spout down and its lip over the cup's opening, the cup's liquid rises at a fixed rate
  (a stream is drawn from the lip), until the vessel is empty; milk blends the liquid's colour;
- teabag: the teabag body's origin inside the cup's inner volume (the tea then steeps, browning
  the liquid);
- sugar: the spoon's head dipped into the sugar bowl loads it (sugar shows on the spoon); a loaded
  head over the cup's opening, tipped past :attr:`EffectParameters.spoon_tip`, drops it in;
- stir: the spoon's head inside the cup; the angle it sweeps about the cup's axis accumulates, and
  :attr:`EffectParameters.stir_revolutions` turns make the stir;
- oven off: the knob back below the off angle after the oven was on.

:meth:`TeaEffects.task_state` latches: a sub-task, once done, stays done (the timeline gives the
first time its effect held). :meth:`TeaEffects.occurrences` counts, for the recipes that repeat a
sub-task (:mod:`sim.tasks.tea.recipes`): each spoonful of sugar dropped into the cup is one
``add_sugar``, each bout of the spoon in the cup that sweeps :attr:`EffectParameters.stir_revolutions`
turns is one ``stir`` (a bout ends when the spoon's head leaves the cup, above its rim or beside
it); every other sub-task occurs once, when it latches.

With the object-size perturbation the tea things are ``scale`` times their size (one scale for
all, the teabag's never above 1: :mod:`sim.tasks.tea.perturbations`): the points above sit ``scale`` times as
far out in their bodies, and what is read in the cup's or the bowl's frame is divided by ``scale``
before it meets the thresholds, so the effects, their thresholds and the state (liquid heights in the nominal
cup's metres) are those of the nominal things.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim.tasks.tea.scene import (
    CUP_INNER_BOTTOM,
    CUP_INNER_RADIUS,
    CUP_MAX_LIQUID_HEIGHT,
    CUP_RIM_HEIGHT,
    CUP_SUGAR_GEOM,
    OVEN_KNOB_JOINT,
    SPOON_SUGAR_GEOM,
    set_cup_liquid_level,
    set_cup_liquid_rgba,
    set_cup_sugar_height,
    set_oven_indicator,
    set_pour_stream,
    set_sugar_visible,
)
from sim.tasks.tea.recipes import COUNTABLE
from sim.tasks.tea.task import SUBTASKS

# Points in the bodies' own frames, metres: where liquid leaves each spout, the spoon head's centre.
PITCHER_LIP = np.array([0.056, 0.0, 0.15])
MILK_JUG_LIP = np.array([0.04, 0.0, 0.098])
SPOON_HEAD = np.array([0.058, 0.0, 0.005])
SUGAR_BOWL_INNER_RADIUS = 0.041

# How far beyond the cup's rim or wall the spoon's head must go to end a stirring bout (m).
STIR_BOUT_MARGIN = 0.02
# The sub-tasks whose every occurrence is counted (the others occur once, when they latch).
COUNTED = COUNTABLE

WATER_RGBA = np.array([0.35, 0.6, 0.9, 0.6])
TEA_RGBA = np.array([0.55, 0.27, 0.07, 0.9])
MILK_RGBA = np.array([0.96, 0.94, 0.88, 1.0])


@dataclass(frozen=True)
class EffectParameters:
    """Thresholds and rates of the effects."""

    knob_on: float = 1.2  # rad (the knob turns 0 .. pi/2)
    knob_off: float = 0.35
    pour_tilt: float = np.radians(55.0)  # vessel axis from vertical
    water_rate: float = 0.015  # m of cup level per second of pouring
    milk_rate: float = 0.006
    pitcher_water: float = 0.05  # what the pitcher holds, as cup level (m)
    jug_milk: float = 0.012
    water_done: float = 0.035  # cup level of water that makes add_water done (m)
    milk_done: float = 0.006
    steep_rate: float = 0.15  # tea colour per second with the teabag in water (0 .. 1)
    spoon_tip: float = np.radians(60.0)  # spoon's face from horizontal
    sugar_depth: float = 0.04  # spoon head this close to the bowl's bottom scoops sugar (m)
    stir_revolutions: float = 2.0


@dataclass
class TeaState:
    """What the simulation shows of the tea, updated every control tick."""

    knob_angle: float = 0.0
    oven_on: bool = False
    water_height: float = 0.0
    milk_height: float = 0.0
    pitcher_water: float = 0.0
    jug_milk: float = 0.0
    pouring: str | None = None
    teabag_in_cup: bool = False
    steep: float = 0.0
    spoon_loaded: bool = False
    sugar_spoonfuls: int = 0
    stir_angle: float = 0.0
    stir_bout_angle: float = 0.0  # swept in the present bout of the spoon in the cup
    stir_bout_counted: bool = False
    done_at: dict[str, float | None] = field(default_factory=lambda: dict.fromkeys(SUBTASKS))
    # Each occurrence's time, per sub-task (see the module docstring).
    occurred_at: dict[str, list[float]] = field(default_factory=lambda: {label: [] for label in SUBTASKS})

    @property
    def liquid_height(self) -> float:
        return self.water_height + self.milk_height


class TeaEffects:
    """Reads the effects from a tea scene's ``data`` and shows them through its ``model``."""

    def __init__(self, model: mujoco.MjModel, parameters: EffectParameters = EffectParameters(), scale: float = 1.0):
        self.parameters, self.scale = parameters, scale
        self._lips = {"pitcher": PITCHER_LIP * scale, "milk_jug": MILK_JUG_LIP * scale}
        self._spoon_head = SPOON_HEAD * scale
        self._knob = model.jnt_qposadr[model.joint(OVEN_KNOB_JOINT).id]
        self._body = {name: model.body(name).id for name in ("cup", "pitcher", "milk_jug", "spoon", "sugar_bowl", "teabag")}
        self.state = TeaState()
        self._time = 0.0
        self._stir_previous: float | None = None
        self._shown: tuple | None = None  # what the model shows now (most ticks change nothing)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Empty cup, full pitcher and jug, oven off, nothing done; shows it."""
        self.state = TeaState(pitcher_water=self.parameters.pitcher_water, jug_milk=self.parameters.jug_milk)
        self._time = float(data.time)
        self._stir_previous = None
        self._shown = None
        self._show(model)

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, dt: float) -> None:
        """Advance the effects by ``dt`` seconds from the simulator's present state."""
        p, s = self.parameters, self.state
        self._time = float(data.time)
        s.knob_angle = float(data.qpos[self._knob])
        if s.knob_angle > p.knob_on:
            s.oven_on = True
        elif s.knob_angle < p.knob_off:
            s.oven_on = False

        cup_position, cup_rotation = self._pose(data, "cup")
        s.pouring = None
        stream = None
        for vessel, rate in (("pitcher", p.water_rate), ("milk_jug", p.milk_rate)):
            lip_in_cup = self._lip_over_cup(data, vessel, self._lips[vessel], cup_position, cup_rotation)
            content = s.pitcher_water if vessel == "pitcher" else s.jug_milk
            if lip_in_cup is None or content <= 0.0:
                continue
            amount = min(rate * dt, content, CUP_MAX_LIQUID_HEIGHT - s.liquid_height)
            if vessel == "pitcher":
                s.pitcher_water -= amount
                s.water_height += amount
            else:
                s.jug_milk -= amount
                s.milk_height += amount
            s.pouring, stream = vessel, lip_in_cup

        teabag = cup_rotation.T @ (data.xpos[self._body["teabag"]] - cup_position) / self.scale
        s.teabag_in_cup = bool(np.hypot(teabag[0], teabag[1]) < CUP_INNER_RADIUS and 0.0 < teabag[2] < CUP_RIM_HEIGHT)
        if s.teabag_in_cup and s.water_height > 0.01:
            s.steep = min(1.0, s.steep + p.steep_rate * dt)

        head = data.xpos[self._body["spoon"]] + data.xmat[self._body["spoon"]].reshape(3, 3) @ self._spoon_head
        bowl_position, bowl_rotation = self._pose(data, "sugar_bowl")
        in_bowl = bowl_rotation.T @ (head - bowl_position) / self.scale
        if np.hypot(in_bowl[0], in_bowl[1]) < SUGAR_BOWL_INNER_RADIUS - 0.01 and in_bowl[2] < p.sugar_depth:
            s.spoon_loaded = True
        in_cup = cup_rotation.T @ (head - cup_position) / self.scale
        radius = float(np.hypot(in_cup[0], in_cup[1]))
        spoon_face_tilted = data.xmat[self._body["spoon"]][8] < np.cos(p.spoon_tip)  # tilt > spoon_tip
        if (s.spoon_loaded and radius < CUP_INNER_RADIUS - 0.01 and spoon_face_tilted
                and CUP_RIM_HEIGHT - 0.03 < in_cup[2] < CUP_RIM_HEIGHT + 0.1):
            s.spoon_loaded = False
            s.sugar_spoonfuls += 1
            s.occurred_at["add_sugar"].append(self._time)
        if radius < CUP_INNER_RADIUS and CUP_INNER_BOTTOM < in_cup[2] < CUP_RIM_HEIGHT and radius > 0.003:
            angle = float(np.arctan2(in_cup[1], in_cup[0]))
            if self._stir_previous is not None:
                swept = float(np.angle(np.exp(1j * (angle - self._stir_previous))))
                s.stir_angle += swept
                s.stir_bout_angle += swept
            self._stir_previous = angle
        else:
            self._stir_previous = None
        if in_cup[2] > CUP_RIM_HEIGHT + STIR_BOUT_MARGIN or radius > CUP_INNER_RADIUS + STIR_BOUT_MARGIN:
            s.stir_bout_angle, s.stir_bout_counted = 0.0, False  # the head left the cup: the bout is over
        elif not s.stir_bout_counted and abs(s.stir_bout_angle) >= 2 * np.pi * p.stir_revolutions:
            s.stir_bout_counted = True
            s.occurred_at["stir"].append(self._time)

        self._latch("turn_on_oven", s.oven_on)
        self._latch("add_water", s.water_height >= p.water_done)
        self._latch("add_teabag", s.teabag_in_cup)
        self._latch("add_sugar", s.sugar_spoonfuls > 0)
        self._latch("add_milk", s.milk_height >= p.milk_done)
        self._latch("stir", abs(s.stir_angle) >= 2 * np.pi * p.stir_revolutions)
        self._latch("turn_off_oven", s.done_at["turn_on_oven"] is not None and not s.oven_on)
        self._show(model, stream)

    def arrange(self, model: mujoco.MjModel, data: mujoco.MjData, labels: tuple[str, ...] | list[str]) -> None:
        """Set the state that performing ``labels`` leaves (the caller has moved the knob and teabag)."""
        p, s = self.parameters, self.state
        self._time = float(data.time)
        if "add_water" in labels:
            s.pitcher_water, s.water_height = 0.0, p.pitcher_water
        if "add_milk" in labels:
            s.jug_milk, s.milk_height = 0.0, p.jug_milk
        if "add_teabag" in labels and "add_water" in labels:
            s.steep = 1.0
        if "add_sugar" in labels:
            s.sugar_spoonfuls = 1
            s.occurred_at["add_sugar"] = s.occurred_at["add_sugar"] or [self._time]
        if "stir" in labels:
            s.stir_angle = 2 * np.pi * (p.stir_revolutions + 1)
            s.occurred_at["stir"] = s.occurred_at["stir"] or [self._time]
        s.knob_angle = float(data.qpos[self._knob])
        s.oven_on = s.knob_angle > p.knob_on
        for label in SUBTASKS:
            if label in labels:
                self._latch(label, True)
        self._shown = None
        self._show(model)

    def task_state(self) -> dict[str, bool]:
        """Which sub-tasks are done, in :data:`SUBTASKS` order."""
        return {label: self.state.done_at[label] is not None for label in SUBTASKS}

    def timeline(self) -> dict[str, float | None]:
        """The simulation time each sub-task's effect first held (None: not yet)."""
        return dict(self.state.done_at)

    def occurrences(self) -> dict[str, list[float]]:
        """Each sub-task's occurrence times so far (see the module docstring), in :data:`SUBTASKS` order."""
        return {label: list(times) for label, times in self.state.occurred_at.items()}

    def effect_summary(self, label: str) -> str:
        """What the state shows for ``label``, for a failure message."""
        s, p = self.state, self.parameters
        return {
            "turn_on_oven": f"knob at {s.knob_angle:.2f} rad (on above {p.knob_on})",
            "add_water": f"cup water level {s.water_height * 1000:.0f} mm (needs {p.water_done * 1000:.0f})",
            "add_teabag": "teabag not inside the cup",
            "add_sugar": f"{s.sugar_spoonfuls} spoonfuls in the cup (spoon loaded: {s.spoon_loaded})",
            "add_milk": f"milk in the cup {s.milk_height * 1000:.1f} mm (needs {p.milk_done * 1000:.0f})",
            "stir": f"spoon swept {abs(s.stir_angle) / (2 * np.pi):.2f} turns in the cup (needs {p.stir_revolutions}; "
                    f"{len(s.occurred_at['stir'])} bouts of that so far)",
            "turn_off_oven": f"knob at {s.knob_angle:.2f} rad (off below {p.knob_off}; was on: "
                             f"{s.done_at['turn_on_oven'] is not None})",
        }[label]

    def _latch(self, label: str, holds: bool) -> None:
        if holds and self.state.done_at[label] is None:
            self.state.done_at[label] = self._time
            if label not in COUNTED:  # the counted ones keep their own occurrences
                self.state.occurred_at[label].append(self._time)

    def _pose(self, data: mujoco.MjData, body: str) -> tuple[np.ndarray, np.ndarray]:
        index = self._body[body]
        return data.xpos[index].copy(), data.xmat[index].reshape(3, 3)

    def _lip_over_cup(self, data: mujoco.MjData, vessel: str, lip: np.ndarray, cup_position: np.ndarray,
                      cup_rotation: np.ndarray) -> np.ndarray | None:
        """The vessel's lip in the nominal cup's frame when it pours into the cup, else None."""
        position, rotation = self._pose(data, vessel)
        upright = rotation[2, 2] > np.cos(self.parameters.pour_tilt)  # tilted less than pour_tilt
        if upright or rotation[2, 0] >= 0.0:  # spout (local x) must point down
            return None
        lip_in_cup = cup_rotation.T @ (position + rotation @ lip - cup_position) / self.scale
        over_opening = np.hypot(lip_in_cup[0], lip_in_cup[1]) < CUP_INNER_RADIUS - 0.01
        if over_opening and CUP_RIM_HEIGHT - 0.01 < lip_in_cup[2] < CUP_RIM_HEIGHT + 0.15:
            return lip_in_cup
        return None

    def _show(self, model: mujoco.MjModel, stream: np.ndarray | None = None) -> None:
        s = self.state
        shown = (s.oven_on, s.water_height, s.milk_height, s.steep, s.spoon_loaded, s.sugar_spoonfuls > 0, s.pouring,
                 None if stream is None else tuple(stream))
        if shown == self._shown:
            return
        self._shown = shown
        set_oven_indicator(model, s.oven_on)
        set_cup_liquid_level(model, s.liquid_height, self.scale)
        colour = WATER_RGBA + s.steep * (TEA_RGBA - WATER_RGBA)
        milk_share = min(1.0, 2.5 * s.milk_height / s.liquid_height) if s.liquid_height > 0 else 0.0
        set_cup_liquid_rgba(model, colour + 0.8 * milk_share * (MILK_RGBA - colour))
        set_sugar_visible(model, SPOON_SUGAR_GEOM, s.spoon_loaded)
        set_sugar_visible(model, CUP_SUGAR_GEOM, s.sugar_spoonfuls > 0)
        set_cup_sugar_height(model, s.liquid_height, self.scale)
        rgba = MILK_RGBA if s.pouring == "milk_jug" else WATER_RGBA
        set_pour_stream(model, stream, CUP_INNER_BOTTOM + s.liquid_height, rgba, self.scale)
