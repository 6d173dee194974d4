"""Allen's interval algebra: the 13 relations, tolerance, inverses, vectorised form, composition."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learning.intervals import (
    COMPOSITION, RELATIONS, SIGNATURES, compose, conceptual_distance, inverse, is_consistent,
    nearest_relation, relation, relation_matrix, temporal_distance,
)

# a = (2, 5) against a b chosen for each relation, exactly.
CONSTRUCTED = {
    "b": (6, 8), "bi": (0, 1), "m": (5, 7), "mi": (0, 2), "o": (3, 7), "oi": (0, 3), "s": (2, 7),
    "si": (2, 3), "d": (1, 6), "di": (3, 4), "f": (1, 5), "fi": (3, 5), "e": (2, 5),
}


@pytest.mark.parametrize("code", RELATIONS)
def test_each_relation_from_constructed_intervals(code):
    assert relation((2, 5), CONSTRUCTED[code]) == code
    assert relation(CONSTRUCTED[code], (2, 5)) == inverse(code)


def test_constructed_cases_cover_all_thirteen():
    assert sorted(relation((2, 5), b) for b in CONSTRUCTED.values()) == sorted(RELATIONS)
    assert len(set(RELATIONS)) == 13


def test_tolerance_reads_frame_rounded_labels_as_seen():
    a = (0.0, 1.0)
    assert relation(a, (1.05, 2.0), eps=0.0) == "b"
    assert relation(a, (1.05, 2.0), eps=0.1) == "m"
    assert relation(a, (0.95, 2.0), eps=0.0) == "o"
    assert relation(a, (0.95, 2.0), eps=0.1) == "m"
    assert relation(a, (0.06, 2.0), eps=0.1) == "s"
    assert relation(a, (-0.5, 1.08), eps=0.1) == "f"
    assert relation(a, (0.04, 0.97), eps=0.1) == "e"
    assert relation(a, (0.04, 0.97), eps=0.0) == "di"
    assert relation(a, (1.2, 2.0), eps=0.1) == "b"  # beyond the tolerance


def test_invalid_inputs_are_refused():
    with pytest.raises(ValueError, match="start must not be after end"):
        relation((2, 1), (0, 1))
    with pytest.raises(ValueError, match="eps"):
        relation((0, 1), (0, 1), eps=-1)
    with pytest.raises(ValueError, match="unknown Allen relation"):
        inverse("x")


def test_temporal_distance_is_equation_one():
    assert temporal_distance((2, 5), (6, 8)) == (4.0, 3.0, 1.0, 6.0)


intervals = st.tuples(st.floats(-50, 50, allow_nan=False), st.floats(0, 20, allow_nan=False)).map(
    lambda pair: (pair[0], pair[0] + pair[1]))
tolerances = st.sampled_from([0.0, 0.05, 0.1, 0.5, 2.0])


@settings(max_examples=300, deadline=None)
@given(intervals, intervals, tolerances)
def test_exactly_one_relation_and_inverse_symmetry(a, b, eps):
    code = relation(a, b, eps)
    assert code in RELATIONS
    assert relation(b, a, eps) == inverse(code)
    assert inverse(inverse(code)) == code


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.integers(0, 6), st.integers(0, 6)), st.tuples(st.integers(0, 6), st.integers(0, 6)))
def test_exact_relation_matches_the_signs_of_the_temporal_distance(a, b):
    a, b = tuple(sorted(a)), tuple(sorted(b))
    signs = tuple(int(np.sign(x)) for x in temporal_distance(a, b))
    code = relation(a, b)
    if a[0] < a[1] and b[0] < b[1]:  # points have ambiguous signatures
        assert SIGNATURES[code] == signs


@settings(max_examples=60, deadline=None)
@given(st.lists(intervals, min_size=1, max_size=12), tolerances)
def test_vectorised_equals_scalar(many, eps):
    matrix = relation_matrix(many, eps)
    assert matrix.shape == (len(many), len(many))
    for i, a in enumerate(many):
        for j, b in enumerate(many):
            assert matrix[i, j] == relation(a, b, eps)


def test_vectorised_form_handles_many_intervals_at_once():
    rng = np.random.default_rng(0)
    starts = rng.uniform(0, 100, 400)
    many = np.stack([starts, starts + rng.uniform(0, 10, 400)], axis=1)
    matrix = relation_matrix(many, 0.1)
    assert matrix.shape == (400, 400)
    assert all(matrix[i, i] == "e" for i in range(400))
    assert all(matrix[j, i] == inverse(matrix[i, j]) for i, j in rng.integers(0, 400, size=(200, 2)))


def test_composition_table_is_allens():
    assert sum(len(v) for v in COMPOSITION.values()) == 409  # Allen (1983), Table 4
    assert compose("b", "b") == {"b"}
    assert compose("m", "m") == {"b"}
    assert compose("o", "o") == {"b", "m", "o"}
    assert compose("d", "di") == set(RELATIONS)
    assert compose("s", "d") == {"d"}
    assert compose("b", "bi") == set(RELATIONS)
    for code in RELATIONS:
        assert compose(code, "e") == {code} == compose("e", code)


@pytest.mark.parametrize("first", RELATIONS)
def test_composition_respects_converses(first):
    for second in RELATIONS:
        assert compose(inverse(second), inverse(first)) == {inverse(c) for c in compose(first, second)}


def test_consistency_check():
    assert is_consistent({("a", "b"): "b", ("b", "c"): "m", ("a", "c"): "b"})
    assert not is_consistent({("a", "b"): "b", ("b", "c"): "b", ("a", "c"): "bi"})
    assert not is_consistent({("a", "b"): "d", ("b", "c"): "d", ("c", "a"): "d"})
    assert is_consistent({("a", "b"): {"b", "m"}, ("b", "c"): "o", ("a", "c"): {"b", "o"}})


def test_conceptual_neighbourhood():
    assert conceptual_distance("b", "m") == 1
    assert conceptual_distance("m", "o") == 1
    assert conceptual_distance("b", "o") == 2
    assert conceptual_distance("b", "bi") == 8
    assert nearest_relation("o", {"b", "d"}, max_steps=2) == "b"
    assert nearest_relation("bi", {"b", "m"}, max_steps=2) is None
    assert nearest_relation("m", {"m"}, max_steps=0) == "m"
