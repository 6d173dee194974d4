"""The tea scene's perturbation axes (:mod:`sim.perturb`): the shared ones on tea's own lights,
cameras and surfaces, and tea's own: object colours and size, distractor props, an occluding arm,
the objects' friction and mass, and the demonstrator's timing.

Distractors and the occluder are visual only (no contacts): they change what the camera sees and
never block or push what a skill handles, so the task stays doable at every level (the rule of the
perturbation issue: a perturbation that breaks a skill is a bug).
"""

from __future__ import annotations

import mujoco
import numpy as np

from sim.perturb import Axis, Range, Values
from sim.perturb_axes import camera, lighting, pass_elapsed, sensor_axes, surfaces
from sim.tasks.tea.scene import CAMERAS, TABLE_HEIGHT, TEA_OBJECTS

# Where distractors may stand: the table's far strip and its two sides, clear of every tea thing
# and of the oven (x, y ranges on the table top, metres).
DISTRACTOR_ZONES = (((0.62, 0.72), (-0.45, 0.45)), ((0.12, 0.6), (0.34, 0.48)), ((0.12, 0.6), (-0.48, -0.38)))
# The tea things' own colours: distractors are drawn near them (a second blue cup, a white jug).
OBJECT_COLOURS = ((0.96, 0.95, 0.92), (0.18, 0.32, 0.7), (0.97, 0.93, 0.82), (0.75, 0.15, 0.12),
                  (0.86, 0.76, 0.55), (0.75, 0.76, 0.78))
OBJECT_MATERIALS = ("porcelain", "blue_glaze", "milk_jug", "milk_band", "teabag_paper", "teabag_tag", "silver", "glass")
SHAPES = ("box", "cylinder", "sphere")
_SHAPE_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
OCCLUDER_BODY = "perturb_occluder"


def _draw_distractors(bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
    count = int(rng.integers(int(bounds["count"][0]), int(bounds["count"][1]) + 1))
    props = []
    for _ in range(count):
        (x_range, y_range) = DISTRACTOR_ZONES[int(rng.integers(len(DISTRACTOR_ZONES)))]
        base = np.asarray(OBJECT_COLOURS[int(rng.integers(len(OBJECT_COLOURS)))])
        near = float(rng.uniform(*bounds["colour_distance"]))
        props.append({"shape": SHAPES[int(rng.integers(len(SHAPES)))],
                      "x": float(rng.uniform(*x_range)), "y": float(rng.uniform(*y_range)),
                      "size_m": float(rng.uniform(0.02, 0.045)), "height_m": float(rng.uniform(0.03, 0.09)),
                      "rgb": [float(v) for v in np.clip(base + rng.uniform(-near, near, size=3), 0.0, 1.0)]})
    return {"count": count, "props": props}


def _add_distractors(spec: mujoco.MjSpec, values: Values) -> None:
    for k, prop in enumerate(values["props"]):
        half_height = prop["height_m"] / 2
        size = {"box": [prop["size_m"], prop["size_m"], half_height], "cylinder": [prop["size_m"], half_height, 0],
                "sphere": [prop["size_m"], 0, 0]}[prop["shape"]]
        lift = prop["size_m"] if prop["shape"] == "sphere" else half_height
        body = spec.worldbody.add_body(name=f"perturb_distractor_{k}", pos=[prop["x"], prop["y"], TABLE_HEIGHT + lift])
        body.add_geom(type=_SHAPE_TYPES[prop["shape"]], size=size, rgba=[*prop["rgb"], 1.0], contype=0,
                      conaffinity=0, group=2)


def _draw_occluder(bounds: dict[str, tuple[float, float]], rng: np.random.Generator) -> Values:
    return {"passes": int(rng.integers(int(bounds["passes"][0]), int(bounds["passes"][1]) + 1)),
            "first_s": float(rng.uniform(3.0, 20.0)), "every_s": float(rng.uniform(25.0, 45.0)),
            "duration_s": float(rng.uniform(*bounds["duration_s"])), "radius_m": float(rng.uniform(*bounds["radius_m"])),
            "height_m": float(rng.uniform(0.95, 1.15))}


def _add_occluder(spec: mujoco.MjSpec, values: Values) -> None:
    """A person's forearm: a skin-coloured capsule on a mocap body, parked out of view between passes."""
    body = spec.worldbody.add_body(name=OCCLUDER_BODY, mocap=True, pos=occluder_position(values, -1.0))
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[values["radius_m"], 0.22, 0], rgba=[0.8, 0.62, 0.5, 1.0],
                  quat=[0.7071068, 0.7071068, 0, 0], contype=0, conaffinity=0, group=2)


