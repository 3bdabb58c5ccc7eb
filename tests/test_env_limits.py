"""Limits of the UAV URLLC task: random-init capacity, the number of UAVs, numpy config values and seed ranges."""

import dataclasses
import json
import pickle
import time
import tracemalloc

import gymnasium as gym
import numpy as np
import pytest

import uav_urllc
from uav_urllc import UAVURLLCConfig, UAVURLLCCore, UAVURLLCVecEnv, uav_urllc_v0
from uav_urllc import config as config_module
from uav_urllc import core as core_module
from uav_urllc import spaces as task_spaces
from uav_urllc.core import BatchedRandom


def min_gap(positions: np.ndarray) -> float:
    n = positions.shape[-2]
    gaps = np.linalg.norm(positions[..., :, None, :] - positions[..., None, :, :], axis=-1)
    return float(np.where(np.eye(n, dtype=bool), np.inf, gaps).min())


def on_grid(positions: np.ndarray, side: float) -> bool:
    return bool(np.all((positions >= 0) & (positions <= side)))


# ---------------------------------------------------------------------- 1. init="random" never fails
def test_random_init_capacity_is_documented_and_enforced():
    assert config_module.RANDOM_INIT_CAPACITY == 56
    assert config_module.random_init_capacity(3750.0, 563.0) == 56
    assert "56" in UAVURLLCConfig.__doc__
    UAVURLLCConfig(n_uavs=56, init="random")
    with pytest.raises(ValueError, match=r"init='random' cannot place n_uavs=57 .* \(at most 56\)"):
        UAVURLLCConfig(n_uavs=57, init="random")
    # no constraint without a collision distance or with one UAV
    UAVURLLCConfig(n_uavs=200, init="random", collision_distance=0.0)
    UAVURLLCConfig(n_uavs=1, init="random", collision_distance=10_000.0)


def test_reset_that_ran_out_of_draws_now_succeeds():
    # A single environment seeded 29 used to raise "could not place UAV 31 ..." at its first reset.
    core = UAVURLLCCore(UAVURLLCConfig(n_uavs=34, init="random"), num_envs=1)
    core.seed(29)
    core.reset()
    assert min_gap(core.positions) >= 563.0 and on_grid(core.positions, 3750.0)


def test_vec_env_auto_resets_never_fail():
    # The reported failure: a reset after 424 episodes of random actions.
    venv = uav_urllc.make_uav_vec_env(n_envs=8, seed=0, n_uavs=32, init="random")
    venv.reset()
    rng = np.random.default_rng(0)
    episodes = 0
    while episodes < 440:
        _, _, dones, _ = venv.step(rng.integers(0, 8, (8, 32)))
        episodes += int(dones.sum())
        if dones.any():  # the environments that ended start their next episode
            assert min_gap(venv.unwrapped.core.positions[dones]) >= 563.0


@pytest.mark.parametrize("n_uavs", [34, 40, 48, 56])
def test_random_init_up_to_capacity_is_valid_and_batch_consistent(n_uavs):
    cfg = UAVURLLCConfig(n_uavs=n_uavs, init="random", normalize_obs=False)
    batch = UAVURLLCCore(cfg, num_envs=4)
    batch.seed(7)
    singles = [UAVURLLCCore(cfg) for _ in range(4)]
    for i, single in enumerate(singles):
        single.seed(7 + i)
    for _ in range(3):
        batch.reset()
        assert min_gap(batch.positions) >= cfg.collision_distance and on_grid(batch.positions, cfg.grid_size)
        for i, single in enumerate(singles):  # environment i of the batch still replays seed 7 + i
            single.reset()
            np.testing.assert_array_equal(batch.positions[i], single.positions[0])


@pytest.mark.parametrize(("n_uavs", "max_rounds"), [(10, 1), (30, 2), (56, 1), (56, 50)])
def test_lattice_fallback_keeps_every_pair_apart(n_uavs, max_rounds):
    # Few draws force the fallback: free lattice points next to the placed UAVs, or the whole lattice.
    cfg = UAVURLLCConfig(n_uavs=n_uavs, init="random")
    core = UAVURLLCCore(cfg, num_envs=16)
    core.seed(3)
    positions = core._random_positions(np.arange(16), max_rounds=max_rounds)
    assert min_gap(positions) >= cfg.collision_distance and on_grid(positions, cfg.grid_size)
    again = UAVURLLCCore(cfg, num_envs=16)
    again.seed(3)
    np.testing.assert_array_equal(again._random_positions(np.arange(16), max_rounds=max_rounds), positions)


