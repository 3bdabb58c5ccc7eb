"""Options of the learning rule: reward transforms (potential-based shaping, a training cost), prioritised episode
replay, advantage learning and the per-agent TD loss, through the loss's public functions."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.common.buffers import EpisodeBatch, PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.common.reward_transforms import PotentialShaping, RewardScale, TrainingCost, make_reward_transforms
from sb3_gaxnet.gaxnet_qmix.targets import action_gap, loss_statistics, masked_td_error, td_loss, training_rewards
from uav_urllc import UAVURLLCConfig, UAVURLLCCore, make_uav_vec_env
from uav_urllc.core import agent_rewards
from uav_urllc.shaping import CollisionCost, DistancePotential

TINY = {"batch_size": 4, "buffer_size": 50}
#: The paper's learning rule (the constructors' defaults before 0.2.0).
PAPER_RULE = {
    "learning_rate": 8e-4,
    "gradient_steps": 1,
    "td_lambda": 0.0,
    "target_update_interval": 200,
    "exploration_initial_eps": 0.3,
    "exploration_fraction": 0.2,
    "agent_td_coef": 0.0,
    "replay_buffer_class": None,
    "policy_kwargs": {"dueling": False},
}


def first_feature(observation):
    return observation["own"][..., 0].sum(-1)


def _collected(shaping_coef, potential=first_feature, transforms=(), **kwargs):
    model = GAXNetQMIX(
        "RNNPolicy",
        make_uav_vec_env(2, seed=0),
        seed=0,
        learning_starts=10**6,  # random actions only: both models see the same episodes
        reward_transforms=[PotentialShaping(shaping_coef, term=potential), *transforms],
        **TINY,
        **kwargs,
    )
    model.learn(200)
    return model


def _training_rewards(model, batch, per_agent=False):
    return training_rewards(batch, model.learning_rule.transforms, model.loss_coefficients(), per_agent)


def test_shaping_adds_exactly_gamma_phi_next_minus_phi():
    c, model = 0.7, _collected(0.7, gamma=0.9)
    batch = model.replay_buffer.sample(4)
    phi = batch.observations["own"][..., 0].sum(-1).unsqueeze(-1)  # (B, T+1, 1)
    expected = batch.rewards + c * (0.9 * (1 - batch.terminated) * phi[:, 1:] - phi[:, :-1])
    th.testing.assert_close(_training_rewards(model, batch), expected)
    unshaped = _collected(0.0)
    assert _training_rewards(model, batch) is not batch.rewards
    assert _training_rewards(unshaped, batch) is batch.rewards  # c = 0 adds nothing
    np.testing.assert_array_equal(model.replay_buffer.rewards, unshaped.replay_buffer.rewards)  # the env's rewards


def test_shaping_drops_the_potential_after_a_termination():
    model = _collected(1.0, gamma=1.0)
    obs = {key: th.ones(1, 3, *space.shape) for key, space in model.observation_space.spaces.items()}
    batch = EpisodeBatch(
        observations=obs,
        actions=th.zeros(1, 2, 4, dtype=th.long),
        rewards=th.zeros(1, 2, 1),
        terminated=th.tensor([[[0.0], [1.0]]]),
        mask=th.ones(1, 2, 1),
    )
    phi = 4.0  # four agents with own[..., 0] = 1
    np.testing.assert_allclose(_training_rewards(model, batch).flatten().numpy(), [phi - phi, 0.0 - phi])


def test_a_transform_uses_the_term_its_env_declares_or_needs_one(tmp_path):
    model = GAXNetQMIX(
        "RNNPolicy", make_uav_vec_env(2, seed=0, shaping_separation=2.0), reward_transforms={"potential_shaping": 1.0}
    )
    (shaping,) = model.learning_rule.transforms
    assert isinstance(shaping, PotentialShaping) and isinstance(shaping.term, DistancePotential)
    assert shaping.term.separation == 2.0
    no_terms = VecEnvWithout(make_uav_vec_env(2, seed=0), ("shaping_potential", "training_cost"))
    with pytest.raises(ValueError, match=r"PotentialShaping\(1\.0\) needs a shaping_potential: pass term="):
        GAXNetQMIX("RNNPolicy", no_terms, reward_transforms={"potential_shaping": 1.0})
    GAXNetQMIX("RNNPolicy", no_terms, reward_transforms={"potential_shaping": 0.0})  # off: no term needed
    shaped = GAXNetQMIX("RNNPolicy", make_uav_vec_env(1, seed=0), reward_transforms={"potential_shaping": 1.0}, batch_size=2)
    shaped.learn(60)
    shaped.save(tmp_path / "shaped")
    loaded = GAXNetQMIX.load(tmp_path / "shaped")  # to act: no env, so no term yet
    assert loaded.learning_rule.transforms[0].term is None
    loaded.predict(make_uav_vec_env(1, seed=1).reset(), episode_start=np.ones(1, dtype=bool))
    loaded.set_env(make_uav_vec_env(1, seed=1))  # an env binds it, and training goes on
    assert isinstance(loaded.learning_rule.transforms[0].term, DistancePotential)
    loaded.learn(40)
    with pytest.raises(ValueError, match=r"PotentialShaping\(1\.0\) needs a shaping_potential"):
        loaded.set_env(VecEnvWithout(make_uav_vec_env(1, seed=0), ("shaping_potential",)))
    for bad in (-1, float("nan"), float("inf"), "1"):
        with pytest.raises(ValueError, match=rf"the training_cost coefficient must be a finite number >= 0, got {bad!r}"):
            TrainingCost(bad)
    with pytest.raises(ValueError, match=r"unknown reward transforms \['shaping'\]; the known ones are"):
        make_reward_transforms({"shaping": 1.0})
    with pytest.raises(ValueError, match="each transform once"):
        make_reward_transforms([TrainingCost(1.0), TrainingCost(2.0)])
    assert make_reward_transforms(None) == ()
    with pytest.raises(ValueError, match=r"reward_transforms must be 'declared', a mapping .* got 'shaping'"):
        make_reward_transforms("shaping")


def test_the_default_transforms_are_on_where_the_env_declares_their_term(tmp_path):
    declared = make_reward_transforms("declared")
    assert [(type(t), t.coef, t.where_declared) for t in declared] == [
        (PotentialShaping, 1.0, True),
        (TrainingCost, 1.0, True),
        (RewardScale, 0.2, True),
    ]
    shaping, cost, scale = GAXNetQMIX("RNNPolicy", make_uav_vec_env(1, seed=0)).learning_rule.transforms  # the default
    assert isinstance(shaping.term, DistancePotential) and isinstance(cost.term, CollisionCost) and scale.coef == 0.2
    hidden = ("shaping_potential", "training_cost")
    plain = GAXNetQMIX("RNNPolicy", VecEnvWithout(make_uav_vec_env(1, seed=0), hidden), batch_size=2)
    off_shaping, off_cost, scale = plain.learning_rule.transforms  # no term declared: off, not refused; the scale stays
    assert [(t.coef, t.term) for t in (off_shaping, off_cost)] == [(0.0, None), (0.0, None)]
    coefficients = plain.loss_coefficients()
    assert (coefficients["potential_shaping"], coefficients["training_cost"]) == (0.0, 0.0)
    plain.learn(60)
    batch = plain.replay_buffer.sample(2)
    coefficients = plain.loss_coefficients()
    assert coefficients["reward_scale"] == pytest.approx(0.2 / scale.sigma) and scale.sigma != 1.0
    th.testing.assert_close(
        training_rewards(batch, plain.learning_rule.transforms, coefficients), batch.rewards * coefficients["reward_scale"]
    )
    plain.save(tmp_path / "plain")  # what was asked for is saved, so an env that declares the terms turns them on
    again = GAXNetQMIX.load(tmp_path / "plain", env=make_uav_vec_env(1, seed=0)).learning_rule.transforms
    assert (again[0].coef, again[1].coef) == (1.0, 1.0)
    assert isinstance(again[0].term, DistancePotential) and isinstance(again[1].term, CollisionCost)


class VecEnvWithout(VecEnvWrapper):
    """A VecEnv that hides some attributes of the env it wraps."""

    def __init__(self, venv, hidden):
        super().__init__(venv)
        self.hidden = hidden

    def has_attr(self, attr_name):
        return attr_name not in self.hidden and self.venv.has_attr(attr_name)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()


def test_the_distance_potential_of_the_task():
    config = UAVURLLCConfig()
    core = UAVURLLCCore(config, 3)
    core.seed(0)
    core.reset()
    obs = core.joint_observation()
    distance = np.linalg.norm(core.positions - core.target[:, None, :], axis=-1)  # (B, N) in m
    expected = -np.maximum(distance - config.urllc_range, 0).sum(-1) / config.grid_size
    np.testing.assert_allclose(DistancePotential(config)(obs), expected, rtol=1e-5)
    tensors = {key: th.as_tensor(value) for key, value in obs.items()}
    np.testing.assert_allclose(DistancePotential(config)(tensors).numpy(), expected, rtol=1e-5)
    raw = UAVURLLCConfig(normalize_obs=False)
    raw_core = UAVURLLCCore(raw, 3)
    raw_core.seed(0)
    raw_core.reset()
    np.testing.assert_allclose(DistancePotential(raw)(raw_core.joint_observation()), expected, rtol=1e-5)


def test_the_separation_term_of_the_potential():
    config = UAVURLLCConfig(shaping_separation=2.0)
    core = UAVURLLCCore(config, 2)
    core.seed(0)
    core.reset()
    core.positions[:] = [[[0, 0], [300, 400], [3000, 3000], [3600, 3000]]]  # pairs 500 m and 600 m apart
    core._update_observation(np.arange(2), first=True)
    obs = core.joint_observation()
    clearance = config.collision_distance + config.uav_step
    distance = np.linalg.norm(core.positions - core.target[:, None, :], axis=-1)
    plain = -np.maximum(distance - config.urllc_range, 0) / config.grid_size
    inside = np.array([clearance - 500, clearance - 500, clearance - 600, clearance - 600])  # each UAV sees its partner
    assert clearance > 600
    np.testing.assert_allclose(DistancePotential(UAVURLLCConfig(shaping_separation=0.0)).per_agent(obs), plain, rtol=1e-5)
    assert DistancePotential(UAVURLLCConfig()).separation == 5.0  # the default: the recommended rule's weight
    expected = plain - 2.0 * inside / config.grid_size
    np.testing.assert_allclose(DistancePotential(config).per_agent(obs), expected, rtol=1e-5, atol=1e-6)
    tensors = {key: th.as_tensor(value) for key, value in obs.items()}
    np.testing.assert_allclose(DistancePotential(config)(tensors).numpy(), expected.sum(-1), rtol=1e-5)
    with pytest.raises(ValueError, match="shaping_separation must be a finite number >= 0, got -1"):
        UAVURLLCConfig(shaping_separation=-1)


@pytest.mark.parametrize("normalize_obs", [True, False])
def test_the_collision_cost_is_minus_the_collision_part_of_the_reward(normalize_obs):
    config = UAVURLLCConfig(normalize_obs=normalize_obs, collision_penalty=-0.7)
    core = UAVURLLCCore(config, 64)
    core.seed(3)
    core.reset()
    rng, collided = np.random.default_rng(0), 0
    core.positions[:] = core.prev_positions[:] = rng.uniform(1400, 2400, core.positions.shape)  # crowded
    core._update_observation(np.arange(64), first=True)
    for _ in range(config.episode_length):
        positions, target = core.positions.copy(), core.target.copy()
        _, _, metrics = core.step(rng.integers(0, 8, (64, config.n_uavs)))
        d_target = np.linalg.norm(core.target[:, None] - core.positions, axis=-1)
        d_prev = np.linalg.norm(target[:, None] - positions, axis=-1)
        no_pairs = np.full((64, config.n_uavs, config.n_uavs), np.inf)
        collision_part = metrics["agent_rewards"] - agent_rewards(config, d_target, d_prev, no_pairs)
        np.testing.assert_allclose(CollisionCost(config).per_agent(core.joint_observation()), -collision_part, atol=1e-9)
        collided += metrics["collisions"].sum()
    assert collided > 0  # random play collides: the test compares non-zero costs too


def test_the_cost_lowers_the_training_reward_by_k_times_the_cost_of_the_next_state():
    k, model = 2.0, _collected(0.0, transforms=[TrainingCost(2.0)], agent_td_coef=1.0)
    batch = model.replay_buffer.sample(4)
    cost = CollisionCost(UAVURLLCConfig())
    per_agent = cost.per_agent(batch.observations)[:, 1:]  # (B, T, N) of the states after each step
    th.testing.assert_close(_training_rewards(model, batch, per_agent=True), batch.agent_rewards - k * per_agent)
    th.testing.assert_close(_training_rewards(model, batch), batch.rewards - k * per_agent.sum(-1, keepdim=True))
    np.testing.assert_array_equal(model.replay_buffer.rewards, _collected(0.0).replay_buffer.rewards)  # the env's


# ---------------------------------------------------------------- prioritised replay
def _buffer(n_episodes=4, alpha=1.0):
    observation = spaces.Dict({"own": spaces.Box(0, 1, (2, 1)), "state": spaces.Box(0, 1, (1,))})
    buffer = PrioritizedEpisodeReplayBuffer(10, observation, spaces.MultiDiscrete([2, 2]), 2, n_envs=1, alpha=alpha)
    for _ in range(n_episodes):
        for t in range(2):
            obs = {"own": np.zeros((1, 2, 1)), "state": np.zeros((1, 1))}
            buffer.add(obs, obs, np.zeros((1, 2)), np.ones(1), np.zeros(1), np.array([t == 1]))
    return buffer


def test_prioritised_replay_draws_by_priority_with_importance_weights():
    buffer = _buffer()
    np.testing.assert_allclose(buffer.probabilities(), 0.25)  # new episodes share the largest priority
    buffer.update_priorities(np.array([0, 1, 2, 3]), np.array([1.0, 1.0, 1.0, 5.0]) - buffer.priority_eps)
    probabilities = buffer.probabilities()
    np.testing.assert_allclose(probabilities, [0.125, 0.125, 0.125, 0.625])
    np.random.seed(0)
    counts = np.bincount(np.concatenate([buffer.sample(1).indices for _ in range(4000)]), minlength=4)
    np.testing.assert_allclose(counts / 4000, probabilities, atol=0.03)
    batch = buffer.sample(1, progress=0.5)
    assert batch.weights.shape == (1, 1, 1) and float(batch.weights) == pytest.approx(1.0)  # normalised by the batch max
    np.random.seed(1)
    batch = buffer.sample(4, progress=1.0)  # beta = 1
    expected = (4 * probabilities[batch.indices]) ** -1.0
    np.testing.assert_allclose(batch.weights.flatten().numpy(), expected / expected.max(), rtol=1e-6)
    assert buffer.max_priority == pytest.approx(5.0)
    obs = {"own": np.zeros((1, 2, 1)), "state": np.zeros((1, 1))}
    for t in range(2):  # a fifth episode arrives with the largest priority so far
        buffer.add(obs, obs, np.zeros((1, 2)), np.ones(1), np.zeros(1), np.array([t == 1]))
    assert buffer.priorities[4] == pytest.approx(5.0)
    with pytest.raises(ValueError, match="one finite priority per index"):
        buffer.update_priorities(np.array([0]), np.array([np.nan]))
    assert np.allclose(_buffer(alpha=0.0).probabilities(), 0.25)


def test_the_learner_updates_priorities_and_weights_its_loss():
    model = GAXNetQMIX(
        "RNNPolicy", make_uav_vec_env(2, seed=0), seed=0, replay_buffer_class=PrioritizedEpisodeReplayBuffer, **TINY
    )
    model.learn(400)
    buffer = model.replay_buffer
    assert isinstance(buffer, PrioritizedEpisodeReplayBuffer) and model.n_updates > 0
    stored = buffer.priorities[: buffer.n_episodes]
    assert len(np.unique(stored)) > 2  # the TD errors of sampled episodes replaced the initial priority
    batch = buffer.sample(4, progress=1.0)
    loss = model.compute_loss(batch)
    _, priorities = loss_statistics(batch, loss)
    unweighted = model.compute_loss(batch._replace(weights=None))
    assert priorities.shape == (4,) and np.all(priorities >= 0)
    assert loss.loss.item() <= unweighted.loss.item() + 1e-6  # weights are at most 1


def test_advantage_learning_lowers_the_targets_by_the_action_gap():
    model = _collected(0.0)
    batch = model.replay_buffer.sample(4)
    obs, mask = batch.observations, batch.mask
    plain, _ = loss_statistics(batch, model.compute_loss(batch))
    model.advantage_coef = 0.5
    lowered, _ = loss_statistics(batch, model.compute_loss(batch))
    with th.no_grad():
        target_q = model.q_net_target.unroll(obs, batch.actions)[:, :-1]
        gap = action_gap(target_q, batch.actions, obs["state"][:, :-1], None, model.mixer_net_target)
        greedy = target_q.argmax(dim=-1)
        no_gap = action_gap(target_q, greedy, obs["state"][:, :-1], None, model.mixer_net_target)
    assert bool((gap >= -1e-6).all()) and float((gap * mask).sum()) > 0  # random actions are worse than the best
    th.testing.assert_close(no_gap, th.zeros_like(no_gap))  # the best actions have no gap
    expected = plain["target_mean"] - 0.5 * float((gap * mask).sum() / mask.sum())
    assert lowered["target_mean"] == pytest.approx(expected, rel=1e-5)


def test_advantage_learning_counts_only_available_actions():
    model = _collected(0.0)
    target_q = th.tensor([[[[1.0, 5.0, 2.0]] * 4]])  # (B=1, T=1, N=4, A=3); action 1 would be best
    available = th.tensor([[[[True, False, True]] * 4] * 2])  # (B, T+1, N, A): action 1 unavailable
    state = th.zeros(1, 1, model.observation_space["state"].shape[0])
    gap = action_gap(target_q, th.full((1, 1, 4), 2), state, available[:, :-1], model.mixer_net_target)  # 2 is the best
    th.testing.assert_close(gap, th.zeros_like(gap))
    with pytest.raises(ValueError, match=r"advantage_coef must be in \[0, 1\), got 1.0"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(1), advantage_coef=1.0)


# ---------------------------------------------------------------- per-agent TD loss
class PerAgentFeature:
    """A potential with per-agent terms: each agent's first own feature."""

    def __call__(self, observation):
        return self.per_agent(observation).sum(-1)

    @staticmethod
    def per_agent(observation):
        return observation["own"][..., 0]