def occluder_position(values: Values, t: float) -> list[float]:
    """Where the forearm is at time ``t``: sweeping across the table between the camera and the cup
    (from y = -0.9 to 0.9) during each pass, far out of view otherwise."""
    elapsed = pass_elapsed(values, t, values["duration_s"])
    if elapsed is None:
        return [3.0, 3.0, -2.0]
    return [0.72, -0.9 + 1.8 * (elapsed / values["duration_s"]), values["height_m"]]


def object_scale(name: str, scale: float) -> float:
    """How many times its size the tea thing ``name`` is at the object-size axis's ``scale``: the
    axis's scale, but the teabag never grows (a bigger one went unstable lying in the bigger cup,
    in 1 of 4 oracle rollouts at all=3, seed 7601; a smaller one still fits the smaller cup)."""
    return min(scale, 1.0) if name == "teabag" else scale


def _scale_objects(spec: mujoco.MjSpec, values: Values) -> None:
    """Every tea thing :func:`object_scale` times its size about its base (it still stands on the
    table), its mass kept (the density divided by the volume's growth: weight is the dynamics axis's)."""
    for name in TEA_OBJECTS:
        scale = object_scale(name, values["scale"])
        for geom in spec.body(name).geoms:
            geom.pos = np.asarray(geom.pos) * scale
            geom.size = np.asarray(geom.size) * scale
            geom.density = geom.density / scale**3


def _scale_dynamics(model: mujoco.MjModel, values: Values) -> None:
    for name in TEA_OBJECTS:
        body = model.body(name).id
        model.body_mass[body] *= values["mass"]
        model.body_inertia[body] *= values["mass"]
        geoms = np.flatnonzero(model.geom_bodyid == body)
        model.geom_friction[geoms, 0] *= values["friction"]


AXES = (
    lighting(("key_light", "fill_light"), (0.35, 0.0, 0.75)),
    camera(CAMERAS),
    surfaces("surfaces", ("floor", "table_top", "table_leg"), "the table's and the floor's colours and textures"),
    *sensor_axes(),
    surfaces("object_colour", OBJECT_MATERIALS, "the tea things' colours and textures"),
    # One scale for all the tea things: the keyframes are taught in the objects' frames, and a
    # pour or a stir relates two of them (the pitcher's lip over the cup's opening), so only a
    # common scale keeps every taught relation (the world scales the keyframes with it).
    Axis("object_size", "vision", "spec", "the tea things' size (one scale for the pitcher, cup, sugar bowl, "
         "spoon, milk jug and teabag, which never grows; their mass kept)",
         {"scale": Range(1.0, ((0.96, 1.04), (0.92, 1.08), (0.88, 1.12)), "x")},
         _scale_objects),
    Axis("distractors", "vision", "spec", "props on the table (visual only) in colours near the tea things'",
         {"count": Range(0, ((1, 2), (2, 4), (4, 7)), integer=True),
          "colour_distance": Range(0.0, ((0.3, 0.4), (0.15, 0.3), (0.0, 0.12)), "rgb")},
         _add_distractors, _draw_distractors),
    Axis("occluder", "vision", "spec", "a person's forearm crossing between the camera and the table",
         {"passes": Range(0, ((1, 1), (1, 2), (2, 4)), integer=True),
          "duration_s": Range(0.0, ((1.0, 2.0), (2.0, 3.5), (3.5, 6.0)), "s"),
          "radius_m": Range(0.0, ((0.035, 0.045), (0.04, 0.055), (0.05, 0.07)), "m")},
         _add_occluder, _draw_occluder),
    # Narrower than robosuite's dynamics ranges: with every tea thing 1.18-1.31 times as heavy,
    # 5 of 6 oracle rollouts at all=3 failed (the pour went unstable and the arm could not reach
    # the teabag after it), so the task would not stay doable; a grasp is a weld here, so a
    # slipping grasp is the injected fault (tlfd rollout tea --grasp-slip), not friction.
    Axis("dynamics", "physics", "model", "the tea things' friction and mass",
         {"friction": Range(1.0, ((0.9, 1.1), (0.8, 1.2), (0.7, 1.3)), "x"),
          "mass": Range(1.0, ((0.97, 1.03), (0.93, 1.07), (0.88, 1.12)), "x")},
         _scale_dynamics),
    Axis("timing", "behaviour", "task", "the demonstrator's skill speed and the pauses between sub-tasks "
         "(demonstrations; the robot in a rollout keeps its own)",
         {"speed": Range(1.0, ((0.9, 1.1), (0.8, 1.25), (0.7, 1.4)), "x"),
          "pause": Range(1.0, ((1.0, 1.5), (1.0, 2.5), (1.5, 4.0)), "x")}),
)

