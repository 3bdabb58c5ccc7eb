"""The parameter-sharing PPO baseline: SuperSuit env with working seeds, the joint-env adapter, the example."""

import os
import pathlib
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_gaxnet.ps_ppo import MAPPO, SeededVecEnv, SharedPolicyActor, flat_observations, make_ps_ppo_env
from uav_urllc import GreedyChasePolicy, UAVURLLCVecEnv, uav_urllc_v0

ROOT = pathlib.Path(__file__).resolve().parents[1]
SMALL_PPO = {"n_steps": 40, "batch_size": 80, "n_epochs": 2}
ONE_THREAD = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _train(seed: int) -> dict:
    model = PPO("MlpPolicy", make_ps_ppo_env(n_envs=1), seed=seed, **SMALL_PPO)
    model.learn(320)  # two rollouts of 40 slots x 4 agents
    assert model.num_timesteps == 320
    return {key: value.clone() for key, value in model.policy.state_dict().items()}


def test_ppo_seed_reproducible():
    first, same, other = _train(3), _train(3), _train(4)
    assert first.keys() == same.keys() == other.keys()
    for key in first:
        assert np.array_equal(first[key].numpy(), same[key].numpy()), key
    assert any(not np.array_equal(first[key].numpy(), other[key].numpy()) for key in first)


def _rollout(env, seed: int, actions: np.ndarray) -> np.ndarray:
    env.seed(seed)
    observations = [env.reset()]
    for action in actions:
        observations.append(env.step(action)[0])
    return np.stack(observations)


def test_seeded_env_replays_and_matches_the_joint_env():
    env = make_ps_ppo_env(n_envs=2)
    assert env.num_envs == 8 and env.observation_space.shape == (23,)
    assert env.seed(7) == [7] * 4 + [8] * 4
    actions = np.random.default_rng(0).integers(0, 8, size=(45, 8))  # past two episode ends
    first = _rollout(env, 7, actions)
    assert np.array_equal(first, _rollout(env, 7, actions))
    assert not np.array_equal(first[0], _rollout(env, 8, actions)[0])
    # Without a new seed, reset() continues the random streams: a new episode.
    assert not np.array_equal(env.reset(), first[0])

    # Copy j replays environment j of the joint VecEnv seeded 7, and the PettingZoo env seeded 7 + j.
    joint = UAVURLLCVecEnv(2)
    joint.seed(7)
    assert np.array_equal(first[0], flat_observations(joint.reset()).reshape(8, 23))
    pz_obs, _ = uav_urllc_v0.parallel_env().reset(seed=8)
    assert np.array_equal(first[0][4:], np.stack([pz_obs[agent] for agent in sorted(pz_obs)]))


@pytest.mark.parametrize("time_feature", [True, False])
def test_episode_end_is_terminal_or_a_time_limit_and_monitored(time_feature):
    env = make_ps_ppo_env(n_envs=1, seed=0, n_uavs=3, max_cycles=5, time_feature=time_feature)
    assert env.num_envs == 3 and env.observation_space.shape == (18 + time_feature,)
    env.reset()
    total = 0.0
    for slot in range(1, 6):
        obs, rewards, dones, infos = env.step(np.zeros(3, dtype=np.int64))
        assert np.all(rewards == rewards[0])  # the team reward, to every agent
        total += float(rewards[0])
        assert dones.dtype == bool and dones.tolist() == [slot == 5] * 3
    for info in infos:
        assert info["TimeLimit.truncated"] is not time_feature  # with the remaining time as an input, a true end
        assert info["terminal_observation"].shape == (18 + time_feature,)
        assert info["episode"]["l"] == 5 and info["episode"]["r"] == pytest.approx(total, abs=1e-5)


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_envs must be an integer >= 1, got 0"):
        make_ps_ppo_env(n_envs=0)
    with pytest.raises(TypeError, match="got UAVURLLCVecEnv"):
        SeededVecEnv(UAVURLLCVecEnv(1))