@pytest.mark.parametrize(
    ("grid_size", "collision_distance"),
    [(3750.0, 563.0), (1000.0, 500.0), (1000.0, 333.3), (100.0, 150.0), (100.0, 60.0), (5000.0, 400.0), (3750.0, 1.0)],
)
def test_placement_lattice_matches_capacity(grid_size, collision_distance):
    cfg = UAVURLLCConfig(grid_size=grid_size, collision_distance=collision_distance, target_orbit_radius=0.0)
    lattice = core_module.placement_lattice(cfg)
    capacity = config_module.random_init_capacity(grid_size, collision_distance)
    assert len(lattice) == capacity if capacity <= 4 * config_module.MAX_UAVS else len(lattice) >= 4 * config_module.MAX_UAVS
    assert on_grid(lattice, grid_size)
    if len(lattice) > 1:
        assert min_gap(lattice) >= collision_distance


def _old_random_positions(seed: int, cfg: UAVURLLCConfig) -> tuple[np.ndarray, int]:
    """The placement before the fallback: one candidate at a time from the environment's stream."""
    rng = BatchedRandom(1)
    rng.seed([seed])
    rng.uniform(np.array([0]), 2)  # the target's phase and direction, drawn first at every reset
    positions = np.zeros((cfg.n_uavs, 2))
    for k in range(cfg.n_uavs):
        while True:
            positions[k] = cfg.grid_size * rng.uniform(np.array([0]), 2)[0]
            if not (np.linalg.norm(positions[:k] - positions[k], axis=-1) < cfg.collision_distance).any():
                break
    return positions, int(rng.counters[0])


@pytest.mark.parametrize("n_uavs", [2, 8, 20, 30])
def test_random_placement_stream_is_unchanged(n_uavs):
    cfg = UAVURLLCConfig(n_uavs=n_uavs, init="random")
    core = UAVURLLCCore(cfg, num_envs=5)
    core.seed(1000 + n_uavs)
    core.reset()
    for i in range(5):
        expected, drawn = _old_random_positions(1000 + n_uavs + i, cfg)
        np.testing.assert_array_equal(core.positions[i], expected)
        assert int(core.rng.counters[i]) == drawn


# ---------------------------------------------------------------------- 2. the number of UAVs
def test_other_agents_equals_the_old_pair_index():
    for n in range(1, 11):
        index = task_spaces.other_agents(n)
        old = np.array([[m for m in range(n) if m != k] for k in range(n)], dtype=np.int64).reshape(n, n - 1)
        assert index.dtype == np.int64 and index.shape == (n, n - 1)
        np.testing.assert_array_equal(index, old)
    assert task_spaces.other_agents(np.int64(3)).tolist() == [[1, 2], [0, 2], [0, 1]]
    core = UAVURLLCCore(UAVURLLCConfig(n_uavs=7, init="perimeter"))
    np.testing.assert_array_equal(core.others_index, task_spaces.other_agents(7))


@pytest.mark.parametrize("n", [0, -1, True, 2.5, "4", 257, 10**6, 10**18])
def test_other_agents_rejects_bad_sizes_quickly(n):
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ValueError, match="n_agents must be"):
        task_spaces.other_agents(n)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert time.perf_counter() - start < 1.0 and peak < 1_000_000


def test_too_many_uavs_are_rejected_without_allocating():
    assert config_module.MAX_UAVS == 256
    with pytest.raises(ValueError, match="n_uavs must be at most MAX_UAVS = 256, got 257"):
        UAVURLLCConfig(n_uavs=257, init="perimeter")
    # Checked before building anything: the old code went on to an O(N^2) Python list and ran out of memory.
    with pytest.raises(ValueError, match=r"n_uavs must be at most MAX_UAVS = 256, got 1000000"):
        UAVURLLCConfig(n_uavs=10**6, init="perimeter")
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"n_uavs must be at most MAX_UAVS = 256, got 1000000"):
        gym.make("UAVURLLC-v0", n_uavs=10**6, init="perimeter")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert time.perf_counter() - start < 2.0 and peak < 10_000_000


