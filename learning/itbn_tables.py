"""The parts of an interval temporal Bayesian network that need no pgmpy: its node names, its
temporal statistics, its tables, the episode table the search learns from, and the check of a
saved network. :mod:`learning.itbn` builds the model from them; :mod:`learning.itbn_fit` learns
them with pgmpy.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from learning.demonstrations import Episode, episode_events, event_label
from learning.intervals import RELATIONS, STARTS_NO_LATER, is_consistent, relation

if TYPE_CHECKING:  # pandas is imported where tables are made: loading a model needs none
    import pandas as pd

YES, NO = "Y", "N"
EVENT_STATES: tuple[str, str] = (NO, YES)
NONE = "none"
# The structure search compares score changes to this many decimals, so that floating-point noise
# never decides between equally good moves (see _OrderedHillClimbSearch).
SCORE_DECIMALS = 9


class ItbnSettings(Protocol):
    """The hyper-parameters that learning an ITBN reads (the ITBN-RM's ``ItbnConfig`` has them all)."""

    eps: float  # tolerance (s) for equal endpoints in Allen relations
    null_sessions: str  # when the structure search adds null sessions (see needs_null_sessions)
    estimator: str  # "mle" or "bdeu"
    bdeu_equivalent_sample_size: float
    observation_confusion: dict[str, dict[str, float]]  # {true class: {observed class: p}}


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
