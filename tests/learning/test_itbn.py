"""ITBN learning: the BIC score by hand, planted structures, parameters, inference, saving."""

import json
import subprocess
import sys
from itertools import product
from math import log
from pathlib import Path

import numpy as np
import pytest
from greeting_segments import write_greeting_dataset

from learning.policies.itbn.configuration_itbn import ItbnConfig
from learning.demonstrations import Episode, Segment, load_dataset
from learning.itbn import Itbn
from learning.itbn_tables import TemporalStatistics, episode_table, relation_node
from learning.itbn_fit import ItbnBic
from learning.itbn_inference import CompiledInference, PgmpyInference, query_shape

INTERVENTION_EDGES = {("sd", "prompt"), ("sd", "response"), ("prompt", "response"), ("prompt", "abort"),
                      ("response", "reward")}


def episode(index, *segments):
    return Episode(index, Path("."), tuple(Segment(label, actor, s, e, int(s * 15), int(e * 15))
                                            for label, actor, s, e in segments), {})


@pytest.fixture(scope="module")
def greeting(tmp_path_factory):
    return load_dataset(write_greeting_dataset(tmp_path_factory.mktemp("greeting") / "data"), "greeting")


@pytest.fixture(scope="module")
def greeting_itbn(greeting):
    return Itbn.learn(greeting.episodes, greeting.actors, greeting.labels, ItbnConfig())


def test_bic_of_a_tiny_dataset_equals_the_hand_computed_value():
    # A always, B (after A) in two of four sessions: the relation node of A -> B is b or none.
    episodes = [episode(0, ("A", "robot", 0, 1), ("B", "human", 2, 3)),
                episode(1, ("A", "robot", 0, 1), ("B", "human", 1.5, 2)),
                episode(2, ("A", "robot", 0, 1)), episode(3, ("A", "robot", 0, 2))]
    stats = TemporalStatistics.from_episodes(episodes, {"A": "robot", "B": "human"}, ["A", "B"], eps=0.1)
    assert stats.candidate_edges() == [("A", "B")]
    table, names = episode_table(episodes, stats, [("A", "B")], eps=0.1)
    assert list(table[relation_node("A", "B")]) == ["b", "b", "none", "none"]
    score = ItbnBic(table, names)
    n = 4
    penalty = 0.5 * log(n)
    # BIC(A) : A is constant: log-likelihood 0, one free parameter.
    assert score.local_score("A", ()) == pytest.approx(-penalty)
    # BIC(B): 2 Y, 2 N.
    bic_b = 4 * log(0.5) - penalty
    assert score.local_score("B", ()) == pytest.approx(bic_b)
    # BIC(B | A) = 4 log 1/2 - penalty * 2 parent states; BIC(R | A, B) = 0 - penalty * 4;
    # BIC(R) = 4 log 1/2 - penalty; the edge's score is BIC(B | A) + BIC(R | A, B) - BIC(R).
    bic_b_given_a = 4 * log(0.5) - 2 * penalty
    bic_r_given_ab = -4 * penalty
    bic_r = 4 * log(0.5) - penalty
    assert score.local_score("B", ("A",)) == pytest.approx(bic_b_given_a + bic_r_given_ab - bic_r)
    # The whole network with the edge: A, B | A, R | A, B.
    assert score.total(["A", "B"], [("A", "B")], [("A", "B")]) == pytest.approx(
        -penalty + bic_b_given_a + bic_r_given_ab)
    assert score.total(["A", "B"], [], [("A", "B")]) == pytest.approx(-penalty + bic_b + bic_r)


def test_structure_search_finds_the_interventions_edges(greeting_itbn):
    assert set(greeting_itbn.edges) == INTERVENTION_EDGES
    assert ("reward", "abort") not in greeting_itbn.stats.pair_counts  # never together: no edge possible
    assert greeting_itbn.stats.start_nodes() == ["sd"]
    assert set(greeting_itbn.stats.terminal_nodes()) == {"reward", "abort"}
    assert greeting_itbn.stats.is_consistent()


def test_structure_search_finds_a_planted_diamond():
    # Planted: A -> B -> D and A -> C -> D, B or C by a coin; relations b, m or o at random.
    rng = np.random.default_rng(1)
    episodes = []
    for i in range(60):
        t, segments = 0.0, []
        for label in ("A", "B" if rng.random() < 0.4 else "C", "D"):
            start = t + rng.choice([0.5, 0.0, -0.3])
            segments.append((label, "robot", max(0.0, start), max(0.0, start) + rng.uniform(1, 2)))
            t = segments[-1][3]
        episodes.append(episode(i, *segments))
    itbn = Itbn.learn(episodes, {k: "robot" for k in "ABCD"}, list("ABCD"), ItbnConfig())
    assert set(itbn.edges) == {("A", "B"), ("A", "C"), ("B", "D"), ("C", "D")}
    assert set(itbn.states(relation_node("A", "B"))) <= {"b", "m", "o", "none"}


