"""Learning an ITBN with pgmpy: the ITBN BIC score, the ordered hill climbing, the parameter fit,
and the pgmpy network of saved tables.

Kept apart from :mod:`learning.itbn` so that loading a model and answering its queries with
compiled tables (:class:`~learning.itbn_inference.CompiledInference`) never imports pgmpy, whose
import (it pulls in torch) costs every rollout worker seconds. Learning, and the ``pgmpy``
inference backend, import this module.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np
import pandas as pd
from pgmpy.causal_discovery import ExpertKnowledge, HillClimbSearch
from pgmpy.factors.discrete import TabularCPD
from pgmpy.models import DiscreteBayesianNetwork
from pgmpy.structure_score import BIC

from learning.itbn_tables import (EVENT_STATES, NONE, SCORE_DECIMALS, YES, ItbnSettings, Table,
                                  TemporalStatistics, observation_node, relation_node)
from learning.observations import ACTOR_CLASS, OBSERVATION_CLASSES


class ItbnBic(BIC):
    """BIC of an ITBN, decomposed over event nodes: each edge x -> y also scores R(x,y) | x, y."""

    def __init__(self, data: pd.DataFrame, state_names: dict[str, Sequence[str]]):
        super().__init__(data, state_names={k: list(v) for k, v in state_names.items()})

    def local_score(self, variable: str, parents: tuple[str, ...]) -> float:
        """The cached local score of ``variable`` given ``parents``, whatever their order."""
        # One parent set, one number: pgmpy passes parents in the order edges were added, and a
        # different order sums the same counts in another order.
        return super().local_score(variable, tuple(sorted(parents)))

    def _local_score(self, variable: str, parents: tuple[str, ...]) -> float:
        score = super()._local_score(variable, tuple(parents))
        for parent in parents:
            node = relation_node(parent, variable)
            score += super()._local_score(node, (parent, variable)) - super()._local_score(node, ())
        return float(score)

    def total(self, events: Iterable[str], edges: Iterable[tuple[str, str]],
              candidates: Iterable[tuple[str, str]]) -> float:
        """The BIC of the whole ITBN: events given parents, every candidate relation node given its."""
        edges = list(edges)
        parents: dict[str, list[str]] = defaultdict(list)
        for x, y in edges:
            parents[y].append(x)
        score = sum(self.local_score(e, tuple(sorted(parents[e]))) for e in events)
        # The relation nodes of candidates without an edge keep no parents; with an edge, the
        # gain above already moved them from no parents to {x, y}.
        score += sum(float(super(ItbnBic, self)._local_score(relation_node(x, y), ())) for x, y in candidates)
        return float(score)


class _OrderedHillClimbSearch(HillClimbSearch):
    """pgmpy's hill climbing with ties between equally good moves broken in a fixed order.

    pgmpy draws its candidate additions from a set of name pairs and keeps the first best move it
    meets, so which of two equally good moves wins (``x -> y`` or ``y -> x`` for events that start
    together, say) followed the string hash, i.e. ``PYTHONHASHSEED``. Here every iteration's moves
    are listed in one order (additions, removals, flips, as pgmpy does; each kind by the events'
    order) with their score changes rounded to ``SCORE_DECIMALS``, and the first best move wins.
    """

    def __init__(self, order: Sequence[str], **kwargs: Any):
        super().__init__(**kwargs)
        self.order = tuple(order)

    def _legal_operations_dag(self, *args: Any, **kwargs: Any) -> Iterator[tuple[tuple[str, tuple[str, str]], float]]:
        rank = {e: i for i, e in enumerate(self.order)}
        kinds = {"+": 0, "-": 1, "flip": 2}
        moves = [(operation, round(float(delta), SCORE_DECIMALS))
                 for operation, delta in super()._legal_operations_dag(*args, **kwargs)]
        moves.sort(key=lambda move: (kinds[move[0][0]], rank[move[0][1][0]], rank[move[0][1][1]]))
        return iter(moves)


def learn_structure(table: pd.DataFrame, state_names: dict[str, Sequence[str]], events: Sequence[str],
                    candidates: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """Hill climbing (pgmpy) over the event nodes with ``ItbnBic``, edges limited to ``candidates``.

    The result depends only on the table and the order of ``events`` (ties go to the move whose
    events come first), never on string hashing.
    """
    if not candidates:
        return []
    score = ItbnBic(table, state_names)
    knowledge = ExpertKnowledge(search_space=list(candidates))
    search = _OrderedHillClimbSearch(events, scoring_method=score, expert_knowledge=knowledge, return_type="dag",
                                     show_progress=False)
    search.fit(table[list(events)])
    order = {e: i for i, e in enumerate(events)}
    return sorted(((str(x), str(y)) for x, y in search.causal_graph_.edges()), key=lambda e: (order[e[0]], order[e[1]]))


def _observation_cpd(event: str, actor: str, confusion: dict[str, dict[str, float]]) -> TabularCPD:
    when_absent = [confusion["NULL"][o] for o in OBSERVATION_CLASSES]
    when_present = [confusion[ACTOR_CLASS[actor]][o] for o in OBSERVATION_CLASSES]
    return TabularCPD(
        observation_node(event), len(OBSERVATION_CLASSES), np.array([when_absent, when_present]).T,
        evidence=[event], evidence_card=[2],
        state_names={observation_node(event): list(OBSERVATION_CLASSES), event: list(EVENT_STATES)},
    )


def _with_relation_definition(cpd: TabularCPD) -> TabularCPD:
    """A relation node's table with ``none`` exactly when one of its events is absent."""
    node, x, y = cpd.variables
    values = cpd.values.copy()  # axes: (relation state, x state, y state)
    none = cpd.state_names[node].index(NONE)
    yes = EVENT_STATES.index(YES)
    both = values[:, yes, yes].copy()
    both[none] = 0.0
    if both.sum() <= 0:  # never seen together: any relation alike
        both = np.where(np.arange(len(both)) == none, 0.0, 1.0)
    cardinality = values.shape[0]
    values[:, :, :] = 0.0
    values[none, :, :] = 1.0
    values[:, yes, yes] = both / both.sum()
    return TabularCPD(node, cardinality, values.reshape(cardinality, -1), evidence=[x, y], evidence_card=[2, 2],
                      state_names=cpd.state_names)


