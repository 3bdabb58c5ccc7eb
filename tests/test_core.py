"""The batched simulator core: kinematics, reward, seeding, configuration and input checks."""

import numpy as np
import pytest

from uav_urllc import ACTION_VECTORS, UAVURLLCConfig, UAVURLLCCore
from uav_urllc.core import agent_rewards, initial_positions, team_reward


def test_actions_are_unit_compass_moves():
    np.testing.assert_allclose(np.linalg.norm(ACTION_VECTORS, axis=1), 1.0)
    assert len({tuple(v) for v in np.round(ACTION_VECTORS, 9)}) == 8
    np.testing.assert_allclose(ACTION_VECTORS[[0, 2, 4]], [[1, 0], [0, 1], [2**-0.5, 2**-0.5]])


def test_move_lengths_and_wall_clipping():
    core = UAVURLLCCore(UAVURLLCConfig(target_motion="static"))
    core.seed(0)
    core.reset()  # corners: (0,0), (L,0), (0,L), (L,L)
    start = core.positions.copy()
    core.step([[0, 2, 3, 1]])  # E, N, S, W: all along a wall, away from the corner
    np.testing.assert_allclose(core.positions[0] - start[0], [[125, 0], [0, 125], [0, -125], [-125, 0]])
    core.reset()
    core.step([[7, 6, 5, 4]])  # SW, SE, NW, NE: every UAV flies into its own corner and stays there
    np.testing.assert_allclose(core.positions, start)
    core.reset()
    core.step([[1, 0, 1, 0]])  # W from x = 0 and E from x = L are clipped
    np.testing.assert_allclose(core.positions, start)
    core.reset()
    core.step([[3, 3, 2, 2]])  # S from y = 0 and N from y = L are clipped
    np.testing.assert_allclose(core.positions, start)


def test_reward_example_of_the_spec():
    cfg = UAVURLLCConfig()
    d_target = np.array([[100.0, 200.0, 900.0, 2000.0]])
    d_prev = np.array([[150.0, 250.0, 950.0, 2100.0]])
    d_pairs = np.full((1, 4, 4), 3000.0)
    d_pairs[0, 0, 1] = d_pairs[0, 1, 0] = 300.0
    np.fill_diagonal(d_pairs[0], 0.0)
    # 3 UAVs in range (1 each), one approaching (0.05), one colliding pair (2 x -0.5)
    assert team_reward(cfg, d_target, d_prev, d_pairs)[0] == pytest.approx(2.05)
    # per UAV: the colliding pair shares its penalty; the approaching UAV alone earns 0.05
    np.testing.assert_allclose(agent_rewards(cfg, d_target, d_prev, d_pairs), [[0.5, 0.5, 1.0, 0.05]])
    # Moving away outside range gives -0.01; a non-colliding team has no penalty.
    d_pairs[0, 0, 1] = d_pairs[0, 1, 0] = 3000.0
    assert team_reward(cfg, d_target, d_prev + [[0, 0, 0, -200]], d_pairs)[0] == pytest.approx(3 - 0.01)


def test_the_uavs_parts_of_the_reward_sum_to_the_team_reward():
    cfg = UAVURLLCConfig()
    core = UAVURLLCCore(cfg, num_envs=16)
    core.seed(3)
    core.reset()
    rng = np.random.default_rng(0)
    for _ in range(cfg.episode_length):
        reward, _, metrics = core.step(rng.integers(0, 8, (16, cfg.n_uavs)))
        assert metrics["agent_rewards"].shape == (16, cfg.n_uavs)
        np.testing.assert_allclose(metrics["agent_rewards"].sum(-1), reward, rtol=1e-6)


def test_corner_uav_flying_straight_enters_range_at_step_14():
    core = UAVURLLCCore(UAVURLLCConfig(target_motion="static"))
    core.seed(0)
    core.reset()
    straight_at_centre = [[4, 5, 6, 7]]  # NE, NW, SE, SW from the four corners
    first = None
    for step in range(1, 21):
        _, _, metrics = core.step(straight_at_centre)
        if first is None and metrics["n_in_range"][0] > 0:
            first = step
            assert metrics["n_in_range"][0] == 4
    assert first == 14


