"""The one query the ITBN policy asks, answered by pgmpy's variable elimination or by compiled tables.

The query: given the events that occurred (``occurred``), is ``candidate`` happening now?

- occurred events are ``Y``; the candidate is the query variable;
- relation nodes between two events of ``occurred`` + candidate are point evidence (their
  relations, the candidate's from its tentative interval);
- events still open may happen later or never: their event nodes are unobserved, and a relation
  node between one of them and a known event is restricted to ``none`` or a relation in which the
  known event starts first;
- the candidate's observation node holds the window class (ROBOT when the robot's turn comes,
  HUMAN when a person is seen).

For one (candidate, occurred) pair every query differs only in the point relations and the
observation, so ``CompiledInference`` sums out the open events once, into a table indexed by
those, and answers each later query by one lookup.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from learning.intervals import INVERSE, STARTS_NO_LATER
from learning.itbn import Itbn
from learning.itbn_tables import EVENT_STATES, NONE, YES, observation_node, relation_node
from learning.observations import OBSERVATION_CLASSES


@dataclass(frozen=True)
class QueryShape:
    """What is known, restricted and free when asking whether ``candidate`` happens now."""

    candidate: str
    occurred: frozenset[str]
    point_nodes: tuple[str, ...]
    restricted: tuple[tuple[str, tuple[bool, ...]], ...]  # (relation node, allowed-state mask)


def query_shape(itbn: Itbn, candidate: str, occurred: frozenset[str]) -> QueryShape:
    known = occurred | {candidate}
    point, restricted = [], []
    for x, y in itbn.edges:
        node = relation_node(x, y)
        if x in known and y in known:
            point.append(node)
        elif x in known or y in known:
            # The open event starts later than the known one: x first when x is the known one.
            later_allowed = STARTS_NO_LATER if x in known else frozenset(INVERSE[c] for c in STARTS_NO_LATER)
            states = itbn.states(node)
            restricted.append((node, tuple(s == NONE or s in later_allowed for s in states)))
    return QueryShape(candidate, occurred, tuple(point), tuple(restricted))


class PgmpyInference:
    """Posterior of the policy's query through pgmpy's ``VariableElimination``."""

    def __init__(self, itbn: Itbn):
        with warnings.catch_warnings():  # pgmpy 1.1 warns about its own deprecated modules
            warnings.simplefilter("ignore", FutureWarning)
            from pgmpy.inference import VariableElimination

        self.itbn = itbn
        self._engine = VariableElimination(itbn.network)

    def posterior(self, candidate: str, occurred: frozenset[str], relations: dict[str, str],
                  observation: str) -> float:
        from pgmpy.factors.discrete import TabularCPD

        shape = query_shape(self.itbn, candidate, occurred)
        evidence = {event: YES for event in occurred}
        evidence.update({node: relations[node] for node in shape.point_nodes})
        evidence[observation_node(candidate)] = observation
        virtual = [
            TabularCPD(node, len(mask), np.asarray(mask, dtype=float).reshape(-1, 1),
                       state_names={node: self.itbn.states(node)})
            for node, mask in shape.restricted
        ]
        pgmpy_logger = logging.getLogger("pgmpy")
        level = pgmpy_logger.level
        pgmpy_logger.setLevel(logging.ERROR)  # zero-probability evidence is a normal answer here
        try:
            with np.errstate(invalid="ignore", divide="ignore"):
                factor = self._engine.query([candidate], evidence=evidence, virtual_evidence=virtual or None,
                                            show_progress=False)
        finally:
            pgmpy_logger.setLevel(level)
        value = float(factor.values[factor.state_names[candidate].index(YES)])
        return value if np.isfinite(value) else 0.0


class CompiledInference:
    """Posterior of the policy's query from tables compiled per (candidate, occurred) pair."""

    def __init__(self, itbn: Itbn):
        self.itbn = itbn
        self._factors = []  # (values with axes [variable, *parents], variable names)
        for table in itbn.tables:
            self._factors.append((table.values, table.variables))
        self._state_index = {node: {state: i for i, state in enumerate(itbn.states(node))} for node in itbn.nodes()}
        self._compile = lru_cache(maxsize=None)(self._compile_table)

    def _compile_table(self, candidate: str, occurred: frozenset[str]) -> tuple[np.ndarray, tuple[str, ...]]:
        shape = query_shape(self.itbn, candidate, occurred)
        restricted = dict(shape.restricted)
        events = set(self.itbn.events)
        relation_nodes = set(shape.point_nodes) | set(restricted)
        axis = {}

        def axis_of(name: str) -> int:
            return axis.setdefault(name, len(axis))

        operands: list = []
        for values, names in self._factors:
            variable = names[0]
            keep = (variable in events or variable in relation_nodes or variable == observation_node(candidate))
            if not keep:
                continue  # a barren node: its table sums to one
            operands += [values, [axis_of(n) for n in names]]
        yes = EVENT_STATES.index(YES)
        for event in occurred:
            operands += [np.eye(len(EVENT_STATES))[yes], [axis_of(event)]]
        for node, mask in restricted.items():
            operands += [np.asarray(mask, dtype=float), [axis_of(node)]]
        outputs = list(shape.point_nodes) + [observation_node(candidate), candidate]
        table = np.einsum(*operands, [axis_of(n) for n in outputs], optimize="greedy")
        return table, shape.point_nodes

    def joint(self, candidate: str, occurred: frozenset[str], relations: dict[str, str],
              observation: str) -> np.ndarray:
        """P(candidate = N, evidence) and P(candidate = Y, evidence)."""
        table, point_nodes = self._compile(candidate, occurred)
        index = tuple(self._state_index[node][relations[node]] for node in point_nodes)
        return table[index + (OBSERVATION_CLASSES.index(observation),)]

    def posterior(self, candidate: str, occurred: frozenset[str], relations: dict[str, str],
                  observation: str) -> float:
        joint = self.joint(candidate, occurred, relations, observation)
        total = joint[0] + joint[1]
        # Evidence the network deems impossible rules the candidate out.
        return float(joint[EVENT_STATES.index(YES)] / total) if total > 0 else 0.0


def make_inference(itbn: Itbn, backend: str) -> PgmpyInference | CompiledInference:
    """The inference engine named ``backend``: ``fast`` (compiled tables) or ``pgmpy`` (VE)."""
    if backend == "fast":
        return CompiledInference(itbn)
    if backend == "pgmpy":
        return PgmpyInference(itbn)
    raise ValueError(f"unknown inference backend {backend!r}; expected 'fast' or 'pgmpy'")
