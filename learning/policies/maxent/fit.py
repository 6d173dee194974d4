"""The feature-constrained maximum-entropy policy of the MSS paper (section III-B, equation 6).

``pi(a | s) = exp(sum_i lambda_i f_i(s, a)) / Z(s)``, with the features ``f_{k,b}(s, a) = s_k [a = b]``
(each state feature paired with each action) and a bias per action. Among all policies whose
feature expectations match the demonstrations', this log-linear one has the largest entropy; its
lambdas are the maximum-likelihood fit of the log-linear model, whose gradient is exactly the gap
between the demonstrations' feature expectations and the policy's. We fit it with L-BFGS
(scipy.optimize) under an L2 penalty ``l2 / 2 * |lambda|^2`` on the weights (not the biases): the
Gaussian prior that keeps the lambdas finite when the demonstrations separate the actions
perfectly, which with a few demonstrations they do (without it the likelihood has no maximum).
The price is that the expectations match up to ``l2 * lambda`` (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.special import log_softmax, softmax


@dataclass(frozen=True)
class MaxEntPolicy:
    """The fitted lambdas: ``weights`` (actions, state features) and ``bias`` (actions)."""

    weights: np.ndarray
    bias: np.ndarray

    def logits(self, states: np.ndarray) -> np.ndarray:
        return np.atleast_2d(states) @ self.weights.T + self.bias

    def probabilities(self, states: np.ndarray) -> np.ndarray:
        return softmax(self.logits(states), axis=1)


def _unpack(theta: np.ndarray, actions: int, dims: int) -> tuple[np.ndarray, np.ndarray]:
    return theta[:actions * dims].reshape(actions, dims), theta[actions * dims:]


def fit_maxent(states: np.ndarray, actions: np.ndarray, n_actions: int, l2: float = 1e-2,
               max_iterations: int = 500) -> MaxEntPolicy:
    """Fit the lambdas to state-action pairs (``states`` (n, d), ``actions`` (n,) in ``[0, n_actions)``)."""
    states = np.asarray(states, dtype=np.float64)
    actions = np.asarray(actions, dtype=np.int64)
    if states.ndim != 2 or len(states) != len(actions) or len(states) == 0:
        raise ValueError("states must be (n, d) with one action each, n >= 1")
    if actions.min() < 0 or actions.max() >= n_actions:
        raise ValueError(f"actions must lie in [0, {n_actions})")
    n, dims = states.shape
    chosen = np.zeros((n, n_actions))
    chosen[np.arange(n), actions] = 1.0

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        weights, bias = _unpack(theta, n_actions, dims)
        logits = states @ weights.T + bias
        log_p = log_softmax(logits, axis=1)
        loss = -float(log_p[np.arange(n), actions].sum()) / n + 0.5 * l2 * float((weights ** 2).sum())
        gap = (np.exp(log_p) - chosen) / n  # the policy's feature expectations less the demonstrations'
        grad_w = gap.T @ states + l2 * weights
        return loss, np.concatenate([grad_w.ravel(), gap.sum(axis=0)])

    result = minimize(objective, np.zeros(n_actions * (dims + 1)), jac=True, method="L-BFGS-B",
                      options={"maxiter": max_iterations, "gtol": 1e-9})
    weights, bias = _unpack(result.x, n_actions, dims)
    return MaxEntPolicy(weights, bias)


def feature_expectations(states: np.ndarray, distribution: np.ndarray) -> np.ndarray:
    """``E[f_{k,b}] = mean over states of s_k * P(b | s)``: (actions, features), for a distribution over
    actions per state (the policy's probabilities, or the demonstrations' one-hot choices)."""
    return np.asarray(distribution).T @ np.asarray(states) / len(states)