def test_static_target_best_return_is_30_6():
    """4 (13 x 0.05 + 7 x 1): the best team return of the spec with a static target."""
    core = UAVURLLCCore(UAVURLLCConfig(target_motion="static"))
    core.seed(0)
    core.reset()
    total = 0.0
    for _ in range(20):
        d = np.linalg.norm(core.target[:, None] - core.positions, axis=-1)[0]
        # straight in while out of range, then circle the centre with alternating moves
        actions = [[4, 5, 6, 7]] if d[0] > 700 else [[[0, 1, 0, 1], [1, 0, 1, 0]][int(core.t[0]) % 2]]
        reward, _, _ = core.step(actions)
        total += reward[0]
    assert total == pytest.approx(30.6)


def test_target_orbit():
    cfg = UAVURLLCConfig()
    core = UAVURLLCCore(cfg, num_envs=64)
    core.seed(3)
    core.reset()
    centre = np.full(2, cfg.grid_size / 2)
    for _ in range(20):
        before = core.target.copy()
        core.step(np.zeros((64, 4), dtype=int))
        np.testing.assert_allclose(np.linalg.norm(core.target - centre, axis=-1), 500.0)
        chord = 2 * 500 * np.sin(cfg.target_step / 500 / 2)
        np.testing.assert_allclose(np.linalg.norm(core.target - before, axis=-1), chord)
    # random phase and both directions occur
    assert np.ptp(core._phase) > 3 and set(core._direction) == {-1.0, 1.0}


def test_random_waypoint_target_stays_in_disc():
    cfg = UAVURLLCConfig(target_motion="random_waypoint", episode_length=200)
    core = UAVURLLCCore(cfg, num_envs=16)
    core.seed(0)
    core.reset()
    for _ in range(200):
        before = core.target.copy()
        core.step(np.zeros((16, 4), dtype=int))
        assert np.all(np.linalg.norm(core.target - before, axis=-1) <= cfg.target_step + 1e-9)
        assert np.all(np.linalg.norm(core.target - cfg.grid_size / 2, axis=-1) <= cfg.target_orbit_radius + 1e-9)


def test_timeline_and_observation_contents():
    cfg = UAVURLLCConfig(time_feature=False)  # the paper's layout (tests/test_time_feature.py: the time feature)
    core = UAVURLLCCore(cfg)
    core.seed(5)
    core.reset()
    obs = core.joint_observation()
    own = obs["own"][0] * cfg.grid_size
    # at reset, values "at t - 1" are copies of t = 0
    np.testing.assert_allclose(own[:, :5], own[:, 5:], atol=1e-3)
    np.testing.assert_allclose(own[:, :2], initial_positions(cfg), atol=1e-3)
    core.step([[4, 5, 6, 7]])
    obs = core.joint_observation()
    own = obs["own"][0] * cfg.grid_size
    np.testing.assert_allclose(own[:, 0:2], core.positions[0], atol=1e-3)
    np.testing.assert_allclose(own[:, 2:4], core.target[0] - core.positions[0], atol=1e-3)
    np.testing.assert_allclose(own[:, 5:7], core.prev_positions[0], atol=1e-3)
    np.testing.assert_allclose(own[:, 7:9], core.prev_target[0] - core.prev_positions[0], atol=1e-3)
    np.testing.assert_allclose(own[:, 4], np.linalg.norm(own[:, 2:4], axis=-1), atol=1e-3)
    # Corners are 3500 m apart along the edges, > R_obs = 1875: nobody observes anybody yet.
    assert obs["observable"].sum() == 0 and np.all(obs["others"] == 0)
    # state = [o_t (N x 22), l^c_t, o_{t-1}, l^c_{t-1}]
    flat = core.flat_observation()[0]
    state = obs["state"][0]
    assert state.shape == (180,)
    np.testing.assert_allclose(state[:88], flat.ravel())
    np.testing.assert_allclose(state[88:90], core.target[0] / cfg.grid_size, rtol=1e-6)
    np.testing.assert_allclose(state[178:180], core.prev_target[0] / cfg.grid_size, rtol=1e-6)


