"""Social greeting: a NAO-like robot delivers an ABA greeting intervention to a simulated person.

``protocol`` holds the intervention (actions, participants, their behaviour, the operator),
``audio`` the speech-like sound, ``scene`` the room, ``session`` the world over time, and
``dataset`` the study of sessions on disk.
"""

from sim.tasks import TaskDefinition
from sim.tasks.greeting.protocol import ACTORS, LABELS

TASK = TaskDefinition(
    name="greeting",
    description="greeting intervention sessions (NAO and participants)",
    labels=LABELS,
    actors=ACTORS,
    scene_builder="sim.tasks.greeting.scene:build_greeting_spec",
    cameras=("head_camera", "side", "depth"),
    default_camera="head_camera",
    generator="sim.tasks.greeting.dataset:generate_greeting",
    fps=15,
    size=(640, 480),
    perturbations="sim.tasks.greeting.perturbations:AXES",
)
