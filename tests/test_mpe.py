"""MPE's cooperative navigation as a joint env, and the cooperative benchmark command on it."""

import json

import gymnasium as gym
import numpy as np
import pytest

import sb3_gaxnet  # noqa: F401  (registers MPESimpleSpread-v4)
from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.evaluation import RandomPolicy
from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID, make_simple_spread, spread_pair_features
from sb3_gaxnet.reproduce import cooperative
from sb3_gaxnet.tasks import evaluate_returns

mpe2 = pytest.importorskip("mpe2")


def test_simple_spread_is_decentralised_with_relative_positions():
    env = gym.make(SIMPLE_SPREAD_ID)
    obs, _ = env.reset(seed=4)
    assert obs["own"].shape == (3, 19) and obs["others"].shape == (3, 2, 2) and obs["state"].shape == (55,)  # with the time
    assert env.unwrapped.max_episode_steps == 25 and env.unwrapped.own_views == ()
    world = env.unwrapped.env.unwrapped.world
    positions = np.array([agent.state.p_pos for agent in world.agents])
    for n, others in enumerate([[1, 2], [0, 2], [0, 1]]):
        # agent n's pairwise features are where the others are, relative to n, read from n's own observation
        np.testing.assert_allclose(obs["others"][n], positions[others] - positions[n], rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(obs["observable"][n], [1, 1])
    with pytest.raises(ValueError, match="6N values, got 7"):
        spread_pair_features(np.zeros(7, np.float32), 0)


def test_simple_spread_reward_is_the_sum_over_agents():
    joint = make_simple_spread()
    reference = mpe2.simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=False)
    joint.reset(seed=2)
    reference.reset(seed=2)
    for t in range(25):
        action = np.array([t % 5, (t + 1) % 5, (t + 3) % 5])
        _, reward, terminated, truncated, info = joint.step(action)
        _, rewards, _, _, _ = reference.step({agent: int(a) for agent, a in zip(reference.possible_agents, action)})
        assert reward == pytest.approx(sum(rewards.values()))
        assert set(info["agents"]) == set(reference.possible_agents)
    assert terminated and not truncated  # with the time feature (the default) the time limit is part of the task
    assert make_simple_spread(reward="mean").reward == "mean"
    assert make_simple_spread(time_feature=False).observation_space["own"].shape == (3, 18)


def test_gaxnet_trains_on_simple_spread():
    model = GAXNetQMIX(SIMPLE_SPREAD_ID, batch_size=4, buffer_size=20, seed=0, policy_kwargs={"share_parameters": True})
    model.learn(150)
    assert model.n_updates > 0


def test_the_cooperative_benchmark_end_to_end(tmp_path, capsys):
    argv = ["--smoke", "--learners", "qmix", "random", "--workers", "1", "--out", str(tmp_path)]  # 2 seeds
    cooperative.main(argv)
    root = tmp_path / SIMPLE_SPREAD_ID / "paper"
    run = root / "qmix" / "seed_0"
    summary = json.loads((run / "summary.json").read_text())
    with np.load(run / "evaluations.npz") as data:
        assert data["timesteps"][0] == 0 and data["timesteps"][-1] == summary["identity"]["steps"] == 400
        assert data["returns"].shape[1] == summary["identity"]["eval_episodes"]
        assert data["iterations"][-1] == 16 and data["seconds"][-1] > data["seconds"][0]  # 2 envs x 8 episodes of 25 steps
    assert np.load(run / "final.npz")["returns"].mean() == pytest.approx(summary["return_mean"])
    table = (root / "results.md").read_text()
    assert "| QMIX | 2 |" in table and "| random | 2 |" in table
    assert (root / "figures" / "learning_curves.png").stat().st_size > 0
    assert (root / "seeds.csv").read_text().splitlines()[0] == "learner,seed,return"
    capsys.readouterr()
    stamp = (run / "summary.json").stat().st_mtime_ns
    cooperative.main(argv)  # finished runs are kept
    assert "4 already done, 0 to do" in capsys.readouterr().out
    assert (run / "summary.json").stat().st_mtime_ns == stamp
    cooperative.main([*argv, "--aggregate-only", "--target", "-1000"])
    assert "| env steps to -1000 | training s to -1000 | seeds reaching -1000 |" in (root / "results.md").read_text()
    with pytest.raises(SystemExit):  # MPE counts steps
        cooperative.main([*argv, "--episodes", "20"])
    assert "--episodes is the budget of tasks counted in episodes" in capsys.readouterr().err


