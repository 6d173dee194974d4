"""The dm_env environments: dm_env's own interface checks (its test mixin), and an episode played
by the protocol through them."""

from __future__ import annotations

import unittest

import numpy as np
from dm_env import test_utils

from execution.dm_envs import load

SMALL = dict(width=32, height=24)
# Longer than the demonstrators' waits (5.5 s) in windows of 7 frames at 15 fps.
WAIT_WINDOWS = int(np.ceil(5.5 / (7 / 15)))


def protocol(actions: tuple[str, ...]) -> list[int]:
    """A greeting to a participant who never answers: sd, a prompt, then abort, with waits between."""
    plan = ["sd"] + ["wait"] * WAIT_WINDOWS + ["prompt"] + ["wait"] * WAIT_WINDOWS + ["abort"] + ["wait"] * 20
    return [actions.index(label) for label in plan]


class GreetingEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's checks of the specs and of the first steps (the whole episode: the test below)."""

    def make_object_under_test(self):
        return load("greeting", seed=1, **SMALL)

    def make_action_sequence(self):
        actions = self.environment.actions
        yield from [actions.index("sd")] + [actions.index("wait")] * 3


class TeaEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's checks on tea: a few windows of starting the first sub-task and waiting."""

    def make_object_under_test(self):
        return load("tea", seed=1, **SMALL)

    def make_action_sequence(self):
        actions = self.environment.actions
        yield from [actions.index("turn_on_oven")] + [actions.index("wait")] * 3


def test_a_greeting_episode_played_by_the_protocol_ends_and_a_seed_repeats_its_episode():
    env = load("greeting", seed=1, **SMALL)
    spec = env.observation_spec()
    assert spec["frames"].shape == (20, 24, 32, 3) and spec["frames"].dtype == np.uint8
    assert env.action_spec().num_values == len(env.actions) and env.actions[0] == "wait"
    first = env.reset()
    assert first.first() and first.reward is None and first.discount is None
    for action in protocol(env.actions):
        step = env.step(action)
        if step.last():
            break
    # sd, a prompt, then abort: the episode ends on the protocol's last action, well before the time limit.
    assert step.last() and step.discount == 0.0 and step.reward in (0.0, 1.0)
    assert step.observation["time"][0] < env.gym_env.max_duration_s
    assert env.step(0).first()  # the step after the last starts a new episode
    again = load("greeting", seed=1, **SMALL)
    assert np.array_equal(again.reset().observation["frames"], first.observation["frames"])
    env.close()
    again.close()
