"""Options of the learning rule: potential-based shaping of the training reward, prioritised episode replay."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.common.buffers import EpisodeBatch, PrioritizedEpisodeReplayBuffer
from uav_urllc import UAVURLLCConfig, UAVURLLCCore, make_uav_vec_env
from uav_urllc.shaping import DistancePotential

TINY = {"batch_size": 4, "buffer_size": 50}


def first_feature(observation):
    return observation["own"][..., 0].sum(-1)


def _collected(shaping_coef, potential=first_feature, **kwargs):
    model = GAXNetQMIX(
        "RNNPolicy",
        make_uav_vec_env(2, seed=0),
        seed=0,
        learning_starts=10**6,  # random actions only: both models see the same episodes
        shaping_coef=shaping_coef,
        shaping_potential=potential,
        **TINY,
        **kwargs,
    )
    model.learn(200)
    return model


def test_shaping_adds_exactly_gamma_phi_next_minus_phi():
    c, model = 0.7, _collected(0.7, gamma=0.9)
    batch = model.replay_buffer.sample(4)
    phi = batch.observations["own"][..., 0].sum(-1).unsqueeze(-1)  # (B, T+1, 1)
    expected = batch.rewards + c * (0.9 * (1 - batch.terminated) * phi[:, 1:] - phi[:, :-1])
    th.testing.assert_close(model._training_rewards(batch), expected)
    unshaped = _collected(0.0)
    assert model._training_rewards(batch) is not batch.rewards
    assert unshaped._training_rewards(batch) is batch.rewards  # c = 0 adds nothing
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
    np.testing.assert_allclose(model._training_rewards(batch).flatten().numpy(), [phi - phi, 0.0 - phi])


def test_shaping_needs_a_potential():
    model = GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0), shaping_coef=1.0, **TINY)
    model.shaping_potential = None
    model.env = None
    with pytest.raises(ValueError, match="shaping_coef > 0 needs a potential"):
        model._potential()
    with pytest.raises(ValueError, match="shaping_coef must be >= 0, got -1"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(2), shaping_coef=-1)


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
    batch = buffer.sample(1, beta=0.5)
    assert batch.weights.shape == (1, 1, 1) and float(batch.weights) == pytest.approx(1.0)  # normalised by the batch max
    np.random.seed(1)
    batch = buffer.sample(4, beta=1.0)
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
    model = GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0), seed=0, prioritized_replay=True, **TINY)
    model.learn(400)
    buffer = model.replay_buffer
    assert isinstance(buffer, PrioritizedEpisodeReplayBuffer) and model._n_updates > 0
    stored = buffer.priorities[: buffer.n_episodes]
    assert len(np.unique(stored)) > 2  # the TD errors of sampled episodes replaced the initial priority
    batch = buffer.sample(4, beta=1.0)
    loss, _, priorities = model._loss(batch)
    unweighted, _, _ = model._loss(batch._replace(weights=None))
    assert priorities.shape == (4,) and np.all(priorities >= 0)
    assert loss.item() <= unweighted.item() + 1e-6  # weights are at most 1


def test_advantage_learning_lowers_the_targets_by_the_action_gap():
    model = _collected(0.0)
    batch = model.replay_buffer.sample(4)
    obs, mask = batch.observations, batch.mask
    _, plain, _ = model._loss(batch)
    model.advantage_coef = 0.5
    _, lowered, _ = model._loss(batch)
    with th.no_grad():
        target_q = model.q_net_target.unroll(obs, batch.actions)[:, :-1]
        gap = model._action_gap(target_q, batch.actions, obs["state"][:, :-1], None)
        greedy = target_q.argmax(dim=-1)
        no_gap = model._action_gap(target_q, greedy, obs["state"][:, :-1], None)
    assert bool((gap >= -1e-6).all()) and float((gap * mask).sum()) > 0  # random actions are worse than the best
    th.testing.assert_close(no_gap, th.zeros_like(no_gap))  # the best actions have no gap
    expected = plain["target_mean"] - 0.5 * float((gap * mask).sum() / mask.sum())
    assert lowered["target_mean"] == pytest.approx(expected, rel=1e-5)


def test_advantage_learning_counts_only_available_actions():
    model = _collected(0.0)
    target_q = th.tensor([[[[1.0, 5.0, 2.0]] * 4]])  # (B=1, T=1, N=4, A=3); action 1 would be best
    available = th.tensor([[[[True, False, True]] * 4] * 2])  # (B, T+1, N, A): action 1 unavailable
    state = th.zeros(1, 1, model.observation_space["state"].shape[0])
    gap = model._action_gap(target_q, th.full((1, 1, 4), 2), state, available)  # action 2 is the best available
    th.testing.assert_close(gap, th.zeros_like(gap))
    with pytest.raises(ValueError, match=r"advantage_coef must be in \[0, 1\), got 1.0"):
        GAXNetQMIX("RNNPolicy", make_uav_vec_env(1), advantage_coef=1.0)
