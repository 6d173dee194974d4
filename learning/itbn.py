"""Interval temporal Bayesian networks (ITBN) on pgmpy's ``DiscreteBayesianNetwork``.

This module holds the model (its tables, edges and statistics) and reads saved ones without pgmpy
(their parts and checks are in :mod:`learning.itbn_tables`); the learning itself is in
:mod:`learning.itbn_fit`.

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

from collections.abc import Sequence
from typing import Any

from learning.demonstrations import Episode
from learning.errors import ModelError
from learning.intervals import RELATIONS
from learning.itbn_tables import (ItbnSettings, Table, TemporalStatistics, check_itbn_json, episode_table,
                                  needs_null_sessions, with_null_sessions)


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
              config: ItbnSettings) -> "Itbn":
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
        # every demonstration is a constant column, and BIC sees no dependence on a constant (on
        # the tea's seven sub-tasks alone it learns no edge at all). Against sessions in which nothing happens,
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
