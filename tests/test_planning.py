"""The ceiling of the UAV task: the exact upper bound of the team return and the clairvoyant policy."""

import numpy as np
import pytest

from uav_urllc import (
    ClairvoyantPolicy,
    GreedyChasePolicy,
    UAVURLLCConfig,
    UAVURLLCCore,
    UAVURLLCEnv,
    plan_episodes,
    upper_bound,
    upper_bounds,
)
from uav_urllc.planning import episode_trajectories, reachable_lattice

#: A small grid, where the UAVs reach the user's range within a few slots and meet there.
SMALL = UAVURLLCConfig(grid_size=2500.0, episode_length=12)


def _play(policy, config, seeds):
    """Team returns ``(E,)`` of ``policy`` on the episodes seeded ``seeds``, played by the simulator as
    ``sb3_gaxnet.evaluation.evaluate`` plays them (``state`` and ``episode_start`` passed to ``predict``)."""
    core = UAVURLLCCore(config, len(seeds))
    core.seed(list(seeds))
    core.reset()
    returns, state, start = np.zeros(len(seeds)), None, np.ones(len(seeds), dtype=bool)
    for _ in range(config.episode_length):
        actions, state = policy.predict(core.joint_observation(), state=state, episode_start=start)
        start = np.zeros(len(seeds), dtype=bool)
        returns += core.step(actions)[0]
    return returns


def _every_sequence(config, seed):
    """All 8^(N T) joint move sequences of the episode seeded ``seed``, played by the simulator: their team
    returns, the UAVs' rewards in every slot and the positions ``(T + 1, 8^(N T), N, 2)`` they pass."""
    n, length = config.n_uavs, config.episode_length
    sequences = np.indices((8,) * (n * length)).reshape(n * length, -1).T.reshape(-1, length, n)
    core = UAVURLLCCore(config, len(sequences))
    core.seed([seed] * len(sequences))
    core.reset()
    returns, rewards, positions = np.zeros(len(sequences)), [], [core.positions.copy()]
    for t in range(length):
        reward, _, metrics = core.step(sequences[:, t])
        returns += reward
        rewards.append(metrics["agent_rewards"])
        positions.append(core.positions.copy())
    return returns, np.concatenate(rewards), np.stack(positions)


@pytest.mark.parametrize("init", ["corners", "random"])
def test_bound_of_a_lone_uav_is_its_best_return_over_every_move_sequence(init):
    config = UAVURLLCConfig(n_uavs=1, grid_size=1500.0, episode_length=4, init=init)
    rewards = []
    for seed in range(3):
        returns, slot_rewards, positions = _every_sequence(config, seed)
        assert upper_bound(config, seed) == pytest.approx(returns.max(), abs=1e-9)
        rewards.append(slot_rewards)
        # the lattice holds exactly the positions the simulator reaches, walls included
        lattice = reachable_lattice(config, positions[0, 0, 0])
        for points, reached in zip(lattice.points, positions[:, :, 0]):
            np.testing.assert_array_equal(np.unique(np.round(points, 6), axis=0), np.unique(np.round(reached, 6), axis=0))
            assert len(np.unique(np.round(points, 6), axis=0)) == len(points)  # each point once
    # the sequences meet every case of the reward: in range, approaching, neither
    assert set(np.round(np.concatenate(rewards).ravel(), 9)) == {1.0, 0.05, -0.01}


def test_bound_of_two_uavs_is_their_best_team_return_over_every_joint_sequence():
    config = UAVURLLCConfig(n_uavs=2, grid_size=1500.0, episode_length=2)  # 1500 m apart: they cannot collide
    returns = _every_sequence(config, 0)[0]
    assert upper_bound(config, 0) == pytest.approx(returns.max(), abs=1e-9)
    # Closer than d_i whatever they do: the best team return pays one collision per slot below the bound.
    crowded = config.replace(collision_distance=2500.0)
    returns = _every_sequence(crowded, 0)[0]
    assert upper_bound(crowded, 0) + 2 * crowded.collision_penalty * crowded.episode_length == pytest.approx(returns.max())


def test_bound_with_a_static_user_is_the_known_best_return():
    # a corner UAV needs 14 slots to enter the range: 13 * 0.05 + 7 * 1, a quarter of the team's best 30.6
    assert upper_bound(UAVURLLCConfig(target_motion="static", n_uavs=1), 0) == pytest.approx(7.65)


def test_bound_is_at_least_the_greedy_chase_return_on_every_episode():
    config, seeds = UAVURLLCConfig(), range(12)  # 0.3 s per episode
    bounds, greedy = upper_bounds(config, seeds), _play(GreedyChasePolicy(config), config, seeds)
    assert (greedy <= bounds + 1e-9).all()
    assert (greedy < bounds - 0.1).any()  # the bound is not the greedy chase's return in disguise


