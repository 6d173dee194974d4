"""The MSS paper's behaviour-cloning network: a small MLP on the feature state, trained on 70% of the
demonstrations and stopped early on the other 30%."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BcPolicy:
    """The paper's behaviour-cloning baseline: a small network on the same states."""

    network: object

    def probabilities(self, states: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            return torch.softmax(self.network(torch.from_numpy(np.atleast_2d(states).astype(np.float32))),
                                 dim=1).numpy()


BC_HIDDEN = 64


def bc_network(inputs: int, n_actions: int):
    import torch

    return torch.nn.Sequential(torch.nn.Linear(inputs, BC_HIDDEN), torch.nn.ReLU(), torch.nn.Linear(BC_HIDDEN, n_actions))


def fit_bc(states: np.ndarray, actions: np.ndarray, episodes: np.ndarray, n_actions: int, seed: int = 0,
           patience: int = 20, max_epochs: int = 2000) -> BcPolicy:
    """Behaviour cloning as the paper ran it: 70% of the demonstrations to train on, 30% to validate,
    Adam, stopped when the validation loss has not fallen for ``patience`` epochs (the best weights kept)."""
    from learning.threads import torch_threads

    with torch_threads(1):  # a small network: more threads only spin against each other
        return _fit_bc(states, actions, episodes, n_actions, seed, patience, max_epochs)


def _fit_bc(states: np.ndarray, actions: np.ndarray, episodes: np.ndarray, n_actions: int, seed: int,
            patience: int, max_epochs: int) -> BcPolicy:
    import copy

    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    demos = rng.permutation(np.unique(episodes))
    validation_count = max(1, int(round(0.3 * len(demos)))) if len(demos) > 1 else 0
    validation = np.isin(episodes, demos[:validation_count])
    train = ~validation
    network = bc_network(states.shape[1], n_actions)
    optimiser = torch.optim.Adam(network.parameters(), lr=1e-3)
    x = torch.from_numpy(states.astype(np.float32))
    y = torch.from_numpy(actions)
    loss_fn = torch.nn.CrossEntropyLoss()
    best, best_state, waited = float("inf"), copy.deepcopy(network.state_dict()), 0
    for _ in range(max_epochs):
        network.train()
        loss = loss_fn(network(x[train]), y[train])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if not validation.any():
            continue
        network.eval()
        with torch.no_grad():
            valid = float(loss_fn(network(x[validation]), y[validation]))
        if valid < best - 1e-6:
            best, best_state, waited = valid, copy.deepcopy(network.state_dict()), 0
        else:
            waited += 1
            if waited >= patience:
                break
    network.load_state_dict(best_state)
    network.eval()
    return BcPolicy(network)