def test_evaluation_episodes_are_seeded():
    first = evaluate_returns(RandomPolicy(0, n_actions=5), SIMPLE_SPREAD_ID, 3, seed=7)
    again = evaluate_returns(RandomPolicy(0, n_actions=5), SIMPLE_SPREAD_ID, 3, seed=7)
    np.testing.assert_array_equal(first, again)
    assert first.shape == (3,) and len(set(first.tolist())) == 3


def _joint_copies(n_envs, seed, **env_kwargs):
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make(SIMPLE_SPREAD_ID, **env_kwargs)] * n_envs)
    venv.seed(seed)
    return venv


@pytest.mark.parametrize("time_feature", [False, True])
def test_ppo_sees_each_agents_own_observation_and_the_team_reward(time_feature):
    from sb3_gaxnet.common.agent_vec_env import AgentVecEnv

    agents, joint = (
        AgentVecEnv(_joint_copies(2, 3, time_feature=time_feature), with_state=True),
        _joint_copies(2, 3, time_feature=time_feature),
    )
    d = 18 + time_feature
    assert agents.num_envs == 6 and agents.actor_dim == d and agents.action_space.n == 5
    assert agents.observation_space.shape == (d + 54 + time_feature,) and agents.get_attr("render_mode") == [None] * 6
    observation, expected = agents.reset(), joint.reset()
    actions = np.random.default_rng(0).integers(0, 5, size=(25, 2, 3))
    for t, action in enumerate(actions):
        # entry 3 j + n is agent n of copy j: its own features, then the copy's state
        np.testing.assert_array_equal(observation.reshape(2, 3, -1)[..., :d], expected["own"])
        np.testing.assert_array_equal(observation.reshape(2, 3, -1)[:, 1, d:], expected["state"])
        observation, rewards, dones, infos = agents.step(action.reshape(6))
        expected, team, joint_dones, joint_infos = joint.step(action)
        np.testing.assert_allclose(rewards, np.repeat(team, 3), rtol=1e-6)  # every agent gets the team reward
        assert dones.tolist() == np.repeat(joint_dones, 3).tolist() == [t == 24] * 6
    # the time limit reaches every agent, a truncation without the time feature and a termination with it
    assert [info["TimeLimit.truncated"] for info in infos] == [not time_feature] * 6
    terminal = joint_infos[1]["terminal_observation"]
    np.testing.assert_array_equal(infos[4]["terminal_observation"][:d], terminal["own"][1])
    np.testing.assert_array_equal(infos[4]["terminal_observation"][d:], terminal["state"])


def test_ppo_trains_on_simple_spread_and_acts_on_the_joint_env():
    from stable_baselines3 import PPO

    from sb3_gaxnet.common.agent_vec_env import AgentVecEnv, own_observations
    from sb3_gaxnet.ps_ppo import SharedPolicyActor
    from sb3_gaxnet.tasks import get_task

    task = get_task(SIMPLE_SPREAD_ID)
    env = task.ppo.make_env(2, {}, 0, None, with_state=False, normalize=True)
    model = PPO("MlpPolicy", env, n_steps=25, batch_size=50, n_epochs=2, seed=0)
    model.learn(300)
    assert model.num_timesteps == 300  # agent-steps: 3 per joint step of each copy
    actor = task.ppo.actor(model)
    assert isinstance(actor, SharedPolicyActor) and actor.per_agent is own_observations
    joint = _joint_copies(1, 9)
    observation = joint.reset()
    per_agent = AgentVecEnv(_joint_copies(1, 9)).reset()
    np.testing.assert_array_equal(per_agent, own_observations(observation)[0])
    expected, _ = model.predict(model.get_vec_normalize_env().normalize_obs(per_agent), deterministic=True)
    np.testing.assert_array_equal(actor.predict(observation, deterministic=True)[0][0], expected)
    with pytest.raises(ValueError, match=r"AgentVecEnv needs a joint observation \(a Dict with 'own' and 'state'\)"):
        AgentVecEnv(env)
