"""Shared test set-up: ``tests/`` is on ``sys.path`` (pytest puts a conftest's folder there), so the
fixture writers ``greeting_segments`` and ``tea_segments`` import from any test folder."""

import logging

import pytest


@pytest.fixture(scope="session")
def ray_session():
    """One local Ray of 2 CPUs for the whole run (Ray takes seconds to start); the Ray executor uses
    a Ray this process started as it is. Skips where the ``ray`` extra is not installed."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level=logging.ERROR)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def tiny_tea(tmp_path_factory):
    """Four 32x32 tea demonstrations of the first two sub-tasks by two demonstrators (the feature
    tests' dataset, generated once per run)."""
    from sim.tasks.tea.dataset import generate_tea

    out = tmp_path_factory.mktemp("tea-features") / "data"
    generate_tea(out, 4, seed=11, width=32, height=32, demonstrators=2, subtasks=2, workers=2, progress=False)
    return out