def test_the_replay_stores_each_agents_reward_from_the_env():
    model = _collected(0.0, agent_td_coef=1.0)
    buffer = model.replay_buffer
    assert buffer.agent_rewards is not None and buffer.n_episodes >= 4
    stored = slice(0, buffer.n_episodes)
    np.testing.assert_allclose(buffer.agent_rewards[stored].sum(-1), buffer.rewards[stored], atol=1e-5)
    assert np.abs(buffer.agent_rewards[stored]).sum() > 0
    assert _collected(0.0, agent_td_coef=0.0).replay_buffer.agent_rewards is None  # stored only when trained on


def test_per_agent_shaping_adds_gamma_phi_n_next_minus_phi_n():
    c, model = 0.7, _collected(0.7, potential=PerAgentFeature(), gamma=0.9, agent_td_coef=1.0)
    batch = model.replay_buffer.sample(4)
    phi = batch.observations["own"][..., 0]  # (B, T+1, N)
    expected = batch.agent_rewards + c * (0.9 * (1 - batch.terminated) * phi[:, 1:] - phi[:, :-1])
    th.testing.assert_close(_training_rewards(model, batch, per_agent=True), expected)
    model.learning_rule = model.learning_rule._replace(transforms=(PotentialShaping(0.7, term=first_feature),))
    with pytest.raises(ValueError, match="needs per-agent terms of the training reward"):
        _training_rewards(model, batch, per_agent=True)


