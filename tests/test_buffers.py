"""The episode replay buffer."""

import numpy as np
import pytest
from gymnasium import spaces

from sb3_gaxnet.common.buffers import EpisodeReplayBuffer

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
