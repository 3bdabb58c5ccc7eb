"""The scripted greedy reference, random play, and SB3's own algorithms on the single-UAV env."""

import numpy as np
import pytest
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.evaluation import evaluate_policy

from uav_urllc import GreedyChasePolicy, UAVURLLCConfig, UAVURLLCVecEnv


def _play(policy, n_episodes=100, seed=0, **config):
    venv = UAVURLLCVecEnv(n_episodes, **config)
    venv.seed(seed)
    obs = venv.reset()
    returns, collisions = np.zeros(n_episodes), np.zeros(n_episodes)
    for _ in range(venv.config.episode_length):
        obs, rewards, _, infos = venv.step(policy(obs))
        returns += rewards
        collisions += [info["collisions"] for info in infos]
    return returns.mean(), collisions.mean()


def _random(seed=0):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.integers(0, 8, obs["own"].shape[:2])


def test_greedy_chase_meets_its_reference_figures():
    greedy = GreedyChasePolicy()
    greedy_return, greedy_collisions = _play(lambda obs: greedy.predict(obs)[0])
    random_return, _ = _play(_random())
    assert greedy_return >= 25.0 and greedy_collisions <= 0.1
    assert 1.0 < random_return < 3.0
    assert greedy_return - random_return > 20.0


def test_greedy_chase_with_a_static_target_reaches_the_optimum():
    greedy = GreedyChasePolicy(UAVURLLCConfig(target_motion="static"))
    greedy_return, collisions = _play(lambda obs: greedy.predict(obs)[0], n_episodes=10, target_motion="static")
    assert greedy_return == pytest.approx(30.6) and collisions == 0


def test_greedy_handles_unbatched_observations_and_evaluate_policy():
    import gymnasium as gym

    env = gym.make("UAVURLLC-v0")
    obs, _ = env.reset(seed=0)
    action, state = GreedyChasePolicy().predict(obs)
    assert action.shape == (4,) and state is None and env.action_space.contains(action)
    mean, _ = evaluate_policy(GreedyChasePolicy(), UAVURLLCVecEnv(4), n_eval_episodes=8, warn=False)
    assert mean > 25


def test_dqn_trains_on_the_single_uav_env():
    model = DQN("MlpPolicy", "UAVURLLCSingle-v0", learning_starts=200, buffer_size=5000, seed=0, device="cpu")
    model.learn(3000)
    mean, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=3)
    assert np.isfinite(mean)


def test_ppo_trains_on_the_single_uav_env():
    model = PPO("MlpPolicy", "UAVURLLCSingle-v0", n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(1024)
    assert model.num_timesteps >= 1024