def test_maximum_likelihood_and_bdeu_parameters(greeting, greeting_itbn):
    reward = greeting_itbn.network.get_cpds("reward")
    assert reward.get_values().tolist() == [[1.0, 0.0], [0.0, 1.0]]  # reward exactly when a response
    bdeu = Itbn.learn(greeting.episodes, greeting.actors, greeting.labels, ItbnConfig(estimator="bdeu"))
    values = bdeu.network.get_cpds("reward").get_values()
    assert 0 < values[1, 0] < 0.1 and 0.9 < values[1, 1] < 1
    # A relation node is none exactly when one of its events is absent, whatever the estimator.
    node = bdeu.network.get_cpds(relation_node("sd", "prompt"))
    states = node.state_names[relation_node("sd", "prompt")]
    assert node.values[states.index("none"), 1, 0] == 1.0
    assert node.values[states.index("none"), 1, 1] == 0.0


def test_fast_path_equals_variable_elimination(greeting):
    itbn = Itbn.learn(greeting.episodes, greeting.actors, greeting.labels, ItbnConfig(estimator="bdeu"))
    fast, slow = CompiledInference(itbn), PgmpyInference(itbn)
    checked = 0
    for candidate in itbn.events:
        others = [e for e in itbn.events if e != candidate]
        for chosen in product([False, True], repeat=len(others)):
            occurred = frozenset(e for e, keep in zip(others, chosen) if keep)
            shape = query_shape(itbn, candidate, occurred)
            for states in product(*(itbn.states(n) for n in shape.point_nodes)):
                relations = dict(zip(shape.point_nodes, states))
                for observation in ("ROBOT", "HUMAN", "NULL"):
                    posterior = fast.posterior(candidate, occurred, relations, observation)
                    if fast.joint(candidate, occurred, relations, observation).sum() < 1e-12:
                        assert posterior == 0.0  # impossible evidence rules the candidate out
                    elif checked % 3 == 0:  # variable elimination is slow: a spread-out sample
                        assert posterior == pytest.approx(
                            slow.posterior(candidate, occurred, relations, observation), abs=1e-9)
                    checked += 1
    assert checked > 300


def test_save_and_load_as_json(greeting_itbn, tmp_path):
    path = tmp_path / "itbn.json"
    path.write_text(json.dumps(greeting_itbn.to_json()))
    loaded = Itbn.from_json(json.loads(path.read_text()))
    assert loaded.edges == greeting_itbn.edges
    assert loaded.bic == pytest.approx(greeting_itbn.bic)
    for node in greeting_itbn.network.nodes():
        assert np.allclose(loaded.network.get_cpds(node).values, greeting_itbn.network.get_cpds(node).values)
    query = ("prompt", frozenset({"sd"}), {relation_node("sd", "prompt"): "b"}, "ROBOT")
    assert CompiledInference(loaded).posterior(*query) == CompiledInference(greeting_itbn).posterior(*query) == 1.0


def test_a_saved_itbn_loads_and_answers_without_pgmpy(greeting_itbn, tmp_path):
    # Rollout workers load the model and ask the compiled inference; pgmpy (which pulls in torch)
    # cost each of them seconds to import. A fresh interpreter shows what loading imports.
    path = tmp_path / "itbn.json"
    path.write_text(json.dumps(greeting_itbn.to_json()))
    query = ("prompt", frozenset({"sd"}), {relation_node("sd", "prompt"): "b"}, "ROBOT")
    script = (
        "import json, sys\n"
        "from learning.itbn import Itbn\n"
        "from learning.itbn_tables import relation_node\n"
        "from learning.itbn_inference import CompiledInference\n"
        f"itbn = Itbn.from_json(json.loads(open({str(path)!r}).read()))\n"
        f"print(CompiledInference(itbn).posterior('prompt', frozenset({{'sd'}}), {{relation_node('sd', 'prompt'): 'b'}}, 'ROBOT'))\n"
        "print(sorted(m for m in ('pgmpy', 'torch', 'pandas') if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                            cwd=Path(__file__).resolve().parents[2])
    posterior, imported = result.stdout.splitlines()
    assert float(posterior) == CompiledInference(greeting_itbn).posterior(*query)
    assert imported == "[]"
    # The pgmpy network is still there for whoever asks (the pgmpy backend, the tests above).
    assert set(Itbn.from_json(json.loads(path.read_text())).network.nodes()) == set(greeting_itbn.network.nodes())


def test_structure_picture(greeting_itbn):
    dot = greeting_itbn.to_dot()
    assert dot.startswith("digraph itbn {")
    for x, y in INTERVENTION_EDGES:
        assert f'"{x}" -> "{y}" [label="b"]' in dot
    assert "dashed" not in dot  # every precedence of the greeting is an edge
