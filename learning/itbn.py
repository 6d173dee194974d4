"""Interval temporal Bayesian networks (ITBN) on pgmpy's ``DiscreteBayesianNetwork``.

This module holds the model (its tables, edges and statistics) and reads and checks saved ones
without pgmpy; the learning itself is in :mod:`learning.itbn_fit`.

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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from learning.policies.configuration_itbn import ItbnConfig
from learning.dataset import Episode, episode_events, event_label
from learning.errors import ModelError
from learning.intervals import RELATIONS, STARTS_NO_LATER, is_consistent, relation

if TYPE_CHECKING:  # pandas is imported where tables are made: loading a model needs none
    import pandas as pd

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
    import pandas as pd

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
            continue
        problems += _check_table_shape(record, values, where)
    return problems or _check_tables_agree(cpds, events, source)


def _names(value: Any) -> bool:
    """A non-empty list of distinct strings."""
    return isinstance(value, list) and bool(value) and all(isinstance(v, str) for v in value) \
        and len(set(value)) == len(value)


def _check_table_shape(record: dict[str, Any], values: np.ndarray, where: str) -> list[str]:
    """A table's states, parents and the shape of its values (one row per state, one column per
    combination of the parents' states)."""
    where = f"{where} ({record['variable']})"
    if not _names(record.get("states")):
        return [f"{where}: 'states' must be a list of distinct state names"]
    parents = record.get("parents")
    if not isinstance(parents, list) or not all(isinstance(p, dict) and isinstance(p.get("name"), str)
                                                and _names(p.get("states")) for p in parents):
        return [f"{where}: 'parents' must be a list of objects with a 'name' and their 'states'"]
    columns = int(np.prod([len(p["states"]) for p in parents]))
    if values.shape != (len(record["states"]), columns):
        return [f"{where}: 'values' is {values.shape[0]}x{values.shape[1]}, its states and parents make it "
                f"{len(record['states'])}x{columns}"]
    return []


def _check_tables_agree(cpds: list[dict[str, Any]], events: list[str], source: str) -> list[str]:
    """What pgmpy's ``check_model`` would find across well-formed tables: one table per variable,
    every event among them, parents that have tables with the same states, no cycle."""
    variables = [record["variable"] for record in cpds]
    duplicates = sorted({v for v in variables if variables.count(v) > 1})
    if duplicates:
        return [f"{source}: field 'itbn.cpds' has more than one table for {', '.join(duplicates)}"]
    states = {record["variable"]: record["states"] for record in cpds}
    missing = [e for e in events if e not in states]
    if missing:
        return [f"{source}: field 'itbn.cpds' has no table for the event(s) {', '.join(missing)}"]
    children: dict[str, list[str]] = defaultdict(list)
    for record in cpds:
        for parent in record["parents"]:
            if parent["name"] not in states:
                return [f"{source}: the table of {record['variable']!r} has parent {parent['name']!r}, "
                        "which has no table"]
            if parent["states"] != states[parent["name"]]:
                return [f"{source}: the table of {record['variable']!r} gives parent {parent['name']!r} the states "
                        f"{parent['states']}, its own table {states[parent['name']]}"]
            children[parent["name"]].append(record["variable"])
    cycle = _find_cycle(variables, children)
    if cycle:
        return [f"{source}: field 'itbn.cpds' has a cycle of parents {' -> '.join(cycle)}"]
    return []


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
    import pandas as pd

    padding = pd.DataFrame([null] * count, columns=table.columns)
    for column in table.columns:
        padding[column] = pd.Categorical(padding[column], categories=table[column].cat.categories)
    return pd.concat([table, padding], ignore_index=True)


