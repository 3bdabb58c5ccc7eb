"""The episode replay buffer."""

import pickle

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch import nn

from sb3_gaxnet.common.buffers import EpisodeReplayBuffer
from sb3_gaxnet.common.value_cache import EpisodeValueCache

OBS_SPACE = spaces.Dict({"own": spaces.Box(-1, 1, (2, 3)), "state": spaces.Box(-1, 1, (4,))})
ACT_SPACE = spaces.MultiDiscrete([5, 5])


def _obs(n_envs, value):
    return {"own": np.full((n_envs, 2, 3), value, np.float32), "state": np.full((n_envs, 4), value, np.float32)}


def _fill(buffer, n_envs, lengths, first_value=0.0):
    """Step n_envs environments; environment i ends after lengths[i] steps. Observation values encode the step."""
    for t in range(max(lengths)):
        dones = np.array([t + 1 == length for length in lengths])
        active = np.array([t < length for length in lengths])
        assert active.all(), "this helper steps every env the same number of times"
        buffer.add(
            _obs(n_envs, first_value + t),
            _obs(n_envs, first_value + t + 1),
            np.full((n_envs, 2), t % 5),
            np.full(n_envs, t, np.float32),
            np.zeros(n_envs),
            dones,
        )


def test_whole_episodes_with_final_observation():
    buffer = EpisodeReplayBuffer(10, OBS_SPACE, ACT_SPACE, max_episode_steps=4, n_envs=2)
    _fill(buffer, 2, [4, 4])
    assert buffer.n_episodes == 2
    batch = buffer.sample(2)
    assert batch.observations["own"].shape == (2, 5, 2, 3)
    assert batch.actions.shape == (2, 4, 2) and batch.rewards.shape == (2, 4, 1)
    # rows 0..3 are the observations before each step, row 4 the final observation
    np.testing.assert_array_equal(batch.observations["state"][0, :, 0].numpy(), [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(batch.rewards[0, :, 0].numpy(), [0, 1, 2, 3])
    assert batch.mask.sum() == 8


def test_short_episodes_are_padded_and_masked():
    buffer = EpisodeReplayBuffer(10, OBS_SPACE, ACT_SPACE, max_episode_steps=5, n_envs=1)
    _fill(buffer, 1, [2], first_value=1.0)
    _fill(buffer, 1, [2], first_value=1.0)
    batch = buffer.sample(2)
    # trimmed to the longest sampled episode (2 steps, 3 observation rows)
    assert batch.observations["state"].shape == (2, 3, 4)
    np.testing.assert_array_equal(batch.observations["state"][0, :, 0].numpy(), [1, 2, 3])
    buffer = EpisodeReplayBuffer(10, OBS_SPACE, ACT_SPACE, max_episode_steps=5, n_envs=1)
    _fill(buffer, 1, [2], first_value=1.0)
    _fill(buffer, 1, [4], first_value=1.0)
    lengths = sorted(buffer.lengths[:2].tolist())
    assert lengths == [2, 4]
    short = int(np.argmin(buffer.lengths[:2]))
    assert np.all(buffer.observations["state"][short, 3:] == 0)  # padding rows zeroed
    np.testing.assert_array_equal(buffer.observations["state"][short, :3, 0], [1, 2, 3])
    batch = buffer.sample(2)
    assert batch.mask.sum() == 6


def test_wraps_around_when_full():
    buffer = EpisodeReplayBuffer(3, OBS_SPACE, ACT_SPACE, max_episode_steps=2, n_envs=2)
    for k in range(4):  # 8 episodes into 3 slots
        _fill(buffer, 2, [2, 2], first_value=10.0 * k)
    assert buffer.full and buffer.n_episodes == 3
    firsts = sorted(buffer.observations["state"][:, 0, 0].tolist())
    assert firsts == [20.0, 30.0, 30.0]  # only the newest episodes remain


def test_sampling_and_length_errors():
    buffer = EpisodeReplayBuffer(5, OBS_SPACE, ACT_SPACE, max_episode_steps=2, n_envs=1)
    with pytest.raises(ValueError, match="cannot sample 1 episodes from a buffer holding 0"):
        buffer.sample(1)
    with pytest.raises(ValueError, match="ran past max_episode_steps=2"):
        for t in range(3):
            buffer.add(_obs(1, t), _obs(1, t + 1), np.zeros((1, 2)), np.zeros(1), np.zeros(1), np.zeros(1, bool))
    with pytest.raises(ValueError, match="buffer_size must be >= 1"):
        EpisodeReplayBuffer(0, OBS_SPACE, ACT_SPACE, max_episode_steps=2)
    with pytest.raises(ValueError, match="at least n_envs=4"):
        EpisodeReplayBuffer(2, OBS_SPACE, ACT_SPACE, max_episode_steps=2, n_envs=4)


def test_discard_in_progress():
    buffer = EpisodeReplayBuffer(5, OBS_SPACE, ACT_SPACE, max_episode_steps=3, n_envs=1)
    buffer.add(_obs(1, 0), _obs(1, 1), np.zeros((1, 2)), np.zeros(1), np.zeros(1), np.zeros(1, bool))
    buffer.discard_in_progress()
    _fill(buffer, 1, [3], first_value=5.0)
    np.testing.assert_array_equal(buffer.observations["state"][0, :, 0], [5, 6, 7, 8])


JOINT_SPACE = spaces.Dict(
    {
        "own": spaces.Box(-9, 9, (3, 2)),
        "others": spaces.Box(-9, 9, (3, 2, 2)),
        "observable": spaces.Box(0, 1, (3, 2)),
        "state": spaces.Box(-9, 9, (6,)),
    }
)


def _joint_obs(rng, n_envs=2):
    """Observations where others and state are copies of own, as PettingZooJointEnv(share_observations=True) makes them."""
    own = rng.normal(size=(n_envs, 3, 2)).astype(np.float32)
    others = own[:, [[1, 2], [0, 2], [0, 1]]]
    return {"own": own, "others": others, "observable": np.ones((n_envs, 3, 2), np.float32), "state": own.reshape(n_envs, 6)}


@pytest.mark.parametrize("own_views", [("others",), ("state",), ("others", "state")])
def test_own_views_are_rebuilt_not_stored(own_views):
    rng = np.random.default_rng(0)
    steps = [_joint_obs(rng) for _ in range(4)]
    plain = EpisodeReplayBuffer(4, JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]), max_episode_steps=3, n_envs=2)
    viewed = EpisodeReplayBuffer(
        4, JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]), max_episode_steps=3, n_envs=2, own_views=own_views
    )
    for buffer in (plain, viewed):
        for t in range(3):
            dones = np.full(2, t == 2)
            buffer.add(steps[t], steps[t + 1], np.zeros((2, 3)), np.ones(2), np.zeros(2), dones)
    assert not set(own_views) & set(viewed.observations)  # stored once, as own
    np.random.seed(1)
    expected = plain.sample(2)
    np.random.seed(1)
    batch = viewed.sample(2)
    assert list(batch.observations) == list(expected.observations)
    for key, value in expected.observations.items():
        np.testing.assert_array_equal(batch.observations[key].numpy(), value.numpy(), err_msg=key)
    assert viewed.mismatch(JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]), own_views) is None
    assert "views" in viewed.mismatch(JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]))


