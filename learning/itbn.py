"""Interval temporal Bayesian networks (ITBN) on pgmpy's ``DiscreteBayesianNetwork``.

Nodes (after Zhang et al., "Modeling temporal interactions with interval temporal Bayesian
networks", CVPR 2013, as used by TR-LfD):

- an **event node** per event, ``Y`` when it occurred in a session, else ``N``;
- a **relation node** ``R(x,y)`` for each learned edge ``x -> y``, child of ``x`` and ``y``, whose
  states are the Allen relations the demonstrations show between x and y, plus ``none`` (one of
  the two did not occur);
- an **observation node** ``O(e)`` per event, child of ``e``, over the window classes ROBOT, HUMAN,
  NULL, whose table is the perception model (how often a window of e's actor reads as each class).

Structure: hill climbing (pgmpy) on the event nodes with an ITBN BIC score, ``ItbnBic``: the usual
BIC of each event given its parents plus, for each edge ``x -> y``, the BIC gain of giving the
relation node of (x, y) its parents {x, y}. Relation variables exist for every candidate pair in
every graph (without the edge they are modelled on their own), so the score is the BIC of one fixed
set of variables. An edge ``x -> y`` is a candidate only where the demonstrations show a relation
between x and y with x starting first, and y directly after x in at least one demonstration;
pgmpy's search keeps the graph acyclic, and breaks ties in a fixed order, so the structure does not
depend on string hashing (``PYTHONHASHSEED``).

When every event occurs in every demonstration (tea), the search scores the demonstrations
together with as many **null sessions** (no event occurs, every relation node ``none``) as there
are demonstrations, as TR-LfD's code did: without them the event columns are constant, BIC has
nothing to explain, and no edge is learned. Where the demonstrations themselves show events absent
(the greeting's prompts, rewards and aborts), their absences are the contrast and no null session
is added (``ItbnConfig.null_sessions``; see ``Itbn.learn``).

Parameters: maximum likelihood, or a BDeu prior for small data, from the demonstrations alone (not
the null sessions); relation nodes keep their definition (``none`` exactly when an endpoint event
is absent) whatever the estimator.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from pgmpy.causal_discovery import ExpertKnowledge, HillClimbSearch
from pgmpy.factors.discrete import TabularCPD
from pgmpy.models import DiscreteBayesianNetwork
from pgmpy.structure_score import BIC

from learning.policies.configuration_itbn import OBSERVATION_CLASSES, ItbnConfig
from learning.dataset import Episode, episode_events, event_label
from learning.errors import ModelError
from learning.intervals import RELATIONS, STARTS_NO_LATER, is_consistent, relation

YES, NO = "Y", "N"
EVENT_STATES: tuple[str, str] = (NO, YES)
NONE = "none"
ACTOR_CLASS = {"robot": "ROBOT", "human": "HUMAN"}
# The structure search compares score changes to this many decimals, so that floating-point noise
# never decides between equally good moves (see _OrderedHillClimbSearch).
SCORE_DECIMALS = 9


def relation_node(x: str, y: str) -> str:
    """Name of the relation node of the edge x -> y."""
    return f"R({x},{y})"


def observation_node(event: str) -> str:
    """Name of the observation node of an event."""
    return f"O({event})"


@dataclass
class TemporalStatistics:
    """What the demonstrations show of their events: counts, relations, successions, gaps."""

    events: tuple[str, ...]
    actors: dict[str, str]
    episodes: int
    event_counts: dict[str, int]
    pair_counts: dict[tuple[str, str], int]
    relation_counts: dict[tuple[str, str], dict[str, int]]
    follow_counts: dict[tuple[str, str], int]
    first_counts: dict[str, int]
    last_counts: dict[str, int]

    @classmethod
    def from_episodes(cls, episodes: Sequence[Episode], actors: dict[str, str], labels: Sequence[str],
                      eps: float) -> "TemporalStatistics":
        """Count events, pairwise relations (within ``eps``) and direct successions in ``episodes``."""
        event_counts: Counter[str] = Counter()
        pair_counts: Counter[tuple[str, str]] = Counter()
        relation_counts: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
        follow_counts: Counter[tuple[str, str]] = Counter()
        first_counts: Counter[str] = Counter()
        last_counts: Counter[str] = Counter()
        for episode in episodes:
            named = episode_events(episode)
            if not named:
                continue
            first_counts[named[0][0]] += 1
            last_counts[named[-1][0]] += 1
            for (x, _), (y, _) in zip(named, named[1:]):
                follow_counts[(x, y)] += 1
            for x, segment_x in named:
                event_counts[x] += 1
                for y, segment_y in named:
                    if x != y:
                        pair_counts[(x, y)] += 1
                        relation_counts[(x, y)][relation(segment_x.interval, segment_y.interval, eps)] += 1
        label_order = {label: i for i, label in enumerate(labels)}
        events = tuple(sorted(event_counts, key=lambda e: (label_order[event_label(e)], e)))
        return cls(
            events=events,
            actors={e: actors[event_label(e)] for e in events},
            episodes=len(episodes),
            event_counts=dict(event_counts),
            pair_counts=dict(pair_counts),
            relation_counts={pair: dict(counts) for pair, counts in relation_counts.items()},
            follow_counts=dict(follow_counts),
            first_counts=dict(first_counts),
            last_counts=dict(last_counts),
        )

    def relation_set(self, x: str, y: str) -> frozenset[str]:
        """The relations the demonstrations show of x to y (empty: never together)."""
        return frozenset(self.relation_counts.get((x, y), {}))

    def candidate_edges(self) -> list[tuple[str, str]]:
        """Edges x -> y that the structure search may add (see the module docstring)."""
        return [
            (x, y) for x in self.events for y in self.events
            if x != y and self.pair_counts.get((x, y), 0) > 0
            and self.relation_set(x, y) <= STARTS_NO_LATER
            and self.follow_counts.get((x, y), 0) > 0
        ]

    def start_nodes(self) -> list[str]:
        """S_n: events that begin some demonstration."""
        return [e for e in self.events if self.first_counts.get(e, 0) > 0]

    def terminal_nodes(self) -> list[str]:
        """T_n: events that end every demonstration they occur in."""
        return [e for e in self.events if self.last_counts.get(e, 0) == self.event_counts[e]]

    def may_come_before(self, event: str, other: str) -> bool:
        """Whether ``event`` may occur while ``other`` has not started yet (seen without it, or first)."""
        if self.event_counts.get(event, 0) > self.pair_counts.get((event, other), 0):
            return True
        return bool(self.relation_set(event, other) & STARTS_NO_LATER)

    def is_consistent(self) -> bool:
        """Whether the relation sets form a consistent Allen network (path consistency)."""
        return is_consistent({pair: codes for pair, codes in self.relation_counts.items() if codes})

    def to_json(self) -> dict[str, Any]:
        return {
            "events": list(self.events),
            "actors": self.actors,
            "episodes": self.episodes,
            "event_counts": self.event_counts,
            "pairs": [
                {"from": x, "to": y, "both": n, "relations": self.relation_counts.get((x, y), {}),
                 "follows": self.follow_counts.get((x, y), 0)}
                for (x, y), n in sorted(self.pair_counts.items())
            ],
            "first_counts": self.first_counts,
            "last_counts": self.last_counts,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "TemporalStatistics":
        pairs = data["pairs"]
        return cls(
            events=tuple(data["events"]),
            actors=dict(data["actors"]),
            episodes=int(data["episodes"]),
            event_counts={k: int(v) for k, v in data["event_counts"].items()},
            pair_counts={(p["from"], p["to"]): int(p["both"]) for p in pairs},
            relation_counts={(p["from"], p["to"]): {r: int(n) for r, n in p["relations"].items()} for p in pairs},
            follow_counts={(p["from"], p["to"]): int(p["follows"]) for p in pairs if p["follows"]},
            first_counts={k: int(v) for k, v in data["first_counts"].items()},
            last_counts={k: int(v) for k, v in data["last_counts"].items()},
        )


def relation_states(stats: TemporalStatistics, x: str, y: str) -> tuple[str, ...]:
    """States of the relation node of x -> y: the observed relations in RELATIONS order, then none."""
    observed = stats.relation_set(x, y)
    return tuple(code for code in RELATIONS if code in observed) + (NONE,)


def episode_table(episodes: Sequence[Episode], stats: TemporalStatistics, pairs: Iterable[tuple[str, str]],
                  eps: float) -> tuple[pd.DataFrame, dict[str, tuple[str, ...]]]:
    """One row per episode: each event Y/N, each pair's relation node (its relation or none).

    Columns are pandas ``category`` with every state listed, so states unseen in a subset stay.
    """
    pairs = list(pairs)
    rows = []
    for episode in episodes:
        intervals = {name: segment.interval for name, segment in episode_events(episode)}
        row: dict[str, str] = {e: (YES if e in intervals else NO) for e in stats.events}
        for x, y in pairs:
            both = x in intervals and y in intervals
            row[relation_node(x, y)] = relation(intervals[x], intervals[y], eps) if both else NONE
        rows.append(row)
    state_names = {e: EVENT_STATES for e in stats.events}
    state_names.update({relation_node(x, y): relation_states(stats, x, y) for x, y in pairs})
    table = pd.DataFrame(rows, columns=list(state_names))
    for column, states in state_names.items():
        table[column] = pd.Categorical(table[column], categories=list(states))
    return table, state_names


def check_itbn_json(data: Any, source: str) -> list[str]:
    """Every problem of a saved ITBN (the ``itbn`` object of ``model.json``): edges between known
    events and without a cycle, tables whose variables and parents are known and whose columns are
    probabilities summing to 1."""
    if not isinstance(data, dict) or not isinstance(data.get("statistics"), dict):
        return [f"{source}: field 'itbn' must be an object with 'statistics', 'edges' and 'cpds'"]
    events = data["statistics"].get("events")
    if not isinstance(events, list) or not all(isinstance(e, str) for e in events):
        return [f"{source}: field 'itbn.statistics.events' must be a list of event names"]
    problems = []
    edges = data.get("edges")
    if not isinstance(edges, list) or not all(isinstance(e, list) and len(e) == 2 for e in edges):
        return [f"{source}: field 'itbn.edges' must be a list of [from, to] pairs"]
    for x, y in edges:
        if x not in events or y not in events:
            problems.append(f"{source}: field 'itbn.edges' has {x!r} -> {y!r}, and {x if x not in events else y!r} "
                            f"is not an event (events: {', '.join(events)})")
    children: dict[str, list[str]] = defaultdict(list)
    for x, y in edges:
        children[x].append(y)
    cycle = _find_cycle(events, children)
    if cycle:
        problems.append(f"{source}: field 'itbn.edges' has a cycle {' -> '.join(cycle)}; a Bayesian network has none")
    cpds = data.get("cpds")
    if not isinstance(cpds, list):
        return problems + [f"{source}: field 'itbn.cpds' must be a list of tables"]
    for i, record in enumerate(cpds):
        where = f"{source}: field 'itbn.cpds[{i}]'"
        if not isinstance(record, dict) or not isinstance(record.get("variable"), str):
            problems.append(f"{where} must be an object with a 'variable'")
            continue
        try:
            values = np.asarray(record["values"], dtype=float)
        except (KeyError, TypeError, ValueError):
            problems.append(f"{where} ({record['variable']}): 'values' must be a table of numbers")
            continue
        if values.ndim != 2 or not np.all(np.isfinite(values)) or np.any(values < 0) or np.any(values > 1) \
                or not np.allclose(values.sum(axis=0), 1.0, atol=1e-6):
            problems.append(f"{where} ({record['variable']}): each column of 'values' must hold probabilities "
                            "summing to 1")
    return problems


def _find_cycle(nodes: Sequence[str], children: dict[str, list[str]]) -> list[str]:
    """A cycle of the directed graph, as a closed path of nodes, or [] (depth-first search)."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for child in children.get(node, []):
            if state.get(child) == 1:
                return path[path.index(child):] + [child]
            if child not in state:
                found = visit(child)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return []

    for node in list(nodes) + [n for n in children if n not in nodes]:
        if node not in state:
            found = visit(node)
            if found:
                return found
    return []