def test_supersuit_is_imported_lazily():
    code = (
        "import sys; sys.modules['supersuit'] = None\n"
        "import sb3_gaxnet.ps_ppo as ps\n"
        "try:\n    ps.make_ps_ppo_env()\nexcept ImportError as error:\n    print(error)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ONE_THREAD, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "pip install -c constraints.txt -e '.[baselines]' (from the checkout)" in result.stdout


def test_flat_observations_equal_pettingzoo():
    joint_env, pz_env = gym.make("UAVURLLC-v0"), uav_urllc_v0.parallel_env()
    joint_obs, _ = joint_env.reset(seed=11)
    pz_obs, _ = pz_env.reset(seed=11)
    greedy, flags = GreedyChasePolicy(), set()
    while pz_env.agents:
        flat = flat_observations(joint_obs)
        assert flat.dtype == np.float32 and flat.shape == (4, 23)
        assert np.array_equal(flat, np.stack([pz_obs[agent] for agent in pz_env.possible_agents]))
        flags.update(np.unique(joint_obs["observable"]).tolist())
        action, _ = greedy.predict(joint_obs)
        joint_obs, *_ = joint_env.step(action)
        pz_obs, *_ = pz_env.step({agent: action[i] for i, agent in enumerate(pz_env.possible_agents)})
    assert flags == {0.0, 1.0}  # the episode covered both unseen and seen neighbours
    with pytest.raises(ValueError, match="keys"):
        flat_observations({"own": joint_obs["own"]})


def test_shared_policy_actor_on_the_joint_env():
    model = PPO("MlpPolicy", make_ps_ppo_env(n_envs=1), seed=0)  # untrained: a fixed, non-trivial policy
    actor = SharedPolicyActor(model)
    joint = UAVURLLCVecEnv(4)
    joint.seed(20)
    obs = joint.reset()
    actions, state = actor.predict(obs, deterministic=True)
    assert state is None and actions.dtype == np.int64 and actions.shape == (4, 4)
    single, _ = actor.predict({key: value[2] for key, value in obs.items()}, deterministic=True)
    assert single.dtype == np.int64 and single.shape == (4,) and np.array_equal(single, actions[2])

    # evaluate_policy on the joint env = the shared policy run agent by agent in the PettingZoo env.
    joint.seed(20)
    returns, lengths = evaluate_policy(
        actor, joint, n_eval_episodes=4, deterministic=True, return_episode_rewards=True, warn=False
    )
    assert lengths == [20] * 4
    expected = []
    for i in range(4):
        pz_env = uav_urllc_v0.parallel_env()
        pz_obs, _ = pz_env.reset(seed=20 + i)
        total = 0.0
        while pz_env.agents:
            pz_actions = {agent: model.predict(pz_obs[agent], deterministic=True)[0] for agent in pz_env.agents}
            pz_obs, rewards, *_ = pz_env.step(pz_actions)
            total += rewards["uav_0"]
        expected.append(total)
    assert returns == pytest.approx(expected, abs=1e-4)

    with pytest.raises(ValueError, match="observations of size 23"):
        actor.predict(UAVURLLCVecEnv(1, n_uavs=3).reset())


def test_example_script_runs():
    script = ROOT / "examples" / "ps_ppo_baseline.py"
    result = subprocess.run(
        [sys.executable, str(script), "--timesteps", "300", "--eval-episodes", "8"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=ONE_THREAD,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert "PS-PPO after 2560 agent-steps: mean team return" in result.stdout


def _train_mappo(seed: int) -> MAPPO:
    model = MAPPO("StateCriticPolicy", make_ps_ppo_env(n_envs=2, seed=seed, with_state=True), seed=seed, **SMALL_PPO)
    model.learn(2560)  # eight rollouts of 40 slots x 8 agents
    return model


def test_mappo_critic_reads_the_state_and_its_actor_does_not():
    model = _train_mappo(0)
    state_dim = uav_urllc_v0.parallel_env().state_space.shape[0]
    assert model.policy.actor_dim == 23 and model.observation_space.shape == (23 + state_dim,)
    env = make_ps_ppo_env(n_envs=1, seed=5, with_state=True)
    observation = env.reset()
    np.testing.assert_array_equal(observation[:, 23:], np.tile(env.venv.venv.venv.vec_envs[0].par_env.state(), (4, 1)))
    changed = observation.copy()
    changed[:, 23:] = np.random.default_rng(0).normal(size=changed[:, 23:].shape)  # another global state
    policy = model.policy
    with th.no_grad():
        before, after = (policy.obs_to_tensor(x)[0] for x in (observation, changed))
        logits = [policy.get_distribution(x).distribution.logits for x in (before, after)]
        assert th.equal(*logits)
        assert not th.allclose(policy.predict_values(before), policy.predict_values(after))
    # decentralised acting: the joint-env actor gives the policy zeros where the state goes
    joint = UAVURLLCVecEnv(2)
    joint.seed(1)
    actions, _ = SharedPolicyActor(model).predict(joint.reset(), deterministic=True)
    assert actions.shape == (2, 4)


def test_mappo_seeding_gives_identical_runs():
    first, same, other = (_train_mappo(seed).policy.state_dict() for seed in (3, 3, 4))
    assert all(th.equal(first[key], same[key]) for key in first)
    assert any(not th.equal(first[key], other[key]) for key in first)


def test_mappo_needs_the_size_of_the_agents_observation():
    with pytest.raises(ValueError, match=r"StateCriticPolicy needs actor_dim"):
        MAPPO("StateCriticPolicy", make_ps_ppo_env(n_envs=1), **SMALL_PPO)


def test_normalised_observations_reach_the_joint_env_actor():
    model = PPO("MlpPolicy", make_ps_ppo_env(n_envs=1, seed=0, normalize=True), seed=0, **SMALL_PPO)
    model.learn(320)
    actor = SharedPolicyActor(model)
    joint = UAVURLLCVecEnv(1)
    joint.seed(2)
    observation = joint.reset()
    flat = flat_observations(observation)[0]
    expected, _ = model.predict(model.get_vec_normalize_env().normalize_obs(flat), deterministic=True)
    np.testing.assert_array_equal(actor.predict(observation, deterministic=True)[0][0], expected)
