"""PettingZooJointEnv: decentralised inputs by default, pair_features, share_observations, reward reductions, infos."""

import numpy as np
import pytest
import torch as th
from coop_env import DistinctChoiceEnv
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from pettingzoo import ParallelEnv
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_gaxnet import QMIX, GAXNetQMIX
from sb3_gaxnet.common.wrappers import PettingZooJointEnv
from uav_urllc import uav_urllc_v0
from uav_urllc.spaces import other_agents, split_agent_observation


class ScriptedEnv(ParallelEnv):
    """N agents whose observations, rewards and infos the test sets: ``env.obs`` ``(N, D)``,
    ``env.rewards`` ``(N,)``, ``env.infos`` (one dict per agent); an episode lasts ``max_cycles`` steps."""

    metadata = {"name": "scripted_v0", "render_modes": []}

    def __init__(self, n_agents: int = 3, obs_dim: int = 4, max_cycles: int = 3):
        self.possible_agents = [f"a{i}" for i in range(n_agents)]
        self.max_cycles = max_cycles
        self._obs_space = spaces.Box(-100.0, 100.0, (obs_dim,), np.float32)
        self.obs = np.arange(n_agents * obs_dim, dtype=np.float32).reshape(n_agents, obs_dim)
        self.rewards = np.ones(n_agents)
        self.infos = [{"who": i, "t": 0} for i in range(n_agents)]

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return spaces.Discrete(2)

    def _observe(self):
        return {agent: self.obs[i].copy() for i, agent in enumerate(self.possible_agents)}

    def _infos(self):
        return {agent: dict(self.infos[i], t=self.t) for i, agent in enumerate(self.possible_agents)}

    def reset(self, seed=None, options=None):
        self.t, self.agents = 0, self.possible_agents[:]
        return self._observe(), self._infos()

    def step(self, actions):
        self.t += 1
        done = self.t >= self.max_cycles
        rewards = {agent: float(self.rewards[i]) for i, agent in enumerate(self.possible_agents)}
        flags = dict.fromkeys(self.possible_agents, done)
        result = self._observe(), rewards, dict.fromkeys(self.possible_agents, False), flags, self._infos()
        if done:
            self.agents = []
        return result


def first_two(own, n):
    """Pair features for ScriptedEnv: own[:2] minus n, for each other agent; agent n sees only agent (n + 1) mod N."""
    n_agents = 3
    others = [m for m in range(n_agents) if m != n]
    features = np.stack([own[:2] - m for m in others])
    return features, np.array([float(m == (n + 1) % n_agents) for m in others])


def uav_pairs(own, n):
    """The UAV face's flat observation is own (10 and the remaining time) then, per other agent, 3 pair features and e."""
    pairs = own[11:].reshape(-1, 4)
    return pairs[:, :3], pairs[:, 3]


def agent_inputs(obs, n):
    return [obs[key][n].copy() for key in ("own", "others", "observable")]


# ------------------------------------------------------------------ decentralised default


def test_default_is_decentralised():
    scripted = ScriptedEnv()
    env = PettingZooJointEnv(scripted)
    check_env(env, skip_render_check=True)
    assert env.observation_space["others"].shape == (3, 2, 0) and env.pair_dim == 0
    obs, _ = env.reset()
    assert obs["others"].shape == (3, 2, 0) and obs["others"].dtype == np.float32
    np.testing.assert_array_equal(obs["observable"], np.zeros((3, 2)))
    np.testing.assert_array_equal(obs["own"], scripted.obs)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("kwargs", [{}, {"pair_features": first_two}])
def test_an_agents_inputs_do_not_depend_on_another_agents_observation(kwargs):
    env = PettingZooJointEnv(ScriptedEnv(), **kwargs)
    before, _ = env.reset()
    env.env.obs[2] += 5.0  # only agent 2 sees something else
    after, _, _, _, _ = env.step(np.zeros(3, int))
    for n in (0, 1):
        for x, y in zip(agent_inputs(before, n), agent_inputs(after, n)):
            np.testing.assert_array_equal(x, y)
    assert not np.array_equal(before["own"][2], after["own"][2])
    assert not np.array_equal(before["state"], after["state"])  # the mixer's state still sees everything