def needs_null_sessions(stats: "TemporalStatistics", mode: str) -> bool:
    """Whether the structure search needs null sessions: ``always``, ``never``, or (``auto``) when
    every event occurs in every demonstration, so that the data alone shows no absence at all."""
    if mode == "auto":
        return all(stats.event_counts.get(e, 0) == stats.episodes for e in stats.events)
    return mode == "always"


def with_null_sessions(table: pd.DataFrame, events: Sequence[str], count: int) -> pd.DataFrame:
    """``table`` with ``count`` null sessions appended: rows in which no event occurs (every event
    ``N``, every relation node ``none``), the contrast structure learning needs (see ``Itbn.learn``)."""
    null = {column: (NO if column in events else NONE) for column in table.columns}
    padding = pd.DataFrame([null] * count, columns=table.columns)
    for column in table.columns:
        padding[column] = pd.Categorical(padding[column], categories=table[column].cat.categories)
    return pd.concat([table, padding], ignore_index=True)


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
                edges: Sequence[tuple[str, str]], config: ItbnConfig) -> DiscreteBayesianNetwork:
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


class Itbn:
    """A learned ITBN: the network, its edges, and the temporal statistics it was learned from."""

    def __init__(self, stats: TemporalStatistics, edges: Sequence[tuple[str, str]],
                 network: DiscreteBayesianNetwork, bic: float):
        self.stats = stats
        self.edges = tuple((x, y) for x, y in edges)
        self.network = network
        self.bic = bic

    @property
    def events(self) -> tuple[str, ...]:
        return self.stats.events

    @property
    def actors(self) -> dict[str, str]:
        return self.stats.actors

    def states(self, node: str) -> list[str]:
        return list(self.network.get_cpds(node).state_names[node])

    @classmethod
    def learn(cls, episodes: Sequence[Episode], actors: dict[str, str], labels: Sequence[str],
              config: ItbnConfig) -> "Itbn":
        """Learn the structure (BIC hill climbing) and the parameters from labelled episodes.

        ``bic`` is the score the search maximised: the learned structure's ``ItbnBic`` over the
        demonstrations (and their null sessions, where they were added).
        """
        if not episodes:
            raise ValueError("cannot learn an ITBN from no episodes")
        stats = TemporalStatistics.from_episodes(episodes, actors, labels, config.eps)
        candidates = stats.candidate_edges()
        table, state_names = episode_table(episodes, stats, candidates, config.eps)
        # Structure from the demonstrations and as many null sessions: an event that occurs in
        # every demonstration is a constant column, and BIC sees no dependence on a constant (the
        # tea's seven sub-tasks gave no edges at all). Against sessions in which nothing happens,
        # an edge x -> y pays for itself where y's presence and the relation node R(x,y) follow x,
        # i.e. where x is y's temporal reference; the candidates (above) already limit edges to
        # pairs that the demonstrations order. As many null sessions as demonstrations keeps that
        # contrast growing with the data, as the evidence of real absences would.
        search_table = table
        if needs_null_sessions(stats, config.null_sessions):
            search_table = with_null_sessions(table, stats.events, len(table))
        edges = learn_structure(search_table, state_names, stats.events, candidates)
        bic = ItbnBic(search_table, state_names).total(stats.events, edges, candidates)
        # Parameters from the demonstrations alone: the null sessions are a device for the
        # search, not sessions that happened. Fitted on them (as TR-LfD's code did), every event
        # without parents would get half its demonstrated probability (the start node 0.5, not
        # 1), and a demonstrated P(y | x absent) would be diluted by sessions that never were,
        # while the policy thresholds and reports these posteriors. Relation tables would be
        # alike either way: they come from the sessions with both events, never null ones.
        network = fit_network(table, state_names, stats, edges, config)
        return cls(stats, edges, network, bic)

    def to_json(self) -> dict[str, Any]:
        cpds = []
        for cpd in self.network.get_cpds():
            variable, *parents = cpd.variables
            cpds.append({
                "variable": variable,
                "states": list(cpd.state_names[variable]),
                "parents": [{"name": p, "states": list(cpd.state_names[p])} for p in parents],
                "values": np.asarray(cpd.get_values()).round(12).tolist(),
            })
        return {"statistics": self.stats.to_json(), "edges": [list(e) for e in self.edges], "bic": self.bic,
                "cpds": cpds}

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "model") -> "Itbn":
        problems = check_itbn_json(data, source)
        if problems:
            raise ModelError(problems[0])
        try:
            stats = TemporalStatistics.from_json(data["statistics"])
            edges = [(str(x), str(y)) for x, y in data["edges"]]
            network = DiscreteBayesianNetwork()
            network.add_nodes_from(stats.events)
            tables = []
            for record in data["cpds"]:
                parents = record["parents"]
                network.add_node(record["variable"])
                network.add_edges_from((p["name"], record["variable"]) for p in parents)
                names = {record["variable"]: record["states"], **{p["name"]: p["states"] for p in parents}}
                tables.append(TabularCPD(
                    record["variable"], len(record["states"]), np.asarray(record["values"], dtype=float),
                    evidence=[p["name"] for p in parents] or None,
                    evidence_card=[len(p["states"]) for p in parents] or None, state_names=names,
                ))
            network.add_cpds(*tables)
            network.check_model()
            return cls(stats, edges, network, float(data["bic"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"{source}: malformed ITBN ({type(exc).__name__}: {exc})") from None

    def describe(self) -> str:
        """The learned structure in words: one line per edge with the relations it carries."""
        consistency = "consistent" if self.stats.is_consistent() else "INCONSISTENT"
        lines = [f"ITBN: {len(self.events)} events, {len(self.edges)} edges, BIC {self.bic:.2f}; "
                 f"the demonstrations' relations form a {consistency} Allen network"]
        for x, y in self.edges:
            counts = self.stats.relation_counts.get((x, y), {})
            relations = ", ".join(f"{code} x{counts[code]}" for code in RELATIONS if code in counts)
            lines.append(f"  {x} -> {y}   [{relations}]")
        return "\n".join(lines)

    def to_dot(self) -> str:
        """Graphviz DOT of the structure: event nodes (robot boxes, human ellipses), edges labelled
        with their relations; dashed grey edges show orders that always hold but carry no edge."""
        def quote(text: str) -> str:
            return '"' + text.replace('"', '\\"') + '"'

        lines = ["digraph itbn {", "  rankdir=LR;", '  node [fontname="Helvetica"];', '  edge [fontname="Helvetica"];']
        for event in self.events:
            shape = "box" if self.actors[event] == "robot" else "ellipse"
            lines.append(f"  {quote(event)} [shape={shape}];")
        for x, y in self.edges:
            relations = ",".join(code for code in RELATIONS if code in self.stats.relation_set(x, y))
            lines.append(f"  {quote(x)} -> {quote(y)} [label={quote(relations)}];")
        for x, y in self.precedence_reduction():
            if (x, y) not in self.edges:
                relations = ",".join(code for code in RELATIONS if code in self.stats.relation_set(x, y))
                lines.append(f"  {quote(x)} -> {quote(y)} [style=dashed, color=grey50, label={quote(relations)}];")
        lines.append("}")
        return "\n".join(lines) + "\n"

    def precedence_reduction(self) -> list[tuple[str, str]]:
        """The transitive reduction of "x always ends before y starts" (b or m) over co-occurring pairs."""
        always = {
            (x, y) for (x, y) in self.stats.pair_counts
            if self.stats.relation_set(x, y) and self.stats.relation_set(x, y) <= {"b", "m"}
        }
        return sorted(
            (x, y) for (x, y) in always
            if not any((x, z) in always and (z, y) in always for z in self.events)
        )
