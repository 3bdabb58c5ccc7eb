"""GAXNetQMIX: construction, spaces, the SB3 contract, saving, determinism, recurrence, exchange."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import sb3_gaxnet  # noqa: F401
from sb3_gaxnet import QMIX, AttentionPolicy, GAXNetPolicy, GAXNetQMIX, RNNPolicy
from sb3_gaxnet.common.buffers import PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.common.spaces import pair_transpose_index
from sb3_gaxnet.common.value_cache import EpisodeValueCache
from sb3_gaxnet.gaxnet_qmix.targets import td_lambda_targets
from sb3_gaxnet.gaxnet_qmix.type_aliases import AttentionState
from uav_urllc import UAVURLLCVecEnv, make_uav_vec_env

POLICIES = ["GAXNetPolicy", "AttentionPolicy", "RNNPolicy"]
SMALL = {"batch_size": 4, "buffer_size": 50, "learning_starts": 0}


def _small_model(policy="GAXNetPolicy", env=None, seed=0, **kwargs):
    env = env if env is not None else make_uav_vec_env(2, seed=seed)
    return GAXNetQMIX(policy, env, seed=seed, device="cpu", **{**SMALL, **kwargs})


# ---------------------------------------------------------------- construction
def test_env_id_as_the_only_positional_argument():
    model = GAXNetQMIX("UAVURLLC-v0")
    assert isinstance(model.policy, GAXNetPolicy) and model.n_envs == 1
    assert model.batch_size == 64 and model.mixer == "qmix"


def test_the_defaults_are_the_recommended_rule_on_any_number_of_envs():
    one, eight = GAXNetQMIX("UAVURLLC-v0"), QMIX(make_uav_vec_env(8))
    for model in (one, eight):
        assert (model.learning_rate(1.0), model.learning_rate(0.5), model.learning_rate(0.0)) == (2e-3, 1e-3, 0.0)
        assert isinstance(model.replay_buffer, PrioritizedEpisodeReplayBuffer) and model.replay_buffer.alpha == 0.6
        assert (model.td_lambda, model.target_update_interval, model.agent_td_coef) == (0.5, 100, 1.0)
        epsilons = [model.exploration_schedule(remaining) for remaining in (1.0, 0.975, 0.95, 0.5)]
        assert epsilons == pytest.approx([1.0, 0.525, 0.05, 0.05])  # 1 to 0.05 over the first 5 % of the run
        assert model.policy.q_net.dueling and model.policy.share_parameters and model.policy.q_net.agent_id
        shaping, cost, scale = model.learning_rule.transforms  # what the UAV task declares, at 1; the scale at 0.2
        assert [(t.name, t.coef, t.term is not None) for t in (shaping, cost)] == [
            ("potential_shaping", 1.0, True),
            ("training_cost", 1.0, True),
        ]
        assert (scale.name, scale.coef) == ("reward_scale", 0.2)
    # two updates per episode collected: a rollout is one episode of each env
    assert (one.gradient_steps, eight.gradient_steps) == (2, 16)
    assert GAXNetQMIX("UAVURLLC-v0", train_freq=(40, "step")).gradient_steps == 4  # 40 steps = 2 episodes of 20
    assert GAXNetQMIX("UAVURLLC-v0", gradient_steps=3).gradient_steps == 3


def test_sb3_argument_order_and_keywords():
    assert isinstance(GAXNetQMIX("RNNPolicy", "UAVURLLC-v0").policy, RNNPolicy)
    assert isinstance(GAXNetQMIX(env="UAVURLLC-v0", policy="AttentionPolicy").policy, AttentionPolicy)
    assert isinstance(GAXNetQMIX(GAXNetPolicy, gym.make("UAVURLLC-v0")).policy, GAXNetPolicy)
    assert isinstance(GAXNetQMIX(gym.make("UAVURLLC-v0")).policy, GAXNetPolicy)
    batched = GAXNetQMIX("AttentionPolicy", UAVURLLCVecEnv(5))
    assert batched.n_envs == 5 and batched.replay_buffer.n_envs == 5
    assert isinstance(QMIX("UAVURLLC-v0").policy, RNNPolicy)


def test_unknown_policy_and_bad_arguments():
    with pytest.raises(ValueError, match="unknown policy 'MlpPolicy'"):
        GAXNetQMIX("MlpPolicy")
    with pytest.raises(ValueError, match="policy must be one of"):
        GAXNetQMIX("NoSuchPolicy", "UAVURLLC-v0")
    with pytest.raises(ValueError, match="mixer must be one of"):
        GAXNetQMIX("UAVURLLC-v0", mixer="qtran")
    with pytest.raises(ValueError, match=r"td_lambda must be a finite number in \[0, 1\], got 1.5"):
        GAXNetQMIX("UAVURLLC-v0", td_lambda=1.5)
    with pytest.raises(ValueError, match="batch_size <= buffer_size"):
        GAXNetQMIX("UAVURLLC-v0", batch_size=64, buffer_size=10)
    with pytest.raises(ValueError, match="not in policy_kwargs"):
        GAXNetQMIX("UAVURLLC-v0", policy_kwargs={"mixer": "vdn"})
    with pytest.raises(ValueError, match="sr_mode must be"):
        GAXNetQMIX("UAVURLLC-v0", policy_kwargs={"sr_mode": "matrix"})


@pytest.mark.parametrize(
    ("argument", "value", "message"),
    [
        ("max_grad_norm", -1, r"max_grad_norm must be a finite number in \(0, inf\), got -1"),
        ("max_grad_norm", 0, r"max_grad_norm must be a finite number in \(0, inf\), got 0"),
        ("max_grad_norm", float("nan"), r"max_grad_norm must be a finite number in \(0, inf\), got nan"),
        ("gamma", float("nan"), r"gamma must be a finite number in \(0, 1\], got nan"),
        ("train_freq", 0, r"train_freq must collect >= 1 step or episode between trainings, got 0"),
        ("train_freq", (0, "episode"), r"train_freq must collect >= 1 step .* got \(0, 'episode'\)"),
        ("reward_transforms", {"training_cost": float("inf")}, "training_cost coefficient must be a finite number >= 0"),
        ("reward_transforms", {"potential_shaping": float("nan")}, "potential_shaping coefficient must be a finite number"),
        ("replay_buffer_class", "ReplayBuffer", r"unknown replay_buffer_class 'ReplayBuffer'; the known ones are"),
    ],
)
def test_values_the_learning_rule_is_not_defined_for_are_refused(argument, value, message):
    with pytest.raises(ValueError, match=message):
        GAXNetQMIX("UAVURLLC-v0", **{argument: value})


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ("CartPole-v1", "supports a Dict observation"),
        ("UAVURLLCSingle-v0", "got action space Discrete"),
    ],
)
def test_rejected_spaces_say_what_is_supported(env, message):
    with pytest.raises(ValueError, match=message):
        GAXNetQMIX(env)


def test_rejected_dict_shapes_and_vec_normalize():
    class MissingKey(gym.Env):
        observation_space = gym.spaces.Dict({"own": gym.spaces.Box(0, 1, (2, 3))})
        action_space = gym.spaces.MultiDiscrete([3, 3])

    with pytest.raises(ValueError, match=r"lack \['others', 'observable', 'state'\]"):
        GAXNetQMIX(MissingKey())

    class Uneven(gym.Env):
        observation_space = gym.spaces.Dict({"own": gym.spaces.Box(0, 1, (2, 3))})
        action_space = gym.spaces.MultiDiscrete([3, 4])

    with pytest.raises(ValueError, match="same number of actions"):
        GAXNetQMIX(Uneven())
    with pytest.raises(ValueError, match="VecNormalize"):
        GAXNetQMIX(VecNormalize(UAVURLLCVecEnv(1), norm_obs=False))


# ---------------------------------------------------------------- learning runs
@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize("mixer", ["qmix", "vdn", None])
@pytest.mark.parametrize("n_envs", [1, 3])
def test_every_policy_and_mixer_learns_a_few_hundred_steps(policy, mixer, n_envs):
    model = _small_model(policy, make_uav_vec_env(n_envs, seed=0), mixer=mixer, target_update_interval=2)
    before = [p.detach().clone() for p in model.q_net.parameters()]
    model.learn(300)
    assert model.num_timesteps >= 300 and model.n_updates > 0
    assert any(not th.equal(a, b) for a, b in zip(before, model.q_net.parameters()))
    # the target network followed (hard copies every 2 episodes)
    th.testing.assert_close(
        dict(model.q_net_target.named_parameters()), dict(model.q_net.named_parameters()), atol=0.1, rtol=0
    )


@pytest.mark.parametrize(
    "options", [{}, {"tau": 0.5, "target_update_interval": 3, "replay_buffer_class": "PrioritizedEpisodeReplayBuffer"}]
)
def test_kept_target_values_change_no_update(options):
    # the target network's Q-values of an episode are kept between target updates (EpisodeValueCache); a run
    # that keeps none (a size limit of 0) must end with the same weights
    options = {"target_update_interval": 5, "buffer_size": 12, "gradient_steps": 4, **options}
    models, unrolled = [], []  # the models, and how many episodes each unrolled its target network over
    for max_bytes in (EpisodeValueCache.max_bytes, 0):
        model = _small_model("GAXNetPolicy", **options)  # built and trained in turn: the same random streams
        model.target_value_cache.max_bytes = max_bytes
        episodes, unroll = [], model.q_net_target.unroll
        model.q_net_target.unroll = lambda obs, actions, episodes=episodes, unroll=unroll: (
            episodes.append(len(actions)) or unroll(obs, actions)
        )
        model.learn(600)  # 30 episodes: the buffer of 12 wraps, several target updates
        models.append(model)
        unrolled.append(sum(episodes))
    assert models[0].n_updates == models[1].n_updates > 40
    assert unrolled[1] == models[1].n_updates * 4 and unrolled[0] < 0.5 * unrolled[1]  # most were kept
    th.testing.assert_close(
        dict(models[0].q_net.named_parameters()), dict(models[1].q_net.named_parameters()), atol=1e-5, rtol=1e-4
    )


@pytest.mark.parametrize("options", [{"td_lambda": 0.8}, {"double_q": False}, {"tau": 0.5, "target_update_interval": 1}])
def test_learning_options(options):
    model = _small_model("RNNPolicy", **options)
    model.learn(200)
    assert model.n_updates > 0


@pytest.mark.parametrize("policy_kwargs", [{"share_parameters": True}, {"sr_mode": "pairwise"}, {"hidden_dim": 16}])
def test_policy_kwargs(policy_kwargs):
    model = _small_model("GAXNetPolicy", policy_kwargs=policy_kwargs)
    model.learn(100)
    if policy_kwargs.get("share_parameters"):
        assert model.q_net.f_own.weight.shape[0] == 1
        assert model.q_net.f_own.in_features == 11 + 4  # own features (with the remaining time) + one-hot agent id


@pytest.mark.parametrize(
    "optimizer_kwargs, fused",
    [(None, True), ({"eps": 1e-5}, True), ({"foreach": True}, None), ({"fused": False}, False)],
)
def test_adam_is_fused_unless_the_user_chooses(optimizer_kwargs, fused):
    model = _small_model("RNNPolicy", policy_kwargs={"optimizer_kwargs": optimizer_kwargs})
    group = model.policy.optimizer.param_groups[0]
    assert group["fused"] == fused
    assert group["eps"] == (optimizer_kwargs or {}).get("eps", 1e-8)
    model.learn(100)
    assert model.n_updates > 0


def test_td_lambda_zero_gives_one_step_targets():
    model = _small_model("RNNPolicy")
    model.learn(200)
    batch = model.replay_buffer.sample(4)
    next_value = th.randn(4, batch.rewards.shape[1], 1)
    expected = batch.rewards + model.gamma * (1 - batch.terminated) * next_value
    targets = td_lambda_targets(batch.rewards, batch.terminated, batch.mask, next_value, model.gamma, 0.0)
    th.testing.assert_close(targets, expected)
    # lambda = 1 on a full episode: the discounted return, bootstrapped from the final observation unless the end is
    # terminal (as the time feature makes it)
    rewards, end_is_terminal = batch.rewards[0, :, 0], batch.terminated[0, -1, 0]
    steps = rewards.shape[0]
    bootstrap = model.gamma**steps * (1 - end_is_terminal) * next_value[0, -1, 0]
    monte_carlo = sum(model.gamma**k * rewards[k] for k in range(steps)) + bootstrap
    targets = td_lambda_targets(batch.rewards, batch.terminated, batch.mask, next_value, model.gamma, 1.0)
    th.testing.assert_close(targets[0, 0, 0], monte_carlo)


def test_logs_sb3_keys_and_task_metrics(tmp_path):
    model = _small_model("RNNPolicy", make_uav_vec_env(2, seed=0))
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, log_interval=2)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in (
        "rollout/ep_rew_mean",
        "rollout/exploration_rate",
        "rollout/ep_collisions_mean",
        "rollout/ep_in_range_frac",
        "rollout/ep_latency_ok_frac",
        "rollout/ep_latency_mean_us",
        "train/loss",
        "train/q_taken_mean",
        "train/n_updates",
        "time/fps",
    ):
        assert key in header, key


def test_exploration_schedule():
    model = _small_model("RNNPolicy", exploration_initial_eps=1.0, exploration_final_eps=0.1, exploration_fraction=0.5)
    model.learn(400)
    assert model.exploration_rate == pytest.approx(0.1)


# ---------------------------------------------------------------- SB3 contract
def test_predict_with_and_without_batch_dimension():
    model = _small_model()
    env = gym.make("UAVURLLC-v0")
    obs, _ = env.reset(seed=0)
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (4,) and env.action_space.contains(actions)
    assert state.hidden.shape == (1, 4, 64) and state.sent.shape == (1, 4, 3)
    batched = {key: np.stack([value, value]) for key, value in obs.items()}
    actions2, _ = model.predict(batched, deterministic=True)
    assert actions2.shape == (2, 4) and np.array_equal(actions2[0], actions)


def test_evaluate_policy_eval_and_checkpoint_callbacks(tmp_path):
    model = _small_model("RNNPolicy")
    eval_callback = EvalCallback(UAVURLLCVecEnv(2), n_eval_episodes=2, eval_freq=100, log_path=str(tmp_path), warn=False)
    checkpoint = CheckpointCallback(save_freq=100, save_path=str(tmp_path), name_prefix="ckpt")
    model.learn(400, callback=[eval_callback, checkpoint])
    assert (tmp_path / "evaluations.npz").exists()
    assert len(list(tmp_path.glob("ckpt_*_steps.zip"))) >= 2
    mean, _ = evaluate_policy(model, DummyVecEnv([lambda: gym.make("UAVURLLC-v0")]), n_eval_episodes=2)
    assert np.isfinite(mean)


def _q_values(model, obs):
    obs_tensor, _ = model.policy.obs_to_tensor(obs)
    with th.no_grad():
        q, _, _ = model.q_net(obs_tensor, model.q_net.initial_state(obs["own"].shape[0]))
    return q


@pytest.mark.parametrize("policy", POLICIES)
def test_save_load_round_trip(policy, tmp_path):
    model = _small_model(policy, mixer="vdn", td_lambda=0.5)
    model.learn(200)
    model.save(tmp_path / "model")
    loaded = GAXNetQMIX.load(tmp_path / "model.zip", env=make_uav_vec_env(2))
    assert type(loaded.policy) is type(model.policy) and loaded.mixer == "vdn" and loaded.td_lambda == 0.5
    venv = UAVURLLCVecEnv(3)
    venv.seed(1)
    obs = venv.reset()
    th.testing.assert_close(_q_values(loaded, obs), _q_values(model, obs))
    state_a = state_b = None
    for _ in range(20):
        a, state_a = model.predict(obs, state_a, deterministic=True)
        b, state_b = loaded.predict(obs, state_b, deterministic=True)
        np.testing.assert_array_equal(a, b)
        obs, _, _, _ = venv.step(a)
    loaded.learn(100)  # and training continues


def test_failed_save_leaves_previous_file_intact(tmp_path, monkeypatch):
    model = _small_model("RNNPolicy")
    path = tmp_path / "model.zip"
    model.save(path)
    before = path.read_bytes()
    import stable_baselines3.common.base_class as base_class

    def broken(save_path, *args, **kwargs):
        with open(save_path, "wb") as f:
            f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(base_class, "save_to_zip_file", broken)
    with pytest.raises(OSError, match="disk full"):
        model.save(path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]  # no partial file left behind


def test_replay_buffer_round_trip(tmp_path):
    model = _small_model("RNNPolicy")
    model.learn(200)
    model.save_replay_buffer(tmp_path / "buffer")
    other = _small_model("RNNPolicy")
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    assert other.replay_buffer.n_episodes == model.replay_buffer.n_episodes > 0
    for key, value in model.replay_buffer.observations.items():
        np.testing.assert_array_equal(other.replay_buffer.observations[key], value)
    np.testing.assert_array_equal(other.replay_buffer.actions, model.replay_buffer.actions)
    with pytest.raises(TypeError, match="expected an EpisodeReplayBuffer"):
        import pickle

        (tmp_path / "bad.pkl").write_bytes(pickle.dumps({"not": "a buffer"}))
        other.load_replay_buffer(tmp_path / "bad.pkl")


@pytest.mark.parametrize("policy", ["GAXNetPolicy", "RNNPolicy"])
def test_same_seed_same_parameters(policy):
    def train(seed):
        model = _small_model(policy, make_uav_vec_env(2), seed=seed)
        model.learn(300)
        return model.get_parameters()["policy"]

    a, b, c = train(3), train(3), train(4)
    assert a.keys() == b.keys()
    for key in a:
        th.testing.assert_close(a[key], b[key], rtol=0, atol=0)
    assert any(not th.equal(a[key], c[key]) for key in a)


def test_set_env_and_set_parameters():
    model = _small_model("RNNPolicy")
    model.set_env(make_uav_vec_env(2, episode_length=10))
    assert model.max_episode_steps == 10 and model.replay_buffer.max_episode_steps == 10
    model.learn(100)
    assert model.replay_buffer.lengths[: model.replay_buffer.n_episodes].max() == 10
    other = _small_model("RNNPolicy", seed=9)
    other.set_parameters(model.get_parameters())
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(other.policy.state_dict()[key], value)


# ---------------------------------------------------------------- recurrence and exchange
@pytest.mark.parametrize("policy", POLICIES)
def test_recurrent_state_is_reset_at_episode_starts(policy):
    model = _small_model(policy)
    venv = UAVURLLCVecEnv(2)
    venv.seed(0)
    obs = venv.reset()
    fresh_actions, fresh_state = model.predict(obs, None, deterministic=True)
    state = fresh_state
    for _ in range(5):
        actions, state = model.predict(obs, state, deterministic=True)
    assert any(not np.allclose(a, b) for a, b in zip(state, fresh_state))  # the state moved on
    # episode_start resets environment 0 only
    _, reset_state = model.predict(obs, state, episode_start=np.array([True, False]), deterministic=True)
    _, continued = model.predict(obs, state, episode_start=np.array([False, False]), deterministic=True)
    for r, f, c in zip(reset_state, fresh_state, continued):
        np.testing.assert_allclose(r[0], f[0], atol=1e-6)
        np.testing.assert_allclose(r[1], c[1], atol=1e-6)


UNROLLED_NETWORKS = [
    ("GAXNetPolicy", {}),
    ("GAXNetPolicy", {"share_parameters": True}),
    ("GAXNetPolicy", {"sr_mode": "pairwise", "share_parameters": True, "agent_id": False}),
    ("AttentionPolicy", {}),
    ("AttentionPolicy", {"share_parameters": True}),
    ("AttentionPolicy", {"attend_unobserved": True}),
    ("RNNPolicy", {}),
    ("RNNPolicy", {"share_parameters": True, "last_action": False}),
    ("GAXNetPolicy", {"dueling": True}),
    ("GAXNetPolicy", {"message_range": "unlimited"}),
    ("GAXNetPolicy", {"message_range": "unlimited", "sr_mode": "pairwise", "share_parameters": True}),
    ("RNNPolicy", {"dueling": True, "share_parameters": True}),
]


@pytest.mark.parametrize("policy, policy_kwargs", UNROLLED_NETWORKS)
def test_unroll_equals_stepping_the_network_through_time(policy, policy_kwargs):
    """The training path (``unroll`` over whole episodes) computes what acting computes step by step."""
    env = make_uav_vec_env(2, seed=0, init="random")  # UAVs anywhere: some pairs in sight, some not
    model = _small_model(policy, env, policy_kwargs=policy_kwargs, learning_starts=10_000)
    model.learn(100)  # five episodes of two envs, no update: random parameters, real observations
    batch = model.replay_buffer.sample(4)
    obs, actions = batch.observations, batch.actions
    assert obs["observable"].min() == 0 and obs["observable"].max() == 1  # some pairs are out of sight
    with th.no_grad():
        unrolled = model.q_net.unroll(obs, actions)
        state = model.q_net.initial_state(4)
        for t in range(unrolled.shape[1]):
            q, state, _ = model.q_net({key: value[:, t] for key, value in obs.items()}, state)
            th.testing.assert_close(unrolled[:, t], q, rtol=1e-5, atol=1e-5)
            if t < actions.shape[1]:
                state = model.q_net.observe_actions(state, actions[:, t])


@pytest.mark.parametrize("policy", POLICIES)
def test_dueling_head_is_the_value_plus_centred_advantages(policy):
    model = _small_model(policy, policy_kwargs={"dueling": True})
    network = model.q_net
    head = network.f_out if hasattr(network, "f_out") else network.fc2
    z = th.randn(4, 3, network.hidden_dim)  # agent-major (N, B, H)
    q = network._q_values(head, z)
    th.testing.assert_close(q.mean(dim=-1, keepdim=True), network.value_out(z))  # V is the mean over actions
    th.testing.assert_close(q - q.mean(dim=-1, keepdim=True), head(z) - head(z).mean(dim=-1, keepdim=True))
    assert any("value_out" in key for key in model.policy.state_dict())  # saved with the model
    model.learn(60)  # trains, and acts through the same head
    assert all(p.grad is not None for p in network.value_out.parameters())


def test_pair_transpose_index():
    n = 4
    sent = np.array(
        [[10 * m + (j if j < m else j + 1) for j in range(n - 1)] for m in range(n)]
    )  # sent[m, j] = 10 m + (target)
    received = sent.reshape(-1)[pair_transpose_index(n)].reshape(n, n - 1)
    for n_ in range(n):
        for j in range(n - 1):
            m = j if j < n_ else j + 1
            assert received[n_, j] == 10 * m + n_  # n receives what m addressed to n


def test_sr_exchange_passes_m_previous_weight_to_n_only():
    """Perturbing what agent m sent about agent n changes agent n's utility alone, and only when n observes m."""
    model = _small_model("GAXNetPolicy")
    net = model.q_net
    venv = UAVURLLCVecEnv(1, init="random")
    venv.seed(0)
    obs_tensor, _ = model.policy.obs_to_tensor(venv.reset())
    z = th.randn(1, 4, 64)
    w_bar = th.rand(1, 4, 3)
    observable = obs_tensor["observable"].clone()
    observable[:] = 1.0
    observable[0, 2, :] = 0.0  # agent 2 observes nobody; the others observe everybody
    obs_tensor["observable"] = observable
    with th.no_grad():
        base, _, _ = net(obs_tensor, AttentionState(z, w_bar))
        for m, n in [(0, 1), (3, 0), (1, 3), (1, 2)]:
            k = n if n < m else n - 1  # n's position among m's others
            bumped = w_bar.clone()
            bumped[0, m, k] += 0.5
            q, _, _ = net(obs_tensor, AttentionState(z, bumped))
            changed = (q - base).abs().amax(dim=-1)[0] > 1e-7
            expected = [agent == n and n != 2 for agent in range(4)]
            assert changed.tolist() == expected, (m, n, changed)