def test_the_largest_number_of_uavs_runs():
    n = config_module.MAX_UAVS
    env = gym.make("UAVURLLC-v0", n_uavs=n, init="perimeter")
    obs, _ = env.reset(seed=0)
    assert obs["others"].shape == (n, n - 1, 3) and obs["state"].shape == (2 * (n * (10 + 4 * (n - 1)) + 2) + 1,)
    obs, reward, _, _, info = env.step(env.action_space.sample())
    assert np.isfinite(reward) and info["collisions"] > 0
    assert env.observation_space.contains(obs)


# ---------------------------------------------------------------------- the flat observation layout
@pytest.mark.parametrize("n_uavs", [1, 2, 4, 7])
def test_flatten_agent_observation_is_the_pettingzoo_layout(n_uavs):
    pz = uav_urllc_v0.parallel_env(n_uavs=n_uavs, init="random")
    joint = gym.make("UAVURLLC-v0", n_uavs=n_uavs, init="random")
    observations, _ = pz.reset(seed=4)
    obs, _ = joint.reset(seed=4)
    flat = task_spaces.flatten_agent_observation(obs["own"], obs["others"], obs["observable"])
    assert flat.dtype == np.float32 and flat.shape == (n_uavs, 11 + 4 * (n_uavs - 1))  # own: 10 and the time
    np.testing.assert_array_equal(flat, np.stack([observations[agent] for agent in pz.possible_agents]))
    parts = task_spaces.split_agent_observation(flat, own_dim=11)
    for part, key in zip(parts, ("own", "others", "observable")):
        np.testing.assert_array_equal(part, obs[key])
    # batched, too
    core = UAVURLLCCore(UAVURLLCConfig(n_uavs=n_uavs, init="perimeter"), num_envs=3)
    core.seed(0)
    core.reset()
    batch = core.joint_observation()
    flat = core.flat_observation()
    np.testing.assert_array_equal(
        task_spaces.flatten_agent_observation(batch["own"], batch["others"], batch["observable"]), flat
    )


def test_flat_layout_functions_reject_mismatched_shapes():
    with pytest.raises(ValueError, match="observation parts do not match"):
        task_spaces.flatten_agent_observation(np.zeros((4, 10)), np.zeros((4, 2, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="observation parts do not match"):
        task_spaces.flatten_agent_observation(np.zeros((4, 10)), np.zeros((4, 3, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"flat observations must have shape"):
        task_spaces.split_agent_observation(np.zeros((4, 21)), own_dim=10)


# ---------------------------------------------------------------------- 3. numpy numbers in the config
def test_numpy_scalars_are_accepted_as_plain_numbers():
    cfg = UAVURLLCConfig(
        n_uavs=np.int64(4),
        episode_length=np.int32(20),
        grid_size=np.float64(3750.0),
        collision_distance=np.float32(563.0),
        excess_loss_db=np.int16(30),
        normalize_obs=np.True_,
        init=np.str_("corners"),
    )
    assert cfg == UAVURLLCConfig() and hash(cfg) == hash(UAVURLLCConfig())
    for field in dataclasses.fields(cfg):
        assert type(getattr(cfg, field.name)) in (int, float, bool, str), field.name
    assert type(cfg.n_uavs) is int and type(cfg.grid_size) is float and type(cfg.collision_distance) is float
    json.dumps(dataclasses.asdict(cfg))
    assert pickle.loads(pickle.dumps(cfg)) == cfg
    assert UAVURLLCConfig().replace(n_uavs=np.uint8(6), init="perimeter").n_uavs == 6
    env = gym.make("UAVURLLC-v0", n_uavs=np.int64(6), init="perimeter", uav_speed=np.float32(12.5))
    assert env.unwrapped.config == UAVURLLCConfig(n_uavs=6, init="perimeter")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_uavs": True}, "n_uavs must be an integer >= 1, got True"),
        ({"n_uavs": np.True_}, r"n_uavs must be an integer >= 1, got np.True_"),
        ({"n_uavs": np.float64(4.0)}, r"n_uavs must be an integer >= 1, got 4.0"),
        ({"n_uavs": np.int64(0)}, "n_uavs must be an integer >= 1, got 0"),
        ({"episode_length": np.bool_(False)}, "episode_length must be an integer >= 1"),
        ({"grid_size": np.True_}, "grid_size must be a finite number > 0"),
        ({"grid_size": False}, "grid_size must be a finite number > 0, got False"),
        ({"grid_size": np.float32("nan")}, "grid_size must be a finite number > 0, got nan"),
        ({"grid_size": 10**400}, "grid_size must be a finite number > 0"),
        ({"uav_speed": np.float64(-1.0)}, r"uav_speed must be a finite number > 0, got -1.0"),
        ({"normalize_obs": np.int64(1)}, "normalize_obs must be a bool"),
    ],
)
def test_bools_and_bad_numpy_values_are_still_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        UAVURLLCConfig(**kwargs)


# ---------------------------------------------------------------------- 4. seed ranges
BAD_SEEDS = [2**64, 2**64 + 5, -1, -(2**63), True, np.True_, 1.5, "3"]


@pytest.mark.parametrize("env_id", ["UAVURLLC-v0", "UAVURLLCSingle-v0"])
@pytest.mark.parametrize("seed", BAD_SEEDS)
def test_gym_envs_reject_seeds_out_of_range(env_id, seed):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\*\*64\)"):
        gym.make(env_id).reset(seed=seed)


@pytest.mark.parametrize("env_id", ["UAVURLLC-v0", "UAVURLLCSingle-v0"])
def test_gym_envs_accept_the_whole_seed_range(env_id):
    env = gym.make(env_id, init="random")

    def first(seed):
        obs, _ = env.reset(seed=seed)
        return obs["state"] if isinstance(obs, dict) else obs

    assert not np.array_equal(first(2**64 - 1), first(0))  # 2**64 used to equal 0
    np.testing.assert_array_equal(first(np.uint64(2**64 - 1)), first(2**64 - 1))
    np.testing.assert_array_equal(first(np.int64(12)), first(12))


@pytest.mark.parametrize("seed", BAD_SEEDS)
def test_pettingzoo_rejects_seeds_out_of_range(seed):
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\*\*64\)"):
        uav_urllc_v0.parallel_env().reset(seed=seed)
    pz = uav_urllc_v0.parallel_env()
    pz.reset(seed=2**64 - 1)
    assert pz.agents


