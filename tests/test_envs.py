"""The faces of the task: Gymnasium envs, SB3 and Gymnasium vector envs, the PettingZoo env."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, state_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import uav_urllc
from uav_urllc import METRIC_KEYS, UAVURLLCEnv, UAVURLLCVecEnv, plot_trajectories, record_episode, uav_urllc_v0

ENV_IDS = ["UAVURLLC-v0", "UAVURLLCSingle-v0"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker(env_id):
    gym_check_env(gym.make(env_id, render_mode="rgb_array").unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_env_checker(env_id, quiet_sb3_shape_warnings):
    sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def test_registered_ids_and_prefixed_make():
    for env_id in ["UAVURLLC-v0", "UAVURLLCSingle-v0", "UAVURLLCRandomInit-v0", "UAVURLLC6-v0", "UAVURLLC8-v0"]:
        assert env_id in gym.registry
    assert gym.make("UAVURLLC8-v0").unwrapped.config.n_uavs == 8
    assert gym.make("UAVURLLCRandomInit-v0").unwrapped.config.init == "random"
    env = gym.make("uav_urllc:UAVURLLC-v0")
    assert isinstance(env.unwrapped, UAVURLLCEnv)


def test_spaces_and_constructor_keywords():
    env = gym.make("UAVURLLC-v0", n_uavs=6, init="random")
    obs, info = env.reset(seed=0)
    assert env.action_space == gym.spaces.MultiDiscrete([8] * 6)
    assert obs["own"].shape == (6, 11) and obs["others"].shape == (6, 5, 3)  # own: 10 and the remaining time
    assert obs["observable"].shape == (6, 5) and obs["state"].shape == (2 * (6 * 30 + 2) + 1,)
    assert env.observation_space.contains(obs)
    with pytest.raises(TypeError, match="n_uav"):
        gym.make("UAVURLLC-v0", n_uav=3)


@pytest.mark.parametrize("n_uavs", [1, 2, 5, 16])
def test_joint_env_for_any_number_of_uavs(n_uavs):
    env = gym.make("UAVURLLC-v0", n_uavs=n_uavs, init="perimeter")
    obs, _ = env.reset(seed=n_uavs)
    for _ in range(20):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    assert terminated and not truncated  # the time feature makes the end a terminal state
    pz = uav_urllc_v0.parallel_env(n_uavs=n_uavs, init="random")
    observations, _ = pz.reset(seed=0)
    assert all(pz.observation_space(agent).contains(o) for agent, o in observations.items())
    assert pz.state_space.contains(pz.state())


@pytest.mark.parametrize("time_feature", [True, False])
def test_single_env_spaces_and_episode_end(time_feature):
    env = gym.make("UAVURLLCSingle-v0", time_feature=time_feature)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == (10 + time_feature,) and env.action_space == gym.spaces.Discrete(8)
    for t in range(20):
        obs, reward, terminated, truncated, info = env.step(4)
        assert (terminated, truncated) == ((t == 19 and time_feature), (t == 19 and not time_feature))
        assert set(METRIC_KEYS) <= set(info)
    with pytest.raises(ValueError, match="exactly one UAV"):
        gym.make("UAVURLLCSingle-v0", n_uavs=2)


def test_step_info_carries_urllc_metrics():
    env = gym.make("UAVURLLC-v0", target_motion="static")
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, truncated, info = env.step(np.array([4, 5, 6, 7]))
    assert set(info) == {*METRIC_KEYS, "agent_rewards"}
    assert info["agent_rewards"].shape == (4,) and info["agent_rewards"].sum() == pytest.approx(reward, abs=1e-5)
    assert isinstance(info["serving_uav"], int) and isinstance(info["latency_ok"], bool)
    # After 20 straight steps every UAV is on the centre area, well inside URLLC range.
    assert info["n_in_range"] == 4 and info["latency_ok"] and info["reliability_ok"]
    assert info["latency_s"] <= 39e-6 and info["log10_error_rate"] < -7
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0, 0, 0, 0]))
    assert not info["reliability_ok"] and info["latency_s"] > 39e-6 and info["n_in_range"] == 0


def test_infeasible_latency_is_inf():
    env = gym.make("UAVURLLC-v0", grid_size=20_000.0, target_orbit_radius=0.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, dtype=int))
    assert info["latency_s"] == float("inf") and not info["latency_ok"]


@pytest.mark.parametrize(
    ("action", "error", "message"),
    [
        (np.array([0, 1, 2, 8]), ValueError, r"integers in 0\.\.7"),
        (np.array([0, 1, 2]), ValueError, r"shape \(4,\)"),
        (np.array([0.0, 1.0, 2.0, 3.0]), ValueError, "dtype float64"),
    ],
)
def test_joint_env_bad_actions(action, error, message):
    env = UAVURLLCEnv()
    env.reset(seed=0)
    with pytest.raises(error, match=message):
        env.step(action)


def test_single_env_bad_actions_and_step_after_end():
    env = uav_urllc.UAVURLLCSingleEnv(episode_length=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"integers in 0\.\.7"):
        env.step(9)
    with pytest.raises(ValueError, match="single integer"):
        env.step(np.array([1, 2]))
    env.step(3)
    with pytest.raises(RuntimeError, match="need reset"):
        env.step(3)


def _rollout_single(env_id, seed, actions, **kwargs):
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, info))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_same_seed_same_trajectory_other_seed_differs():
    actions = np.random.default_rng(0).integers(0, 8, (45, 4))
    a = _rollout_single("UAVURLLC-v0", 3, actions, init="random")
    b = _rollout_single("UAVURLLC-v0", 3, actions, init="random")
    c = _rollout_single("UAVURLLC-v0", 4, actions, init="random")
    assert gym.utils.env_checker.data_equivalence(a, b)
    assert not gym.utils.env_checker.data_equivalence(a, c)


@pytest.mark.parametrize("kwargs", [{}, {"init": "random"}, {"target_motion": "random_waypoint", "time_feature": False}])
def test_batched_vec_env_equals_single_envs_step_for_step(kwargs):
    """Environment i of the batch seeded s replays gym.make(...).reset(seed=s + i), across auto-resets."""
    n_envs, seed, steps = 5, 100, 45
    rng = np.random.default_rng(1)
    actions = rng.integers(0, 8, (steps, n_envs, 4))
    venv = UAVURLLCVecEnv(n_envs, **kwargs)
    venv.seed(seed)
    vec_obs = venv.reset()
    singles = [gym.make("UAVURLLC-v0", **kwargs) for _ in range(n_envs)]
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    for t in range(steps):
        for i in range(n_envs):
            for key in vec_obs:
                np.testing.assert_array_equal(vec_obs[key][i], single_obs[i][key])
        vec_obs, rewards, dones, infos = venv.step(actions[t])
        for i, env in enumerate(singles):
            obs, reward, terminated, truncated, info = env.step(actions[t, i])
            assert rewards[i] == np.float32(reward) and dones[i] == (terminated or truncated)
            assert {k: infos[i][k] for k in METRIC_KEYS} == {k: info[k] for k in METRIC_KEYS}
            np.testing.assert_array_equal(infos[i]["agent_rewards"], info["agent_rewards"])
            assert info["agent_rewards"].sum() == pytest.approx(reward, abs=1e-5)
            if terminated or truncated:
                assert infos[i].get("TimeLimit.truncated", False) == truncated
                for key in obs:
                    np.testing.assert_array_equal(infos[i]["terminal_observation"][key], obs[key])
                obs, _ = env.reset()
            single_obs[i] = obs


def test_sb3_vec_env_api():
    venv = uav_urllc.make_uav_vec_env(n_envs=3, seed=0)
    obs = venv.reset()
    assert venv.observation_space["own"].shape == (4, 11)
    assert obs["own"].shape == (3, 4, 11)
    for _ in range(20):
        obs, rewards, dones, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(3)]))
    assert dones.all() and all("episode" in info for info in infos)  # VecMonitor statistics
    assert venv.get_attr("config")[0].n_uavs == 4
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    with pytest.raises(ValueError, match=r"shape \(3, 4\)"):
        venv.step(np.zeros((2, 4), dtype=int))


def test_gymnasium_make_vec_vector_entry_point():
    venv = gym.make_vec("UAVURLLC-v0", num_envs=4, vectorization_mode="vector_entry_point", init="random")
    assert isinstance(venv.unwrapped, uav_urllc.UAVURLLCVectorEnv)
    obs, _ = venv.reset(seed=7)
    assert venv.observation_space.contains(obs)
    single = gym.make("UAVURLLC-v0", init="random")
    single_obs, _ = single.reset(seed=9)  # env 2 of a batch seeded 7
    np.testing.assert_array_equal(obs["state"][2], single_obs["state"])
    for _ in range(20):
        obs, rewards, terminated, truncated, infos = venv.step(venv.action_space.sample())
        assert infos["latency_s"].shape == (4,) and not truncated.any()
    assert terminated.all() and infos["_final_obs"].all()
    assert set(infos["final_info"][0]) == {*METRIC_KEYS, "agent_rewards"}
    np.testing.assert_allclose(infos["agent_rewards"].sum(-1), rewards, rtol=1e-6)
    assert infos["final_obs"][1]["own"].shape == (4, 11)
    assert np.all(obs["own"][:, :, 0:2] == obs["own"][:, :, 5:7])  # auto-reset: a fresh episode


def test_pickle_round_trip():
    for env in (UAVURLLCEnv(), uav_urllc_v0.parallel_env(), UAVURLLCVecEnv(2)):
        env.reset() if isinstance(env, UAVURLLCVecEnv) else env.reset(seed=1)
        clone = pickle.loads(pickle.dumps(env))
        np.testing.assert_array_equal(clone.core.positions, env.core.positions)
        np.testing.assert_array_equal(clone.core.rng.keys, env.core.rng.keys)


# ---------------------------------------------------------------- PettingZoo
def test_pettingzoo_parallel_api():
    parallel_api_test(uav_urllc_v0.parallel_env(), num_cycles=100)


def test_pettingzoo_aec_api():
    api_test(uav_urllc_v0.env(), num_cycles=50)


def test_pettingzoo_seed():
    parallel_seed_test(uav_urllc_v0.parallel_env)
    parallel_seed_test(lambda: uav_urllc_v0.parallel_env(init="random"))


def test_pettingzoo_max_cycles():
    max_cycles_test(uav_urllc_v0)


def test_pettingzoo_render():
    render_test(uav_urllc_v0.env)


def test_pettingzoo_state():
    state_test(uav_urllc_v0.env(), uav_urllc_v0.parallel_env())


def test_pettingzoo_faces_agree_with_the_joint_env():
    env = uav_urllc_v0.parallel_env()
    assert env.metadata["name"] == "uav_urllc_v0"
    assert env.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    assert env.observation_space("uav_0").shape == (23,) and env.state_space.shape == (181,)
    obs, _ = env.reset(seed=5)
    joint = gym.make("UAVURLLC-v0")
    joint_obs, _ = joint.reset(seed=5)
    np.testing.assert_array_equal(env.state(), joint_obs["state"])
    np.testing.assert_array_equal(obs["uav_2"][:11], joint_obs["own"][2])
    actions = {agent: i for i, agent in enumerate(env.agents)}
    _, rewards, _, _, infos = env.step(actions)
    _, reward, _, _, info = joint.step(np.arange(4))
    assert all(r == reward for r in rewards.values())
    assert {key: infos["uav_1"][key] for key in METRIC_KEYS} == {key: info[key] for key in METRIC_KEYS}
    assert [infos[agent]["agent_reward"] for agent in env.possible_agents] == info["agent_rewards"].tolist()
    with pytest.raises(ValueError, match="missing for agents"):
        env.step({"uav_0": 0})
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("uav_9")


# ---------------------------------------------------------------- rendering
def test_render_frame_and_trajectory_png(tmp_path):
    env = gym.make("UAVURLLC-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    episode = record_episode(env, uav_urllc.GreedyChasePolicy(), seed=0)
    assert episode["positions"].shape == (21, 4, 2) and episode["target"].shape == (21, 2)
    path = tmp_path / "trajectories.png"
    plot_trajectories(episode["positions"], episode["target"], path=path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="expected positions"):
        plot_trajectories(episode["positions"][:, 0], episode["target"])