def fit_network(table: pd.DataFrame, state_names: dict[str, Sequence[str]], stats: TemporalStatistics,
                edges: Sequence[tuple[str, str]], config: ItbnSettings) -> DiscreteBayesianNetwork:
    """The ITBN with its parameters: events and relation nodes from data, observation nodes from the
    perception model."""
    from pgmpy.parameter_estimator import DiscreteBayesianEstimator, DiscreteMLE

    network = DiscreteBayesianNetwork()
    network.add_nodes_from(stats.events)
    for x, y in edges:
        node = relation_node(x, y)
        network.add_edges_from([(x, y), (x, node), (y, node)])
    columns = list(stats.events) + [relation_node(x, y) for x, y in edges]
    names = {c: list(state_names[c]) for c in columns}
    if config.estimator == "bdeu":
        estimator = DiscreteBayesianEstimator(state_names=names, prior_type="BDeu",
                                              equivalent_sample_size=config.bdeu_equivalent_sample_size)
    else:
        estimator = DiscreteMLE(state_names=names)
    network.fit(table[columns], estimator=estimator)
    for x, y in edges:
        learned = network.get_cpds(relation_node(x, y))
        network.remove_cpds(learned)
        network.add_cpds(_with_relation_definition(learned))
    for event in stats.events:
        network.add_edge(event, observation_node(event))
        network.add_cpds(_observation_cpd(event, stats.actors[event], config.observation_confusion))
    network.check_model()
    return network


def network_from_tables(events: Sequence[str], tables: Sequence[Table]) -> DiscreteBayesianNetwork:
    """The pgmpy network of saved tables, in their order (checked by ``check_model``)."""
    network = DiscreteBayesianNetwork()
    network.add_nodes_from(events)
    cpds = []
    for table in tables:
        network.add_node(table.variable)
        network.add_edges_from((parent, table.variable) for parent, _ in table.parents)
        cpds.append(TabularCPD(
            table.variable, len(table.states), table.values.reshape(len(table.states), -1),
            evidence=[parent for parent, _ in table.parents] or None,
            evidence_card=[len(states) for _, states in table.parents] or None,
            state_names={table.variable: list(table.states), **{p: list(s) for p, s in table.parents}},
        ))
    network.add_cpds(*cpds)
    network.check_model()
    return network