def test_pair_features_are_antisymmetric_and_masked():
    cfg = UAVURLLCConfig(init="random", normalize_obs=False)
    core = UAVURLLCCore(cfg, num_envs=32)
    core.seed(11)
    core.reset()
    obs = core.joint_observation()
    n = cfg.n_uavs
    for b in range(32):
        for i in range(n):
            for j, m in enumerate(core.others_index[i]):
                k = list(core.others_index[m]).index(i)
                e = obs["observable"][b, i, j]
                assert e == obs["observable"][b, m, k]  # e^{n,m} = e^{m,n}
                assert e == float(np.linalg.norm(core.positions[b, m] - core.positions[b, i]) <= 1875)
                if e:
                    np.testing.assert_allclose(obs["others"][b, i, j, :2], -obs["others"][b, m, k, :2], atol=1e-2)
                    np.testing.assert_allclose(obs["others"][b, i, j, 2], obs["others"][b, m, k, 2], atol=1e-2)
                else:
                    assert np.all(obs["others"][b, i, j] == 0)
    assert 0 < obs["observable"].mean() < 1


def test_seeded_core_is_reproducible_and_seeds_differ():
    def rollout(seed):
        core = UAVURLLCCore(UAVURLLCConfig(init="random"), num_envs=2)
        core.seed(seed)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(2):
            core.reset()
            for _ in range(20):
                reward, _, _ = core.step(rng.integers(0, 8, (2, 4)))
                out.append((core.joint_observation()["state"].copy(), reward.copy()))
        return out

    a, b, c = rollout(7), rollout(7), rollout(8)
    for (sa, ra), (sb, rb) in zip(a, b):
        np.testing.assert_array_equal(sa, sb)
        np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(a[0][0], c[0][0])


def test_partial_reset_touches_only_masked_envs():
    core = UAVURLLCCore(num_envs=3)
    core.seed(0)
    core.reset()
    core.step(np.full((3, 4), 4))
    before = core.positions.copy()
    core.reset(np.array([False, True, False]))
    np.testing.assert_array_equal(core.positions[[0, 2]], before[[0, 2]])
    assert list(core.t) == [1, 0, 1]


@pytest.mark.parametrize("n_uavs", range(1, 17))
@pytest.mark.parametrize("init", ["random", "perimeter"])
def test_any_number_of_uavs(n_uavs, init):
    cfg = UAVURLLCConfig(n_uavs=n_uavs, init=init, time_feature=False)  # the paper's layout
    core = UAVURLLCCore(cfg, num_envs=4)
    core.seed(n_uavs)
    core.reset()
    if init == "random" and n_uavs > 1:
        gaps = np.linalg.norm(core.positions[:, :, None] - core.positions[:, None], axis=-1) + 1e9 * np.eye(n_uavs)
        assert gaps.min() >= cfg.collision_distance
    rng = np.random.default_rng(0)
    for _ in range(20):
        core.step(rng.integers(0, 8, (4, n_uavs)))
    obs = core.joint_observation()
    assert obs["own"].shape == (4, n_uavs, 10)
    assert obs["others"].shape == (4, n_uavs, n_uavs - 1, 3)
    assert obs["state"].shape == (4, 2 * (n_uavs * cfg.flat_obs_dim + 2))