def test_shared_observations_are_centralised():
    env = PettingZooJointEnv(ScriptedEnv(), share_observations=True)
    before, _ = env.reset()
    env.env.obs[2] += 5.0
    after, _, _, _, _ = env.step(np.zeros(3, int))
    assert not np.array_equal(before["others"][0], after["others"][0])  # agent 0 conditions on agent 2's observation


# ------------------------------------------------------------------ pair_features


def test_pair_features_shapes_and_values():
    scripted = ScriptedEnv()
    seen = []

    def pairs(own, n):
        seen.append((own.dtype, own.shape, n))
        return first_two(own, n)

    env = PettingZooJointEnv(scripted, pair_features=pairs)
    check_env(env, skip_render_check=True)
    assert env.observation_space["others"].shape == (3, 2, 2) and env.pair_dim == 2
    seen.clear()
    obs, _ = env.reset()
    assert seen == [(np.float32, (4,), n) for n in range(3)]  # one call per agent, with its own observation and index
    np.testing.assert_array_equal(obs["own"], scripted.obs)
    for n in range(3):
        expected_others, expected_observable = first_two(scripted.obs[n], n)
        np.testing.assert_array_equal(obs["others"][n], expected_others)
        np.testing.assert_array_equal(obs["observable"][n], expected_observable)
    # row j is agent n's j-th other agent: agent 0 sees agent 1 (j = 0), agent 2 sees agent 0 (j = 0)
    np.testing.assert_array_equal(obs["observable"], [[1, 0], [0, 1], [1, 0]])


def test_pair_features_excludes_share_observations():
    with pytest.raises(ValueError, match="pair_features and share_observations=True exclude each other"):
        PettingZooJointEnv(ScriptedEnv(), pair_features=first_two, share_observations=True)
    with pytest.raises(TypeError, match="pair_features must be a callable"):
        PettingZooJointEnv(ScriptedEnv(), pair_features=3)


@pytest.mark.parametrize(
    "bad, message",
    [
        (lambda own, n: (np.zeros((3, 2)), np.zeros(3)), r"others of shape \(N-1, P\) = \(2, P\)"),
        (lambda own, n: (np.zeros((2, 2)), np.zeros(2) + 2), r"observable outside \[0, 1\]"),
        (lambda own, n: (np.zeros((2, 1 + n)), np.zeros(2)), r"same number P of features for every agent, got \[1, 2, 3\]"),
        (lambda own, n: np.zeros((2, 2)), r"must return a tuple \(others, observable\)"),
    ],
)
def test_pair_features_returns_are_checked(bad, message):
    with pytest.raises(ValueError, match=message):
        PettingZooJointEnv(ScriptedEnv(), pair_features=bad)


def test_pair_features_width_is_checked_at_every_step():
    scripted = ScriptedEnv()
    env = PettingZooJointEnv(scripted, pair_features=lambda own, n: (np.zeros((2, 2 if own[0] < 50 else 3)), np.ones(2)))
    env.reset()
    scripted.obs[0, 0] = 60.0
    with pytest.raises(ValueError, match="returned P = 3 features, expected 2"):
        env.step(np.zeros(3, int))


def test_pair_features_on_the_uav_face_match_the_native_joint_observation():
    env = PettingZooJointEnv(uav_urllc_v0.parallel_env(init="random"), pair_features=uav_pairs)
    check_env(env, skip_render_check=True)
    reference = uav_urllc_v0.parallel_env(init="random")
    obs, _ = env.reset(seed=4)
    ref_obs, _ = reference.reset(seed=4)
    rng, seen = np.random.default_rng(0), 0.0
    for _ in range(6):
        seen += obs["observable"].sum()
        flat = np.stack([ref_obs[agent] for agent in reference.possible_agents])  # (N, 23)
        _, others, observable = split_agent_observation(flat, own_dim=11, pair_dim=3)
        np.testing.assert_array_equal(obs["own"], flat)
        np.testing.assert_array_equal(obs["others"], others)
        np.testing.assert_array_equal(obs["observable"], observable)
        action = rng.integers(0, 8, size=4)
        obs, *_ = env.step(action)
        ref_obs, *_ = reference.step({agent: int(a) for agent, a in zip(reference.possible_agents, action)})
    assert seen > 0  # some agents saw each other


# ------------------------------------------------------------------ share_observations


