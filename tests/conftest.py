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
