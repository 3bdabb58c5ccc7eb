"""The learners with one UAV (N = 1): the ``others`` and ``observable`` entries have a zero-sized axis."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_gaxnet import QMIX, GAXNetQMIX
from uav_urllc import make_uav_vec_env

TINY = {"batch_size": 4, "buffer_size": 50}


@pytest.mark.parametrize("mixer", ["qmix", "vdn", None])
@pytest.mark.parametrize("face", ["gymnasium", "batched"])
def test_qmix_trains_predicts_saves_and_loads_with_one_uav(tmp_path, mixer, face, quiet_sb3_shape_warnings):
    if face == "gymnasium":
        env = DummyVecEnv([lambda: gym.make("UAVURLLC-v0", n_uavs=1)] * 2)
    else:
        env = make_uav_vec_env(2, seed=0, n_uavs=1)
    model = QMIX(env, mixer=mixer, seed=0, **TINY)
    model.learn(200)
    assert model.n_updates > 0
    single = gym.make("UAVURLLC-v0", n_uavs=1)
    obs, _ = single.reset(seed=3)
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (1,) and single.action_space.contains(actions)
    batched, _ = model.predict({key: np.stack([value] * 3) for key, value in obs.items()}, deterministic=True)
    assert batched.shape == (3, 1) and np.all(batched == actions)
    model.save(tmp_path / "one")
    loaded = QMIX.load(tmp_path / "one", env=make_uav_vec_env(1, n_uavs=1))
    assert np.array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    loaded.learn(40)


def test_attention_policies_keep_their_clear_error():
    for policy in ("GAXNetPolicy", "AttentionPolicy"):
        with pytest.raises(ValueError, match="attention policies need at least 2 agents, got 1; use RNNPolicy"):
            GAXNetQMIX(policy, make_uav_vec_env(1, n_uavs=1))
