"""The ``time_feature`` option: the remaining fraction of the episode in the observations, and terminal episode ends."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import api_test, parallel_api_test
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import uav_urllc
from uav_urllc import GreedyChasePolicy, UAVURLLCConfig, UAVURLLCCore, UAVURLLCVecEnv, uav_urllc_v0
from uav_urllc import spaces as task_spaces

T = UAVURLLCConfig().episode_length  # 20
KIN = UAVURLLCConfig().kinematic_dim  # 10: the time feature is own[..., KIN]


def expected_times(length: int = T) -> np.ndarray:
    """The feature in the observations of one episode: 1, 1 - 1/T, ..., 1/T at reset and before each step, then 0."""
    return np.array([(length - t) / length for t in range(length + 1)], dtype=np.float32)


def random_actions(rng, num_envs, n_uavs=4):
    return rng.integers(0, 8, (num_envs, n_uavs))


# ---------------------------------------------------------------- config, dimensions and spaces
def test_the_default_has_the_time_feature_and_the_paper_observation_is_one_flag_away():
    assert UAVURLLCConfig() == UAVURLLCConfig(time_feature=True)
    cfg = UAVURLLCConfig(time_feature=False)
    assert cfg.time_feature is False and cfg.time_limit_is_terminal is False
    assert (cfg.kinematic_dim, cfg.time_dim, cfg.own_dim, cfg.flat_obs_dim, cfg.state_dim) == (10, 0, 10, 22, 180)
    assert task_spaces.state_space(cfg).shape == (180,)
    assert task_spaces.flat_observation_space(cfg).shape == (22,)
    assert task_spaces.own_observation_space(cfg).shape == (10,)
    space = task_spaces.joint_observation_space(cfg)
    assert space["own"].shape == (4, 10) and space["state"].shape == (180,)
    core = UAVURLLCCore(cfg, num_envs=2)
    core.seed(0)
    core.reset()
    obs = core.joint_observation()
    assert obs["own"].shape == (2, 4, 10) and obs["state"].shape == (2, 180)
    terminated, truncated = core.episode_ends(np.array([True, False]))
    assert terminated.tolist() == [False, False] and truncated.tolist() == [True, False]


@pytest.mark.parametrize("n_uavs", [1, 2, 4, 6])
def test_dimensions_and_spaces_with_the_time_feature(n_uavs):
    init = "corners" if n_uavs <= 4 else "perimeter"
    base = UAVURLLCConfig(n_uavs=n_uavs, init=init, time_feature=False)
    cfg = base.replace(time_feature=True)
    assert cfg.time_dim == 1 and cfg.own_dim == base.own_dim + 1 == 11 and cfg.time_limit_is_terminal
    assert cfg.flat_obs_dim == base.flat_obs_dim + 1 == 11 + 4 * (n_uavs - 1)
    assert cfg.state_dim == base.state_dim + 1
    own = task_spaces.own_observation_space(cfg)
    assert own.shape == (11,) and (own.low[-1], own.high[-1]) == (0.0, 1.0)
    np.testing.assert_array_equal(own.low[:-1], task_spaces.own_observation_space(base).low)
    np.testing.assert_array_equal(own.high[:-1], task_spaces.own_observation_space(base).high)
    flat, flat_base = task_spaces.flat_observation_space(cfg), task_spaces.flat_observation_space(base)
    assert flat.shape == (cfg.flat_obs_dim,) and (flat.low[KIN], flat.high[KIN]) == (0.0, 1.0)
    np.testing.assert_array_equal(np.delete(flat.low, KIN), flat_base.low)
    np.testing.assert_array_equal(np.delete(flat.high, KIN), flat_base.high)
    state, state_base = task_spaces.state_space(cfg), task_spaces.state_space(base)
    assert state.shape == (cfg.state_dim,) and (state.low[-1], state.high[-1]) == (0.0, 1.0)
    np.testing.assert_array_equal(state.low[:-1], state_base.low)
    np.testing.assert_array_equal(state.high[:-1], state_base.high)
    joint = task_spaces.joint_observation_space(cfg)
    assert joint["own"].shape == (n_uavs, 11) and joint["state"].shape == (cfg.state_dim,)


def test_state_size_for_four_uavs():
    assert UAVURLLCConfig(time_feature=True).state_dim == 181 == 2 * (4 * 22 + 2) + 1


def test_time_feature_validation():
    assert UAVURLLCConfig(time_feature=np.bool_(True)).time_feature is True
    assert type(UAVURLLCConfig(time_feature=np.True_).time_feature) is bool
    for bad in (1, 0, "yes", None, 1.0, np.int64(1)):
        with pytest.raises(ValueError, match="time_feature must be a bool"):
            UAVURLLCConfig(time_feature=bad)


# ---------------------------------------------------------------- values on every face
@pytest.mark.parametrize("config", [{}, {"normalize_obs": False}, {"episode_length": 1}, {"episode_length": 7, "n_uavs": 2}])
def test_core_joint_observation(config):
    cfg = UAVURLLCConfig(time_feature=True, **config)
    space = task_spaces.joint_observation_space(cfg)
    core = UAVURLLCCore(cfg, num_envs=3)
    core.seed(1)
    core.reset()
    rng = np.random.default_rng(0)
    times = expected_times(cfg.episode_length)
    for t in range(cfg.episode_length + 1):
        obs = core.joint_observation()
        assert obs["own"].shape == (3, cfg.n_uavs, 11) and obs["state"].shape == (3, cfg.state_dim)
        np.testing.assert_array_equal(obs["own"][..., KIN], times[t])
        np.testing.assert_array_equal(obs["state"][:, -1], times[t])
        np.testing.assert_array_equal(core.flat_observation()[..., KIN], times[t])
        np.testing.assert_array_equal(core.remaining_time(), (cfg.episode_length - t) / cfg.episode_length)
        assert all(space.contains({key: value[i] for key, value in obs.items()}) for i in range(3))
        if t < cfg.episode_length:
            _, done, _ = core.step(random_actions(rng, 3, cfg.n_uavs))
            terminated, truncated = core.episode_ends(done)
            assert done.tolist() == terminated.tolist() == [t + 1 == cfg.episode_length] * 3
            assert not truncated.any()


def test_gymnasium_joint_env():
    env = gym.make("UAVURLLC-v0", time_feature=True)
    assert env.unwrapped.config.time_feature and env.unwrapped.max_episode_steps == T
    assert env.observation_space["own"].shape == (4, 11) and env.observation_space["state"].shape == (181,)
    obs, _ = env.reset(seed=3)
    seen = [obs]
    ends = []
    for _ in range(T):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        seen.append(obs)
        ends.append((terminated, truncated))
    assert ends == [(False, False)] * (T - 1) + [(True, False)]
    for t, obs in enumerate(seen):
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs["own"][:, KIN], expected_times()[t])
        assert obs["state"][-1] == expected_times()[t]
    with pytest.raises(RuntimeError, match="need reset"):
        env.step(env.action_space.sample())


def test_gymnasium_single_env():
    env = gym.make("UAVURLLCSingle-v0", time_feature=True)
    assert env.observation_space.shape == (11,)
    obs, _ = env.reset(seed=0)
    times, ends = [obs[KIN]], []
    assert env.observation_space.contains(obs)
    for _ in range(T):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert obs.shape == (11,) and env.observation_space.contains(obs)
        times.append(obs[KIN])
        ends.append((terminated, truncated))
    np.testing.assert_array_equal(times, expected_times())
    assert ends == [(False, False)] * (T - 1) + [(True, False)]


def test_sb3_vec_env_terminal_observation_and_no_time_limit_flag():
    venv = UAVURLLCVecEnv(3, time_feature=True)
    assert venv.max_episode_steps == T
    venv.seed(5)
    obs = venv.reset()
    rng = np.random.default_rng(1)
    for _episode in range(2):
        for t in range(T):
            np.testing.assert_array_equal(obs["own"][..., KIN], expected_times()[t])
            np.testing.assert_array_equal(obs["state"][:, -1], expected_times()[t])
            assert all(venv.observation_space.contains({k: v[i] for k, v in obs.items()}) for i in range(3))
            obs, _, dones, infos = venv.step(random_actions(rng, 3))
            assert dones.tolist() == [t + 1 == T] * 3
            assert all("TimeLimit.truncated" not in info for info in infos)
            assert all(("terminal_observation" in info) == (t + 1 == T) for info in infos)
        for info in infos:
            terminal = info["terminal_observation"]
            assert venv.observation_space.contains(terminal)
            np.testing.assert_array_equal(terminal["own"][:, KIN], 0.0)
            assert terminal["state"][-1] == 0.0
        np.testing.assert_array_equal(obs["own"][..., KIN], 1.0)  # auto-reset: the next episode starts


def test_sb3_vec_env_without_the_option_still_flags_the_time_limit():
    venv = UAVURLLCVecEnv(2, time_feature=False)
    venv.reset()
    for _ in range(T):
        _, _, dones, infos = venv.step(np.zeros((2, 4), dtype=int))
    assert dones.all() and all(info["TimeLimit.truncated"] and "terminal_observation" in info for info in infos)


def test_gymnasium_vector_env_final_obs():
    envs = gym.make_vec("UAVURLLC-v0", num_envs=3, vectorization_mode="vector_entry_point", time_feature=True)
    assert envs.unwrapped.config.time_feature
    obs, _ = envs.reset(seed=2)
    for _episode in range(2):
        for t in range(T):
            assert envs.observation_space.contains(obs)
            np.testing.assert_array_equal(obs["own"][..., KIN], expected_times()[t])
            np.testing.assert_array_equal(obs["state"][:, -1], expected_times()[t])
            obs, _, terminated, truncated, infos = envs.step(envs.action_space.sample())
            assert terminated.tolist() == [t + 1 == T] * 3 and not truncated.any()
            assert ("final_obs" in infos) == (t + 1 == T)
        assert infos["_final_obs"].all() and infos["_final_info"].all()
        for i in range(3):
            final = infos["final_obs"][i]
            assert envs.single_observation_space.contains(final)
            np.testing.assert_array_equal(final["own"][:, KIN], 0.0)
            assert final["state"][-1] == 0.0
            assert set(infos["final_info"][i]) == {*uav_urllc.METRIC_KEYS, "agent_rewards"}
        np.testing.assert_array_equal(obs["own"][..., KIN], 1.0)  # SAME_STEP autoreset


@pytest.mark.parametrize("max_cycles", [T, 5])
def test_pettingzoo_parallel_env(max_cycles):
    env = uav_urllc_v0.parallel_env(max_cycles=max_cycles, time_feature=True)
    observations, _ = env.reset(seed=4)
    assert env.state_space.shape == (181,) and env.observation_space("uav_0").shape == (23,)
    times = expected_times(max_cycles)
    t = 0
    while True:
        for agent, obs in observations.items():
            assert env.observation_space(agent).contains(obs) and obs[KIN] == times[t]
        state = env.state()
        assert env.state_space.contains(state) and state[-1] == times[t]
        if not env.agents:
            break
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, _, terminations, truncations, _ = env.step(actions)
        t += 1
        assert set(terminations) == set(truncations) == set(env.possible_agents)
        assert all(value == (t == max_cycles) for value in terminations.values())
        assert not any(truncations.values())
    assert t == max_cycles


def test_pettingzoo_aec_env():
    env = uav_urllc_v0.env(time_feature=True)
    env.reset(seed=6)
    times = {agent: [] for agent in env.possible_agents}
    ends = {agent: [] for agent in env.possible_agents}
    for agent in env.agent_iter():
        obs, _, terminated, truncated, _ = env.last()
        assert env.observation_space(agent).contains(obs)
        times[agent].append(obs[KIN])
        ends[agent].append((terminated, truncated))
        env.step(None if terminated or truncated else env.action_space(agent).sample())
    for agent in env.possible_agents:
        np.testing.assert_array_equal(times[agent], expected_times())
        assert ends[agent] == [(False, False)] * T + [(True, False)]


def test_pettingzoo_api_tests_pass():
    parallel_api_test(uav_urllc_v0.parallel_env(time_feature=True), num_cycles=100)
    api_test(uav_urllc_v0.env(time_feature=True), num_cycles=50)


def test_env_checkers_pass(quiet_sb3_shape_warnings):
    for env_id in ("UAVURLLC-v0", "UAVURLLCSingle-v0"):
        gym_check_env(gym.make(env_id, time_feature=True).unwrapped)
        sb3_check_env(gym.make(env_id, time_feature=True).unwrapped, warn=True)


# ---------------------------------------------------------------- the option changes nothing else
@pytest.mark.parametrize(
    "config",
    [{}, {"init": "random", "target_motion": "random_waypoint"}, {"normalize_obs": False, "observation_radius": 800.0}],
)
def test_rewards_positions_infos_and_other_features_are_invariant(config):
    plain, timed = UAVURLLCVecEnv(4, time_feature=False, **config), UAVURLLCVecEnv(4, **config)
    for venv in (plain, timed):
        venv.seed(11)
    obs_plain, obs_timed = plain.reset(), timed.reset()
    rng = np.random.default_rng(2)

    def same_except_time(a, b):
        np.testing.assert_array_equal(np.delete(b["own"], KIN, axis=-1), a["own"])
        np.testing.assert_array_equal(b["others"], a["others"])
        np.testing.assert_array_equal(b["observable"], a["observable"])
        np.testing.assert_array_equal(b["state"][..., :-1], a["state"])

    for _ in range(2 * T + 3):  # across auto-resets
        same_except_time(obs_plain, obs_timed)
        np.testing.assert_array_equal(timed.core.positions, plain.core.positions)
        np.testing.assert_array_equal(timed.core.target, plain.core.target)
        actions = random_actions(rng, 4)
        obs_plain, rew_plain, done_plain, info_plain = plain.step(actions)
        obs_timed, rew_timed, done_timed, info_timed = timed.step(actions)
        np.testing.assert_array_equal(rew_timed, rew_plain)
        np.testing.assert_array_equal(done_timed, done_plain)
        for a, b in zip(info_plain, info_timed, strict=True):
            terminal_a, terminal_b = a.pop("terminal_observation", None), b.pop("terminal_observation", None)
            assert a.pop("TimeLimit.truncated", False) == bool(done_plain.any()) and "TimeLimit.truncated" not in b
            np.testing.assert_array_equal(a.pop("agent_rewards"), b.pop("agent_rewards"))
            assert a == b
            if terminal_a is not None:
                same_except_time(terminal_a, terminal_b)


def test_single_uav_env_is_invariant():
    plain, timed = gym.make("UAVURLLCSingle-v0", time_feature=False), gym.make("UAVURLLCSingle-v0")
    obs_plain, _ = plain.reset(seed=9)
    obs_timed, _ = timed.reset(seed=9)
    rng = np.random.default_rng(3)
    for _ in range(T):
        np.testing.assert_array_equal(obs_timed[:KIN], obs_plain)
        action = int(rng.integers(8))
        obs_plain, rew_plain, term_plain, trunc_plain, info_plain = plain.step(action)
        obs_timed, rew_timed, term_timed, trunc_timed, info_timed = timed.step(action)
        assert rew_timed == rew_plain and info_timed == info_plain
        assert (term_timed, trunc_timed) == (trunc_plain, term_plain)
    np.testing.assert_array_equal(obs_timed[:KIN], obs_plain)


def _greedy_play(n_episodes=100, seed=0, **config):
    cfg = UAVURLLCConfig(**config)
    venv, greedy = UAVURLLCVecEnv(n_episodes, config=cfg), GreedyChasePolicy(cfg)
    venv.seed(seed)
    obs = venv.reset()
    returns, actions = np.zeros(n_episodes), []
    for _ in range(cfg.episode_length):
        action, _ = greedy.predict(obs)
        actions.append(action)
        obs, rewards, _, _ = venv.step(action)
        returns += rewards
    return returns.mean(), np.array(actions)


def test_greedy_chase_acts_the_same_with_the_time_feature():
    mean_plain, actions_plain = _greedy_play(time_feature=False)
    mean_timed, actions_timed = _greedy_play()
    np.testing.assert_array_equal(actions_timed, actions_plain)
    assert mean_timed == mean_plain == pytest.approx(27.55, abs=0.1)