def test_share_observations_reproduces_the_old_layout():
    scripted = ScriptedEnv()
    env = PettingZooJointEnv(scripted, share_observations=True)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset()
    index = other_agents(3)
    assert env.observation_space["others"].shape == (3, 2, 4)
    np.testing.assert_array_equal(env.observation_space["others"].low, np.full((3, 2, 4), -100.0))
    np.testing.assert_array_equal(obs["own"], scripted.obs)
    np.testing.assert_array_equal(obs["others"], scripted.obs[index])  # others[n, j]: the j-th other agent's observation
    np.testing.assert_array_equal(obs["others"][0, 1], scripted.obs[2])
    np.testing.assert_array_equal(obs["observable"], np.ones((3, 2)))
    np.testing.assert_array_equal(obs["state"], scripted.obs.ravel())  # no state_space: all observations


# ------------------------------------------------------------------ rewards


@pytest.mark.parametrize("reward, expected", [("sum", 6.0), ("mean", 2.0)])
def test_reward_reductions(reward, expected):
    scripted = ScriptedEnv()
    scripted.rewards = np.array([1.0, 2.0, 3.0])
    env = PettingZooJointEnv(scripted, reward=reward)
    env.reset()
    assert env.step(np.zeros(3, int))[1] == expected


def test_the_default_reward_is_the_sum():
    scripted = ScriptedEnv()
    scripted.rewards = np.array([1.0, 2.0, 3.0])
    env = PettingZooJointEnv(scripted)
    env.reset()
    assert env.reward == "sum" and env.step(np.zeros(3, int))[1] == 6.0


def test_team_reward():
    scripted = ScriptedEnv()
    scripted.rewards = np.full(3, 0.7)
    env = PettingZooJointEnv(scripted, reward="team")
    env.reset()
    assert env.step(np.zeros(3, int))[1] == 0.7
    scripted.rewards = np.array([0.7, 0.7, 0.5])
    with pytest.raises(ValueError, match=r"reward='team' needs every agent to get the same reward, got .*'a2': 0\.5"):
        env.step(np.zeros(3, int))


@pytest.mark.parametrize(("mode", "reward", "parts"), [("sum", 6.0, [1, 2, 3]), ("mean", 2.0, [1 / 3, 2 / 3, 1])])
def test_the_info_gives_each_agents_part_of_the_reward(mode, reward, parts):
    scripted = ScriptedEnv()
    scripted.rewards = np.array([1.0, 2.0, 3.0])
    env = PettingZooJointEnv(scripted, reward=mode)
    env.reset()
    _, given, _, _, info = env.step(np.zeros(3, int))
    assert given == pytest.approx(reward)
    np.testing.assert_allclose(info["agent_rewards"], parts, rtol=1e-6)
    scripted.rewards = np.full(3, 0.6)
    env = PettingZooJointEnv(scripted, reward="team")
    env.reset()
    np.testing.assert_allclose(env.step(np.zeros(3, int))[4]["agent_rewards"], [0.2, 0.2, 0.2], rtol=1e-6)


def test_bad_reward_is_rejected():
    with pytest.raises(ValueError, match=r"reward must be one of \('sum', 'mean', 'team'\), got 'max'"):
        PettingZooJointEnv(ScriptedEnv(), reward="max")


# ------------------------------------------------------------------ infos


def test_every_agents_info_at_reset_and_step():
    env = PettingZooJointEnv(ScriptedEnv())
    _, info = env.reset()
    assert info == {"who": 0, "t": 0, "agents": {f"a{i}": {"who": i, "t": 0} for i in range(3)}}
    *_, info = env.step(np.zeros(3, int))
    assert info["who"] == 0 and info["t"] == 1  # the first agent's keys stay at top level
    assert info["agents"] == {f"a{i}": {"who": i, "t": 1} for i in range(3)}


def test_infos_of_agents_that_report_none():
    scripted = ScriptedEnv()
    env = PettingZooJointEnv(scripted)
    scripted._infos = lambda: {"a1": {"x": 1}}
    _, info = env.reset()
    assert info == {"agents": {"a0": {}, "a1": {"x": 1}, "a2": {}}}


def test_every_agents_info_reaches_the_learners_callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    class Infos(BaseCallback):
        def _on_step(self) -> bool:
            self.seen = [*getattr(self, "seen", []), *self.locals["infos"]]
            return True

    model = GAXNetQMIX("RNNPolicy", PettingZooJointEnv(ScriptedEnv()), batch_size=2, buffer_size=10, seed=0)
    callback = Infos()
    model.learn(9, callback=callback)
    assert len(callback.seen) == 9
    for info in callback.seen:
        assert set(info["agents"]) == {"a0", "a1", "a2"}
        assert [info["agents"][f"a{i}"]["who"] for i in range(3)] == [0, 1, 2]


