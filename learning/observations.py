"""The classes a perception window is read as: the robot acting, the human acting, or neither.

They are the states of the ITBN's observation nodes and what every observer reports.
"""

from __future__ import annotations

OBSERVATION_CLASSES: tuple[str, ...] = ("ROBOT", "HUMAN", "NULL")
ROBOT, HUMAN, NULL = OBSERVATION_CLASSES
# The class of a window that shows an event of each actor.
ACTOR_CLASS: dict[str, str] = {"robot": ROBOT, "human": HUMAN}
