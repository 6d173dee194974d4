"""The MSS paper's maximum-entropy policy (learning.policies.maxent.fit): the fit recovers known lambdas and matches
the demonstrations' feature expectations."""

from __future__ import annotations

import numpy as np
import pytest

from learning.policies.maxent.fit import feature_expectations, fit_maxent


def sample(weights, bias, n, rng):
    states = rng.normal(size=(n, weights.shape[1]))
    logits = states @ weights.T + bias
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    p /= p.sum(axis=1, keepdims=True)
    actions = np.array([rng.choice(len(bias), p=row) for row in p])
    return states, actions


def test_the_fit_recovers_the_lambdas_of_a_known_log_linear_policy():
    rng = np.random.default_rng(0)
    weights = rng.normal(scale=1.5, size=(4, 3))
    weights -= weights.mean(axis=0)  # the lambdas are known up to a shift common to every action
    bias = np.array([0.5, -0.5, 0.0, 0.0])
    states, actions = sample(weights, bias, 20000, rng)
    policy = fit_maxent(states, actions, 4, l2=1e-6)
    fitted = policy.weights - policy.weights.mean(axis=0)
    # Tolerance from measurement: with 20,000 samples the largest error was 0.089 (seeds 0-4).
    assert np.abs(fitted - weights).max() < 0.15
    assert np.abs((policy.bias - policy.bias.mean()) - (bias - bias.mean())).max() < 0.15


def test_the_policy_matches_the_demonstrations_feature_expectations():
    rng = np.random.default_rng(1)
    states, actions = sample(rng.normal(size=(3, 5)), np.zeros(3), 500, rng)
    l2 = 1e-3
    policy = fit_maxent(states, actions, 3, l2=l2)
    demonstrated = feature_expectations(states, np.eye(3)[actions])
    expected = feature_expectations(states, policy.probabilities(states))
    # At the optimum the gap is exactly the penalty's gradient, l2 * lambda.
    np.testing.assert_allclose(demonstrated - expected, l2 * policy.weights, atol=1e-5)
    np.testing.assert_allclose(expected, demonstrated, atol=0.01)
    # And the probabilities of each action sum, over the states, to how often it was chosen.
    np.testing.assert_allclose(policy.probabilities(states).sum(axis=0), np.bincount(actions, minlength=3),
                               atol=1e-3)


def test_separable_demonstrations_give_finite_lambdas_and_the_demonstrated_choices():
    states = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.1], [0.1, 1.0]])
    actions = np.array([0, 1, 0, 1])
    policy = fit_maxent(states, actions, 2, l2=1e-2)
    assert np.isfinite(policy.weights).all() and np.abs(policy.weights).max() < 100
    assert policy.probabilities(states).argmax(axis=1).tolist() == actions.tolist()


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="actions"):
        fit_maxent(np.zeros((2, 2)), np.array([0, 3]), 2)
    with pytest.raises(ValueError, match="states"):
        fit_maxent(np.zeros((2, 2)), np.array([0]), 2)


def test_the_allowed_choices_follow_the_demonstrated_partial_order():
    from types import SimpleNamespace

    from learning.policies.feature_state import Decisions, allowed_choices, demonstrated_precedence

    labels = ["on", "water", "sugar", "milk", "off"]

    def episode(order):
        return SimpleNamespace(segments=[SimpleNamespace(label=x, start_frame=10 * k) for k, x in enumerate(order)])

    demos = [episode(["on", "water", "sugar", "milk", "off"]), episode(["on", "water", "milk", "sugar", "off"])]
    before = demonstrated_precedence(demos, labels)
    assert before[0, 1] and before[1, 2] and before[1, 3] and before[3, 4] and not before[2, 3] and not before[3, 2]
    # One held-out episode's decisions: on, water, milk, sugar, off.
    actions = np.array([0, 1, 3, 2, 4])
    decisions = Decisions(np.zeros((5, 1)), np.zeros((5, 1)), actions, np.zeros(5, dtype=int))
    allowed = allowed_choices(decisions, before)
    assert allowed.tolist() == [
        [True, False, False, False, False],
        [False, True, False, False, False],
        [False, False, True, True, False],  # after water: sugar or milk
        [False, False, True, False, False],
        [False, False, False, False, True],
    ]


def test_a_repeated_sub_task_is_allowed_again_in_its_turn_and_no_more_often_than_demonstrated():
    from types import SimpleNamespace

    from learning.policies.feature_policy import demonstrated_counts, instance_requirements
    from learning.policies.feature_state import Decisions, allowed_choices, demonstrated_precedence

    labels = ["water", "sugar", "stir", "off"]

    def episode(order):
        return SimpleNamespace(segments=[SimpleNamespace(label=x, start_frame=10 * k, start_s=k, end_s=k + 0.5)
                                         for k, x in enumerate(order)])

    # two_sugars as its demonstrations vary it: each sugar followed by a stir, the second after the first stir.
    demos = [episode(["water", "sugar", "stir", "sugar", "stir", "off"]),
             episode(["sugar", "water", "stir", "sugar", "stir", "off"])]
    before = demonstrated_precedence(demos, labels)
    # First instances: the first sugar came before the first stir in both, though the last stir came last.
    assert before[1, 2] and not before[2, 1] and not before[0, 1]
    counts = demonstrated_counts(demos)
    assert counts == {"off": 1, "stir": 2, "sugar": 2, "water": 1}
    # One held-out episode: water, sugar, stir, sugar, stir, off.
    actions = np.array([0, 1, 2, 1, 2, 3])
    decisions = Decisions(np.zeros((6, 1)), np.zeros((6, 1)), actions, np.zeros(6, dtype=int))
    allowed = allowed_choices(decisions, before, labels, [counts[label] for label in labels],
                              instance_requirements(demos, first=1))
    assert allowed.tolist() == [
        [True, True, False, False],
        [False, True, False, False],
        [False, False, True, False],  # after water and a sugar: the first stir, not yet the second sugar
        [False, True, False, False],  # the second sugar, now that a stir is done; not yet the end
        [False, False, True, False],  # the second stir; no third sugar
        [False, False, False, True],
    ]
    # As before, when nothing repeats (one of each): the same decisions never allow a second sugar.
    once = allowed_choices(decisions, before)
    assert not once[3, 1]