def test_no_nan_and_never_off_grid_under_adversarial_actions():
    rng = np.random.default_rng(1)
    for motion in ("circle", "static", "random_waypoint"):
        for init in ("corners", "random"):
            core = UAVURLLCCore(UAVURLLCConfig(init=init, target_motion=motion, episode_length=60), num_envs=32)
            core.seed(2)
            core.reset()
            constant = rng.integers(0, 8, (32, 1)).repeat(4, axis=1)  # half the batch hugs a wall
            for _ in range(60):
                actions = np.where(np.arange(32)[:, None] < 16, constant, rng.integers(0, 8, (32, 4)))
                reward, _, metrics = core.step(actions)
                assert np.all((core.positions >= 0) & (core.positions <= core.config.grid_size))
                assert np.all(np.isfinite(reward))
                for key, value in metrics.items():
                    assert not np.any(np.isnan(value)), key
                for key, value in core.joint_observation().items():
                    assert np.all(np.isfinite(value)), key


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_uavs": 0}, "n_uavs must be an integer >= 1, got 0"),
        ({"n_uavs": 2.5}, "n_uavs must be an integer >= 1, got 2.5"),
        ({"uav_speed": -1.0}, "uav_speed must be a finite number > 0, got -1.0"),
        ({"target_speed": 0}, "target_speed must be a finite number > 0, got 0"),
        ({"grid_size": 0.0}, "grid_size must be a finite number > 0, got 0.0"),
        ({"slot_duration": float("nan")}, "slot_duration must be a finite number > 0, got nan"),
        ({"episode_length": 0}, "episode_length must be an integer >= 1, got 0"),
        ({"target_error_rate": 1.5}, r"target_error_rate must be in \(0, 1\), got 1.5"),
        ({"target_error_rate": 0.0}, r"target_error_rate must be in \(0, 1\), got 0.0"),
        ({"init": "spiral"}, "init must be one of"),
        ({"target_motion": "teleport"}, "target_motion must be one of"),
        ({"n_uavs": 6}, "init='corners' places at most 4 UAVs, got n_uavs=6"),
        ({"n_uavs": 60, "init": "random"}, "init='random' cannot place n_uavs=60"),
        ({"target_orbit_radius": 5000.0}, "target_orbit_radius must be at most grid_size / 2"),
        ({"collision_distance": -1.0}, "collision_distance must be a finite number >= 0, got -1.0"),
        ({"normalize_obs": 1}, "normalize_obs must be a bool, got 1"),
    ],
)
def test_bad_configs_name_field_value_and_expectation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        UAVURLLCConfig(**kwargs)


def test_urllc_range_is_computed_once_per_config(monkeypatch):
    from uav_urllc import channel

    calls = []
    original = channel.urllc_range
    monkeypatch.setattr(channel, "urllc_range", lambda **kw: calls.append(kw) or original(**kw))
    cfg = UAVURLLCConfig(excess_loss_db=29.0)
    core = UAVURLLCCore(cfg, num_envs=2)
    core.seed(0)
    core.reset()
    for _ in range(20):
        core.step(np.zeros((2, 4), dtype=int))
    assert len(calls) == 1 and cfg.urllc_range > 938


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.full((1, 4), 8), r"integers in 0\.\.7, got \[8, 8, 8, 8\]"),
        (np.array([[0, 1, -1, 2]]), r"integers in 0\.\.7, got \[-1\]"),
        (np.zeros((1, 3), dtype=int), r"shape \(1, 4\) \(environments, UAVs\), got \(1, 3\)"),
        (np.zeros(4, dtype=int), r"shape \(1, 4\)"),
        (np.zeros((1, 4)), "integers in 0..7, got dtype float64"),
    ],
)
def test_bad_actions_raise(actions, message):
    core = UAVURLLCCore()
    core.seed(0)
    core.reset()
    with pytest.raises(ValueError, match=message):
        core.step(actions)


def test_step_after_episode_end_raises():
    core = UAVURLLCCore(UAVURLLCConfig(episode_length=2))
    core.seed(0)
    core.reset()
    core.step(np.zeros((1, 4), dtype=int))
    _, truncated, _ = core.step(np.zeros((1, 4), dtype=int))
    assert truncated[0]
    with pytest.raises(RuntimeError, match="need reset"):
        core.step(np.zeros((1, 4), dtype=int))