def test_own_views_are_checked():
    obs = _joint_obs(np.random.default_rng(0))
    obs["others"] = obs["others"] + 1.0  # not a copy of own
    buffer = EpisodeReplayBuffer(4, JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]), 3, n_envs=2, own_views=("others",))
    with pytest.raises(ValueError, match="declares 'others' a view of 'own'"):
        buffer.add(obs, obs, np.zeros((2, 3)), np.ones(2), np.zeros(2), np.zeros(2, bool))
    with pytest.raises(ValueError, match=r"own_views must be among \('others', 'state'\), got \['observable'\]"):
        EpisodeReplayBuffer(4, JOINT_SPACE, spaces.MultiDiscrete([2, 2, 2]), 3, own_views=("observable",))


class _CountingNetwork(nn.Module):
    """A stand-in for the target network: Q = weight * (sum of own features), counting the episodes it unrolls."""

    def __init__(self) -> None:
        super().__init__()
        self.weight = nn.Parameter(th.ones(5))
        self.unrolled = 0

    def unroll(self, observations, actions):
        self.unrolled += len(actions)
        return observations["own"].sum(-1, keepdim=True) * self.weight  # (B, T + 1, N, 5)


def test_value_cache_runs_the_network_only_on_episodes_it_has_not_seen_since_a_change():
    buffer = EpisodeReplayBuffer(6, OBS_SPACE, ACT_SPACE, max_episode_steps=3, n_envs=2)
    for k in range(2):
        _fill(buffer, 2, [3, 3], first_value=10.0 * k)
    network, cache = _CountingNetwork(), EpisodeValueCache()

    def check(index):
        batch = buffer.batch_at(np.asarray(index))
        th.testing.assert_close(cache.unroll(network, buffer, batch), network.unroll(batch.observations, batch.actions))
        network.unrolled -= len(index)  # the reference unroll above

    check([0, 1, 2])
    assert network.unrolled == 3
    check([2, 1, 3])  # only slot 3 is new
    assert network.unrolled == 4
    with th.no_grad():
        network.weight.mul_(2.0)  # a target update: everything kept is stale
    check([0, 3])
    assert network.unrolled == 6
    _fill(buffer, 2, [3, 3], first_value=100.0)  # into slots 4 and 5, then the next into 0 and 1
    _fill(buffer, 2, [3, 3], first_value=200.0)
    check([0, 3, 1])  # slots 0 and 1 hold other episodes now; slot 3 is kept
    assert network.unrolled == 8
    cache = pickle.loads(pickle.dumps(cache))  # a copy keeps nothing (and holds no reference to the buffer)
    check([3])
    assert network.unrolled == 9


def test_value_cache_keeps_nothing_above_its_size_limit_or_for_batches_not_from_the_buffer():
    buffer = EpisodeReplayBuffer(4, OBS_SPACE, ACT_SPACE, max_episode_steps=3, n_envs=2)
    _fill(buffer, 2, [3, 3])
    network, cache = _CountingNetwork(), EpisodeValueCache()
    cache.max_bytes = 0
    batch = buffer.sample(2)
    expected = network.unroll(batch.observations, batch.actions)
    for _ in range(2):
        th.testing.assert_close(cache.unroll(network, buffer, batch), expected)
    assert network.unrolled == 2 + 2 * 2  # every call unrolls its whole batch
    cache = EpisodeValueCache()
    for _ in range(2):
        th.testing.assert_close(cache.unroll(network, buffer, batch._replace(indices=None)), expected)
    assert network.unrolled == 2 + 4 * 2
    for _ in range(2):  # kept from the second call on, until the limit is lowered
        cache.unroll(network, buffer, batch)
    assert network.unrolled == 2 + 5 * 2
    cache.max_bytes = 0
    th.testing.assert_close(cache.unroll(network, buffer, batch), expected)
    assert network.unrolled == 2 + 6 * 2