def test_clairvoyant_policy_earns_what_its_plans_promise():
    seeds = range(20)
    alone = ClairvoyantPolicy(SMALL, seeds, avoid_collisions=False)
    bounds = alone.plans.values.sum(axis=-1)  # the plans made alone are the bound's (upper_bounds)
    collided = alone.plans.returns.sum(axis=-1) < bounds - 1e-9
    assert collided.any() and not collided.all()  # the plans made alone meet in some episodes
    played = _play(alone, SMALL, seeds)
    np.testing.assert_allclose(played[~collided], bounds[~collided], atol=1e-9)
    assert (played <= bounds + 1e-9).all()
    np.testing.assert_allclose(played, alone.plans.returns.sum(axis=-1), atol=1e-9)

    avoiding = ClairvoyantPolicy(SMALL, seeds)
    played = _play(avoiding, SMALL, seeds)
    np.testing.assert_allclose(played, avoiding.plans.values.sum(axis=-1), atol=1e-9)
    np.testing.assert_allclose(played[~collided], bounds[~collided], atol=1e-9)  # there it flies the plans made alone
    assert (played <= bounds + 1e-9).all()
    assert (played > alone.plans.returns.sum(axis=-1))[collided].all()  # it avoids what the plans made alone meet


def test_collision_aware_plans_pay_for_the_collisions_they_keep():
    crowded, seeds = SMALL.replace(collision_distance=1500.0), range(5)  # four UAVs this far apart cannot all be in range
    policy = ClairvoyantPolicy(crowded, seeds)
    played = _play(policy, crowded, seeds)
    np.testing.assert_allclose(played, policy.plans.values.sum(axis=-1), atol=1e-9)
    assert (played < upper_bounds(crowded, seeds) - 1).all()


def test_planned_positions_are_the_simulators():
    seeds = range(3)
    plans, core = plan_episodes(SMALL, seeds), UAVURLLCCore(SMALL, len(seeds))
    core.seed(list(seeds))
    core.reset()
    for t in range(SMALL.episode_length):
        core.step(plans.actions[:, t])
        np.testing.assert_allclose(core.positions, plans.positions[:, t + 1], rtol=0, atol=1e-9)


@pytest.mark.parametrize("options", [{}, {"target_motion": "random_waypoint"}, {"init": "random"}])
def test_user_trajectory_does_not_depend_on_the_moves(options):
    config, seeds = UAVURLLCConfig(**options), list(range(30, 40))
    _, planned = episode_trajectories(config, seeds)
    for moves in range(2):
        rng, core = np.random.default_rng(moves), UAVURLLCCore(config, len(seeds))
        core.seed(seeds)
        core.reset()
        target = [core.target.copy()]
        for _ in range(config.episode_length):
            core.step(rng.integers(0, 8, (len(seeds), config.n_uavs)))
            target.append(core.target.copy())
        np.testing.assert_array_equal(np.stack(target, axis=1), planned)


def test_options_of_the_heldout_runs_change_no_reward():
    seeds, rng = list(range(10)), np.random.default_rng(0)
    moves = rng.integers(0, 8, (20, len(seeds), 4))
    rewards = []
    for config in (UAVURLLCConfig(), UAVURLLCConfig(time_feature=True, shaping_separation=5.0)):
        core = UAVURLLCCore(config, len(seeds))
        core.seed(seeds)
        core.reset()
        rewards.append([core.step(step)[0] for step in moves])
    np.testing.assert_array_equal(*rewards)


def test_clairvoyant_policy_plays_the_episode_of_a_seeded_gymnasium_env():
    env, policy = UAVURLLCEnv(config=SMALL), ClairvoyantPolicy(SMALL, seeds=[7])
    observation, _ = env.reset(seed=7)
    total, state, done = 0.0, None, False
    while not done:
        action, state = policy.predict(observation, state=state)
        observation, reward, terminated, truncated, _ = env.step(action)
        total, done = total + reward, terminated or truncated
    assert total == pytest.approx(policy.plans.values.sum()) and total <= upper_bound(SMALL, 7) + 1e-9


def test_clairvoyant_policy_refuses_episodes_it_did_not_plan():
    config = SMALL.replace(episode_length=3)
    policy = ClairvoyantPolicy(config, seeds=[0])
    core = UAVURLLCCore(config, 1)
    core.seed([1])
    core.reset()
    with pytest.raises(ValueError, match=r"not the planned ones \(seeds \[0\]\)"):
        policy.predict(core.joint_observation())
    with pytest.raises(ValueError, match="planned 1 episodes, got a batch of 2"):
        policy.predict({"own": np.zeros((2, 4, config.own_dim))})
    with pytest.raises(ValueError, match="planned 3 slots"):
        policy.predict({"own": np.zeros((4, config.own_dim))}, state=np.array([3]))


def test_bound_refuses_a_collision_bonus():
    with pytest.raises(ValueError, match=r"collision_penalty <= 0 .*, got 0\.5"):
        upper_bounds(UAVURLLCConfig(collision_penalty=0.5), [0])
