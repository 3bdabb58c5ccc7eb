"""Level-Based Foraging as a joint env: the adapter, the termination/truncation split, the pairwise features."""

import gymnasium as gym
import numpy as np
import pytest

import sb3_gaxnet  # noqa: F401  (registers LBF-Foraging-8x8-2p-2f-coop-v3)
from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.lbf import FORAGING_ID, ForagingParallelEnv, foraging_pair_features

pytest.importorskip("lbforaging")


def test_pair_features_are_the_other_agent_relative_to_each_agent():
    env = gym.make(FORAGING_ID)
    obs, _ = env.reset(seed=3)
    lbf = env.unwrapped.env.env  # the adapter's LBF env
    positions = np.array([player.position for player in lbf.players], dtype=np.float32)
    levels = np.array([player.level for player in lbf.players], dtype=np.float32)
    assert obs["others"].shape == (2, 1, 3) and env.unwrapped.max_episode_steps == 50
    for n, m in ((0, 1), (1, 0)):
        np.testing.assert_array_equal(obs["others"][n, 0], [*(positions[m] - positions[n]), levels[m]])
    np.testing.assert_array_equal(obs["observable"], [[1.0], [1.0]])
    unseen = np.array([1, 1, 2, -1, -1, 0, 3, 3, 1, -1, -1, 0], np.float32)  # the other agent at (-1, -1): not seen
    others, seen = foraging_pair_features(unseen, 0)
    np.testing.assert_array_equal(seen, [0.0])
    np.testing.assert_array_equal(others, [[0, 0, 0]])


def test_the_step_limit_is_a_truncation_and_collecting_everything_a_termination():
    env = ForagingParallelEnv()
    env.reset(seed=0)
    for _ in range(50):  # nobody moves: the food stays, the episode hits the limit
        _, rewards, terminations, truncations, _ = env.step(dict.fromkeys(env.possible_agents, 0))
    assert all(truncations.values()) and not any(terminations.values()) and env.agents == []
    env.reset(seed=0)
    env.env.field[:] = 0  # as if every food were collected
    _, _, terminations, truncations, _ = env.step(dict.fromkeys(env.possible_agents, 0))
    assert all(terminations.values()) and not any(truncations.values())


def _first_food_collected(env: ForagingParallelEnv):
    """Resets ``env``, removes one food of two as if collected and steps once: the observations then, and the remaining
    food's (y, x, level)."""
    env.reset(seed=0)
    lbf = env.env
    (y, x), (y2, x2) = zip(*np.nonzero(lbf.field))
    lbf.field[y, x] = 0  # as if the first food were collected
    observations, *_ = env.step(dict.fromkeys(env.possible_agents, 0))
    return observations, [y2, x2, lbf.field[y2, x2]]


def test_an_empty_food_slot_repeats_the_food_in_view_and_lbf_keeps_its_own():
    observations, remaining = _first_food_collected(ForagingParallelEnv())
    for own in observations.values():  # both slots hold the remaining food; the players are untouched
        np.testing.assert_array_equal(own[:6], remaining * 2)
    observations, remaining = _first_food_collected(ForagingParallelEnv(empty_food="lbf"))
    for own in observations.values():
        np.testing.assert_array_equal(own[:6], [*remaining, -1, -1, 0])
    env = ForagingParallelEnv()
    observations, _ = env.reset(seed=0)
    env.env.field[:] = 0  # nothing in view: LBF's observation stays
    observations, *_ = env.step(dict.fromkeys(env.possible_agents, 0))
    np.testing.assert_array_equal(observations["agent_0"][:6], [-1, -1, 0, -1, -1, 0])
    with pytest.raises(ValueError, match=r"empty_food must be one of .*'repeat'.*got 'zero'"):
        ForagingParallelEnv(empty_food="zero")


def test_qmix_and_gaxnet_train_on_foraging():
    for policy in ("RNNPolicy", "GAXNetPolicy"):
        model = GAXNetQMIX(policy, FORAGING_ID, batch_size=2, buffer_size=10, seed=0, policy_kwargs={"share_parameters": True})
        model.learn(120)
        assert model.n_updates > 0
