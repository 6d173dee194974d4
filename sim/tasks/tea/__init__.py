"""Tea making: a YuMi-style dual-arm robot makes tea at a table (the MSS paper's task).

``scene`` composes ``sim/assets`` into the table scene, ``task`` holds the sub-tasks and their
partial order, ``world`` performs the keyframe skills (``skills/*.json``) tracked by mink
(``tracker``), ``effects`` reads the task state off the physics, ``dataset`` films demonstrations.
"""

from sim.tasks import TaskDefinition
from sim.tasks.tea.task import ACTORS, SUBTASKS

TASK = TaskDefinition(
    name="tea",
    description="tea-making demonstrations (YuMi-style robot)",
    labels=SUBTASKS,
    actors=ACTORS,
    scene_builder="sim.tasks.tea.scene:build_tea_spec",
    cameras=("demo", "overhead"),
    default_camera="demo",
    generator="sim.tasks.tea.dataset:generate_tea",
    fps=10,
    size=(224, 224),
    perturbations="sim.tasks.tea.perturbations:AXES",
)