# ------------------------------------------------------------------ learners


def test_rnn_policy_trains_on_the_decentralised_default():
    model = GAXNetQMIX(
        "RNNPolicy",
        DummyVecEnv([lambda: PettingZooJointEnv(uav_urllc_v0.parallel_env())]),
        batch_size=4,
        buffer_size=20,
        seed=0,
    )
    assert model.policy.joint.pair_dim == 0
    model.learn(200)
    assert model.n_updates > 0


@pytest.mark.parametrize("policy", ["RNNPolicy", "GAXNetPolicy"])
def test_policies_train_with_pair_features(policy):
    model = GAXNetQMIX(
        policy,
        DummyVecEnv([lambda: PettingZooJointEnv(uav_urllc_v0.parallel_env(init="random"), pair_features=uav_pairs)]),
        batch_size=4,
        buffer_size=20,
        seed=0,
    )
    assert model.policy.joint.pair_dim == 3
    model.learn(200)
    assert model.n_updates > 0


@pytest.mark.parametrize("policy", ["GAXNetPolicy", "AttentionPolicy"])
def test_attention_policies_without_pair_features_attend_to_nobody(policy):
    """With P = 0 nothing is observable: the attention weights and GAXNet's messages are all zeros."""
    env = PettingZooJointEnv(uav_urllc_v0.parallel_env())
    model = GAXNetQMIX(policy, DummyVecEnv([lambda: env]), batch_size=4, buffer_size=20, seed=0)
    model.learn(100)
    obs, _ = env.reset(seed=0)
    tensors, _ = model.policy.obs_to_tensor(obs)
    with th.no_grad():
        q, state, extras = model.q_net(tensors, model.q_net.initial_state(1))
    assert th.isfinite(q).all()
    assert th.count_nonzero(extras["attention"]) == 0 and th.count_nonzero(extras["sr"]) == 0


def test_the_time_feature_of_a_pettingzoo_env():
    """The remaining time (T - t) / T as the last own feature and state entry; the end at T a termination."""
    plain = PettingZooJointEnv(DistinctChoiceEnv(max_cycles=5))
    env = PettingZooJointEnv(DistinctChoiceEnv(max_cycles=5), time_feature=True)
    assert env.observation_space["own"].shape == (3, plain.observation_space["own"].shape[1] + 1)
    assert env.observation_space["state"].shape == (plain.observation_space["state"].shape[0] + 1,)
    obs, _ = env.reset(seed=0)
    plain_obs, _ = plain.reset(seed=0)
    np.testing.assert_array_equal(obs["own"][:, :-1], plain_obs["own"])
    remaining = [obs["own"][:, -1]]
    for _ in range(5):
        obs, _, terminated, truncated, _ = env.step(np.array([0, 1, 2]))
        remaining.append(obs["own"][:, -1])
        assert obs["state"][-1] == remaining[-1][0] and env.observation_space.contains(obs)
    np.testing.assert_allclose(np.stack(remaining)[:, 0], [1.0, 0.8, 0.6, 0.4, 0.2, 0.0], atol=1e-6)
    assert terminated and not truncated  # the time limit is part of the task now
    _, _, plain_terminated, plain_truncated, _ = [plain.step(np.array([0, 1, 2])) for _ in range(5)][-1]
    assert plain_truncated and not plain_terminated
    model = QMIX(
        env=make_vec_env(lambda: PettingZooJointEnv(DistinctChoiceEnv(), time_feature=True), n_envs=2),
        batch_size=4,
        buffer_size=50,
    )
    model.learn(60)
    assert model.replay_buffer.terminated[: model.replay_buffer.n_episodes].sum() == model.replay_buffer.n_episodes
    with pytest.raises(ValueError, match="time_feature=True needs the episode length"):
        PettingZooJointEnv(NoCycles(), time_feature=True)


class NoCycles(DistinctChoiceEnv):
    """An env that does not say how long its episodes are."""

    def __getattribute__(self, name):
        if name == "max_cycles":
            raise AttributeError(name)
        return super().__getattribute__(name)