def test_unlimited_messages_reach_agents_out_of_view():
    """``message_range="unlimited"``: what m sent n changes n's utility (alone) even where n does not observe m, and the
    SR of an unobserved pair is kept; the default range drops it (the test above)."""
    model = _small_model("GAXNetPolicy", policy_kwargs={"message_range": "unlimited"})
    net = model.q_net
    venv = UAVURLLCVecEnv(1, init="random")
    venv.seed(0)
    obs_tensor, _ = model.policy.obs_to_tensor(venv.reset())
    obs_tensor["observable"][:] = 0.0  # nobody observes anybody
    z, w_bar = th.randn(1, 4, 64), th.rand(1, 4, 3)
    with th.no_grad():
        base, state, extras = net(obs_tensor, AttentionState(z, w_bar))
        assert (extras["sr"] != 0).all() and (extras["attention"] == 0).all()
        for m, n in [(0, 1), (3, 0), (1, 2)]:
            bumped = w_bar.clone()
            bumped[0, m, n if n < m else n - 1] += 0.5
            q, _, _ = net(obs_tensor, AttentionState(z, bumped))
            assert ((q - base).abs().amax(dim=-1)[0] > 1e-7).tolist() == [agent == n for agent in range(4)], (m, n)
    with pytest.raises(ValueError, match="message_range must be one of"):
        _small_model("GAXNetPolicy", policy_kwargs={"message_range": "everywhere"})
    with pytest.raises(ValueError, match="needs the SR exchange"):
        _small_model("AttentionPolicy", policy_kwargs={"message_range": "unlimited"})


