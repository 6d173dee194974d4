"""The gymnasium environments: gymnasium's own checker, and an episode played by the protocol."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import execution.envs  # noqa: F401  (registers the environments)


# TeaMaking-v0 is slow (about 12 s): in CI, tests/execution/test_dm_envs.py checks the tea
# environment's contract with dm_env's own test mixin.
@pytest.mark.parametrize("env_id", ["Greeting-v0", pytest.param("TeaMaking-v0", marks=pytest.mark.slow)])
def test_the_environments_pass_gymnasiums_checker(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=32, height=24)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker reports problems as warnings
        check_env(env.unwrapped)
    assert env.spec.max_episode_steps > 0
    env.close()


def test_a_greeting_episode_played_by_the_protocol_succeeds():
    env = gym.make("Greeting-v0", width=32, height=24)
    actions = env.unwrapped.actions
    observation, info = env.reset(seed=1, options={"response": ()})  # a participant who never answers
    assert observation["frames"].shape == (20, 24, 32, 3) and observation["audio"].dtype == np.float32
    assert info["is_success"] is False
    wait_windows = int(np.ceil(5.5 / (7 / 15)))  # longer than the demonstrators' waits
    plan = ["sd"] + ["wait"] * wait_windows + ["prompt"] + ["wait"] * wait_windows + ["abort"]
    plan += ["wait"] * 20
    for step, label in enumerate(plan):
        observation, reward, terminated, truncated, info = env.step(actions.index(label))
        if step == 1:
            assert env.step(actions.index("prompt"))[4]["action_ignored"], "the robot is still greeting"
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["actions"] == ["sd", "prompt", "abort"] and info["is_success"] and reward == 1.0
    assert observation["time"][0] > 10.0
    env.close()