@pytest.mark.parametrize("mixer", ["qmix", "vdn"])
def test_the_per_agent_td_loss_adds_beta_times_each_agents_squared_error(mixer):
    beta, model = 0.5, _collected(0.0, agent_td_coef=0.5, mixer=mixer, td_lambda=0.6, gamma=0.95)
    batch = model.replay_buffer.sample(4)
    loss = model.compute_loss(batch).loss
    model.learning_rule = model.learning_rule._replace(agent_td_coef=0.0)
    team_loss = model.compute_loss(batch).loss
    with th.no_grad():
        q = model.q_net.unroll(batch.observations, batch.actions)
        q_taken = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
        target_q = model.q_net_target.unroll(batch.observations, batch.actions)[:, 1:]
        next_q = target_q.gather(-1, q[:, 1:].argmax(-1, keepdim=True)).squeeze(-1)  # double Q
        # TD(lambda) per agent, by the recursion y_t = r_t + gamma [(1 - lambda) V'_{t+1} + lambda y_{t+1}]
        targets, running = th.zeros_like(next_q), next_q[:, -1]
        for t in reversed(range(next_q.shape[1])):
            continues = batch.mask[:, t + 1] if t + 1 < next_q.shape[1] else th.zeros_like(batch.mask[:, t])
            blend = next_q[:, t] + 0.6 * continues * (running - next_q[:, t])
            running = batch.agent_rewards[:, t] + 0.95 * (1 - batch.terminated[:, t]) * blend
            targets[:, t] = running
        error = (q_taken - targets) * batch.mask
        expected = team_loss + beta * (error**2).sum() / batch.mask.sum()  # summed over agents
    th.testing.assert_close(loss.detach(), expected, rtol=1e-5, atol=1e-6)