def test_attending_to_unobserved_agents_gives_the_head_an_input_where_nobody_is_in_view():
    """``attend_unobserved=True`` (the exchange study's control): with nobody in view each agent's weights still sum to
    1 over the others, so the head reads the values of empty pairs; the default attention gives it zeros there, and the
    two agree wherever every other agent is in view."""
    venv = UAVURLLCVecEnv(1, init="random")
    venv.seed(0)
    masked = _small_model("AttentionPolicy")
    everyone = _small_model("AttentionPolicy", policy_kwargs={"attend_unobserved": True})
    everyone.q_net.load_state_dict(masked.q_net.state_dict())  # the same weights: only the softmax's range differs
    obs_tensor, _ = masked.policy.obs_to_tensor(venv.reset())
    state = masked.q_net.initial_state(1)
    with th.no_grad():
        for in_view in (0.0, 1.0):
            obs_tensor["observable"][:] = in_view
            (q_masked, _, masked_extras), (q_all, _, all_extras) = (m.q_net(obs_tensor, state) for m in (masked, everyone))
            th.testing.assert_close(all_extras["attention"].sum(dim=-1), th.ones(1, 4))
            if in_view:
                th.testing.assert_close(q_all, q_masked)
            else:
                assert (masked_extras["attention"] == 0).all() and (q_all - q_masked).abs().amax() > 1e-6


def test_sr_weights_are_zero_for_unobservable_pairs():
    model = _small_model("GAXNetPolicy")
    venv = UAVURLLCVecEnv(8, init="random")
    venv.seed(2)
    obs = venv.reset()
    _, state, extras = model.policy.act_with_extras(obs, None)
    unseen = obs["observable"] == 0
    assert unseen.any() and (~unseen).any()
    assert np.all(extras["sr"][unseen] == 0) and np.all(state.sent[unseen] == 0)
    assert np.all(extras["attention"][unseen] == 0)
    seen_rows = obs["observable"].sum(-1) > 0
    np.testing.assert_allclose(extras["attention"].sum(-1)[seen_rows], 1.0, rtol=1e-5)


def test_tensorboard_logging(tmp_path):
    model = _small_model("RNNPolicy", tensorboard_log=str(tmp_path))
    model.learn(200, tb_log_name="uav")
    (run,) = tmp_path.glob("uav_1")
    assert any(path.name.startswith("events.out.tfevents") for path in run.iterdir())