def test_core_seeds_cover_the_whole_batch():
    core = UAVURLLCCore(num_envs=3)
    core.seed(2**64 - 3)  # the last environment gets 2**64 - 1
    core.seed([0, 2**64 - 1, None])
    core.seed(np.int64(5))
    for seeds in (2**64 - 2, -1, True, 2**64):
        with pytest.raises(ValueError, match=r"seed \+ 2 < 2\*\*64|seed must be an integer in"):
            core.seed(seeds)
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\*\*64\) or None, got 18446744073709551616"):
        core.seed([0, 2**64, 1])
    with pytest.raises(ValueError, match=r"got 2\.0"):
        core.seed([0, 2.0, 1])


@pytest.mark.parametrize("seed", [2**64 - 3, -1, True, 2**64, 1.5])
def test_sb3_vec_env_rejects_seeds_when_seeded(seed):
    venv = UAVURLLCVecEnv(4)
    with pytest.raises(ValueError, match=r"seed \+ 3 < 2\*\*64|seed must be an integer"):
        venv.seed(seed)  # raised at once, not at the next reset()
    with pytest.raises(ValueError, match=r"seed \+ 3 < 2\*\*64|seed must be an integer"):
        uav_urllc.make_uav_vec_env(n_envs=4, seed=seed)


def test_sb3_vec_env_accepts_the_largest_seeds():
    venv = UAVURLLCVecEnv(4, init="random")
    assert venv.seed(2**64 - 4) == [2**64 - 4, 2**64 - 3, 2**64 - 2, 2**64 - 1]
    obs = venv.reset()
    single, _ = gym.make("UAVURLLC-v0", init="random").reset(seed=2**64 - 1)
    np.testing.assert_array_equal(obs["state"][3], single["state"])
    assert len(venv.seed(None)) == 4


@pytest.mark.parametrize("seed", [2**64 - 3, -1, True, 2**64, [0, 1, 2, 2**64], [0, 1, -2, 3]])
def test_gymnasium_vector_env_rejects_seeds_out_of_range(seed):
    venv = gym.make_vec("UAVURLLC-v0", num_envs=4, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"seed \+ 3 < 2\*\*64|seed must be an integer"):
        venv.reset(seed=seed)
    venv.reset(seed=2**64 - 4)
    venv.reset(seed=[0, 1, 2**64 - 1, None])