def test_the_per_agent_td_loss_needs_agent_rewards():
    with pytest.raises(ValueError, match=r"agent_td_coef must be a finite number in \[0, inf\), got -0\.1"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(2), agent_td_coef=-0.1)

    class NoAgentRewards(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            for info in infos:
                info.pop("agent_rewards")
            return obs, rewards, dones, infos

    model = GAXNetQMIX("RNNPolicy", NoAgentRewards(make_uav_vec_env(2, seed=0)), agent_td_coef=1.0, **TINY)
    with pytest.raises(ValueError, match=r"needs each agent's part of the reward .* envs \[0, 1\] have none"):
        model.learn(40)


# ---------------------------------------------------------------- Huber loss, exploration by steps
def test_the_huber_loss_is_the_squared_error_near_the_target_and_linear_beyond():
    batch = EpisodeBatch(
        observations={},
        actions=th.zeros(1, 4, 1, dtype=th.long),
        rewards=th.zeros(1, 4, 1),
        terminated=th.zeros(1, 4, 1),
        mask=th.tensor([[[1.0], [1.0], [1.0], [0.0]]]),  # the last step is padding
    )
    values, targets = th.tensor([[[0.5], [3.0], [-2.0], [100.0]]]), th.zeros(1, 4, 1)
    squared, errors = masked_td_error(batch, values, targets)
    huber, same_errors = masked_td_error(batch, values, targets, huber_delta=1.0)
    assert squared.item() == pytest.approx((0.25 + 9.0 + 4.0) / 3)
    assert huber.item() == pytest.approx((0.25 + (2 * 3.0 - 1) + (2 * 2.0 - 1)) / 3)  # linear beyond delta
    th.testing.assert_close(errors, same_errors)
    model = _collected(0.0, huber_delta=0.1, agent_td_coef=0.0, replay_buffer_class=None)  # the TD loss alone
    batch = model.replay_buffer.sample(4)
    loss = model.compute_loss(batch)
    assert model.learning_rule.huber_delta == 0.1
    assert loss.loss.item() <= float(((loss.td_error**2).sum() / batch.mask.sum()).item())
    with pytest.raises(ValueError, match=r"huber_delta must be None or a finite number > 0, got 0"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(1), huber_delta=0)


def test_exploration_by_steps_falls_over_that_many_steps_whatever_the_run():
    for budget in (400, 800):
        model = GAXNetQMIX(
            "RNNPolicy", make_uav_vec_env(2, seed=0), exploration_initial_eps=1.0, exploration_steps=200, **TINY
        )
        rates = []  # (steps so far, epsilon), recorded before each step's update of epsilon
        model.learn(budget, callback=RecordRate(rates))
        before = [rate for steps, rate in rates if steps < 200]
        assert before[0] == 1.0 and all(rate > 0.05 for rate in before[1:])
        assert all(rate == pytest.approx(0.05) for steps, rate in rates if steps > 200)
    with pytest.raises(ValueError, match="exploration_steps must be None or a finite number > 0, got -5"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(1), exploration_steps=-5)


class RecordRate(BaseCallback):
    def __init__(self, rates):
        super().__init__()
        self.rates = rates

    def _on_step(self):
        self.rates.append((self.model.num_timesteps - 2, self.model.exploration_rate))
        return True


class ScaledRewards(VecEnvWrapper):
    """The env's rewards times ``factor`` (and nothing else changed)."""

    def __init__(self, venv, factor):
        super().__init__(venv)
        self.factor = factor

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards * self.factor, dones, infos


def _scaled_run(factor, transforms, steps=400):
    venv = ScaledRewards(make_uav_vec_env(2, seed=0), factor)
    # the paper's rule: the team TD loss on uniform replay (ScaledRewards does not scale the infos' per-agent rewards),
    # one update of one-step targets per rollout, so that float rounding does not grow into other actions in 400 steps
    model = GAXNetQMIX("RNNPolicy", venv, seed=0, reward_transforms=transforms, **PAPER_RULE, **TINY)
    model.learn(steps)
    return model


def test_reward_scale_divides_by_the_running_standard_deviation_of_the_rewards():
    model = _collected(0.0, transforms=[RewardScale(2.0)])
    (scale,) = [t for t in model.learning_rule.transforms if isinstance(t, RewardScale)]
    collected = model.replay_buffer.rewards[: model.replay_buffer.n_episodes].ravel()  # every step of 10 episodes
    assert scale.sigma == pytest.approx(collected.std(), rel=1e-3) and collected.std() > 0
    assert model.loss_coefficients()["reward_scale"] == pytest.approx(2.0 / collected.std(), rel=1e-3)
    batch = model.replay_buffer.sample(4)
    th.testing.assert_close(_training_rewards(model, batch), batch.rewards * 2.0 / scale.sigma)
    assert scale is model.reward_transforms[-1]  # the model's own statistics, saved with it
    with pytest.raises(ValueError, match="takes no term"):
        RewardScale(1.0, term=first_feature)


def test_reward_scale_puts_the_target_networks_values_in_the_units_of_its_factor_now():
    model = _collected(0.0, transforms=[RewardScale(1.0)], advantage_coef=0.5, agent_td_coef=1.0)
    (scale,) = [t for t in model.learning_rule.transforms if isinstance(t, RewardScale)]
    assert scale.target_coef is None and model.loss_coefficients()["target_scale"] == 1.0  # no target update yet
    scale.on_target_update()
    scale.observe(np.array([3.0, -3.0]))  # the reward's spread grows after the copy: the factor falls
    factor = scale.loss_coef() / scale.target_coef
    assert 0.0 < factor < 0.9 and model.loss_coefficients()["target_scale"] == pytest.approx(factor)
    batch = model.replay_buffer.sample(4)
    target_q, rule, coefficients = model.target_q_values(batch), model.learning_rule, model.loss_coefficients()

    def targets(target_scale):
        return td_loss(batch, target_q, model.networks(), rule, {**coefficients, "target_scale": target_scale}).targets

    # the targets are linear in the target networks' values (TD(lambda), the action gap): only that part is scaled
    th.testing.assert_close(targets(factor) - targets(0.0), factor * (targets(1.0) - targets(0.0)))
    assert not th.allclose(targets(factor), targets(1.0))
    trained = GAXNetQMIX(
        "RNNPolicy",
        make_uav_vec_env(2, seed=0),
        seed=0,
        reward_transforms={"reward_scale": 1.0},
        target_update_interval=1,
        **TINY,
    )
    trained.learn(200)  # a target update after every rollout: each takes the factor of its time
    (scale,) = trained.learning_rule.transforms[-1:]
    assert scale.target_coef is not None
    assert trained.loss_coefficients()["target_scale"] == pytest.approx(scale.loss_coef() / scale.target_coef)


def test_reward_scale_makes_training_the_same_whatever_the_reward_unit(tmp_path):
    """Rewards times 10 train the same network under reward_scale (not without it); the statistics are saved."""
    plain, scaled = _scaled_run(1.0, {"reward_scale": 1.0}), _scaled_run(10.0, {"reward_scale": 1.0})
    unscaled = _scaled_run(10.0, None)
    assert plain.n_updates > 0
    weights = [dict(model.policy.state_dict()) for model in (plain, scaled, unscaled)]
    for key, value in weights[0].items():
        th.testing.assert_close(weights[1][key], value, rtol=1e-3, atol=1e-4)
    assert any(not th.allclose(weights[2][key], value, atol=1e-3) for key, value in weights[0].items())
    scaled.save(tmp_path / "scaled.zip")
    loaded = GAXNetQMIX.load(tmp_path / "scaled.zip", env=ScaledRewards(make_uav_vec_env(2, seed=0), 10.0))
    assert loaded.loss_coefficients()["reward_scale"] == pytest.approx(scaled.loss_coefficients()["reward_scale"])