@dataclass(frozen=True)
class Table:
    """One conditional probability table, as an ITBN saves it: ``values`` has the axes
    (``variable``, then each parent in order); ``parents`` pairs each parent with its states."""

    variable: str
    states: tuple[str, ...]
    parents: tuple[tuple[str, tuple[str, ...]], ...]
    values: np.ndarray

    @property
    def variables(self) -> tuple[str, ...]:
        return (self.variable, *(name for name, _ in self.parents))

    @classmethod
    def from_cpd(cls, cpd: Any) -> "Table":
        """The table of a pgmpy ``TabularCPD``."""
        variable, *parents = cpd.variables
        return cls(str(variable), tuple(cpd.state_names[variable]),
                   tuple((str(p), tuple(cpd.state_names[p])) for p in parents), np.array(cpd.values, dtype=float))

    def to_json(self) -> dict[str, Any]:
        return {"variable": self.variable, "states": list(self.states),
                "parents": [{"name": name, "states": list(states)} for name, states in self.parents],
                "values": self.values.reshape(len(self.states), -1).round(12).tolist()}

    @classmethod
    def from_json(cls, record: dict[str, Any]) -> "Table":
        parents = tuple((str(p["name"]), tuple(str(s) for s in p["states"])) for p in record["parents"])
        states = tuple(str(s) for s in record["states"])
        shape = (len(states), *(len(s) for _, s in parents))
        return cls(str(record["variable"]), states, parents, np.asarray(record["values"], dtype=float).reshape(shape))


class Itbn:
    """A learned ITBN: its tables, its edges, and the temporal statistics it was learned from.

    The tables are the model; :attr:`network`, the pgmpy ``DiscreteBayesianNetwork`` of them, is
    built the first time something asks for it (learning builds it anyway; a model loaded for the
    compiled inference never does, and never imports pgmpy).
    """

    def __init__(self, stats: TemporalStatistics, edges: Sequence[tuple[str, str]], tables: Sequence[Table],
                 bic: float, network: Any = None):
        self.stats = stats
        self.edges = tuple((x, y) for x, y in edges)
        self.tables = tuple(tables)
        self._by_variable = {table.variable: table for table in self.tables}
        self.bic = bic
        self._network = network

    @property
    def network(self) -> Any:
        """The pgmpy ``DiscreteBayesianNetwork`` of the tables (checked by pgmpy's ``check_model``)."""
        if self._network is None:
            from learning.itbn_fit import network_from_tables

            self._network = network_from_tables(self.events, self.tables)
        return self._network

    @property
    def events(self) -> tuple[str, ...]:
        return self.stats.events

    @property
    def actors(self) -> dict[str, str]:
        return self.stats.actors

    def nodes(self) -> list[str]:
        """Every node: the events, then the other tables' variables."""
        return list(self.events) + [t.variable for t in self.tables if t.variable not in self.events]

    def states(self, node: str) -> list[str]:
        return list(self._by_variable[node].states)

    @classmethod
    def learn(cls, episodes: Sequence[Episode], actors: dict[str, str], labels: Sequence[str],
              config: ItbnConfig) -> "Itbn":
        """Learn the structure (BIC hill climbing) and the parameters from labelled episodes.

        ``bic`` is the score the search maximised: the learned structure's ``ItbnBic`` over the
        demonstrations (and their null sessions, where they were added).
        """
        from learning.itbn_fit import ItbnBic, fit_network, learn_structure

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
        return cls(stats, edges, [Table.from_cpd(cpd) for cpd in network.get_cpds()], bic, network)

    def to_json(self) -> dict[str, Any]:
        return {"statistics": self.stats.to_json(), "edges": [list(e) for e in self.edges], "bic": self.bic,
                "cpds": [table.to_json() for table in self.tables]}

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str = "model") -> "Itbn":
        problems = check_itbn_json(data, source)
        if problems:
            raise ModelError(problems[0])
        try:
            stats = TemporalStatistics.from_json(data["statistics"])
            edges = [(str(x), str(y)) for x, y in data["edges"]]
            return cls(stats, edges, [Table.from_json(record) for record in data["cpds"]], float(data["bic"]))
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
