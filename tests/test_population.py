"""Population training: replica k is the run of seed k alone; lockstep checks; saving."""

import numpy as np
import pytest
import torch as th

from sb3_gaxnet import QMIX, GAXNetQMIX, Population
from uav_urllc import UAVURLLCVecEnv, make_uav_vec_env

SMALL = {"batch_size": 4, "buffer_size": 50, "learning_starts": 0, "gradient_steps": 2, "target_update_interval": 4}


@pytest.mark.parametrize("keep_target_values", [None, False])  # on a CPU: each replica's store; mapped unrolls
@pytest.mark.parametrize(
    "algorithm, kwargs",
    [
        (GAXNetQMIX, {"policy": "GAXNetPolicy"}),
        (
            QMIX,
            {
                "replay_buffer_class": "PrioritizedEpisodeReplayBuffer",
                "td_lambda": 0.0,
                "exploration_fraction": 0.5,
                "agent_td_coef": 0.5,
                "reward_transforms": {"training_cost": 1.0, "reward_scale": 1.0},  # each replica its own statistics
            },
        ),
    ],
)
def test_replica_k_is_the_run_of_seed_k_alone(algorithm, kwargs, keep_target_values):
    """Same actions in the replay, same parameters after 18 updates and two target copies (float tolerance),
    whether the target values come from each replica's store of them or from one unroll mapped over replicas."""
    seeds = [3, 7]
    population = Population(algorithm, lambda seed: make_uav_vec_env(2, seed=seed), seeds=seeds, **SMALL, **kwargs)
    population.keep_target_values = keep_target_values
    population.learn(400)
    for replica, seed in zip(population.models, seeds):
        solo = algorithm(env=make_uav_vec_env(2, seed=seed), seed=seed, **SMALL, **kwargs)
        solo.learn(400)
        assert replica.n_updates == solo.n_updates == 18
        n = solo.replay_buffer.n_episodes
        np.testing.assert_array_equal(replica.replay_buffer.actions[:n], solo.replay_buffer.actions[:n])
        for mine, theirs in zip(replica.policy.state_dict().values(), solo.policy.state_dict().values()):
            th.testing.assert_close(mine, theirs, rtol=1e-5, atol=1e-5)
    first, second = (model.policy.state_dict() for model in population.models)
    assert any(not th.allclose(a, b) for a, b in zip(first.values(), second.values()))  # independent replicas


def test_replicas_may_differ_in_the_coefficients_of_the_targets():
    """A two-replica sweep over gamma, lambda, shaping, cost and advantage learning: each replica is its
    configuration's run alone (replica 0 has every term off, which the batched update computes as 0 times
    the term and TD(0) through the TD(lambda) recursion)."""
    seeds = [3, 7]
    sweep = [
        {
            "gamma": 0.99,
            "td_lambda": 0.0,
            "advantage_coef": 0.0,
            "reward_transforms": {"potential_shaping": 0.0, "training_cost": 0.0},
        },
        {
            "gamma": 0.9,
            "td_lambda": 0.6,
            "advantage_coef": 0.2,
            "reward_transforms": {"potential_shaping": 1.0, "training_cost": 0.5},
        },
    ]
    env = lambda seed: make_uav_vec_env(2, seed=seed, shaping_separation=5.0)  # noqa: E731
    population = Population(QMIX, env, seeds=seeds, replica_kwargs=sweep, **SMALL)
    population.learn(300)
    for replica, seed, kwargs in zip(population.models, seeds, sweep):
        solo = QMIX(env=env(seed), seed=seed, **SMALL, **kwargs)
        solo.learn(300)
        assert replica.n_updates == solo.n_updates > 0
        # float32 sums in another order: one weight of 49 152 ended 1.4e-5 apart after 300 steps (measured)
        for mine, theirs in zip(replica.policy.state_dict().values(), solo.policy.state_dict().values()):
            th.testing.assert_close(mine, theirs, rtol=1e-4, atol=5e-5)


def test_replicas_must_agree_on_the_update():
    with pytest.raises(ValueError, match=r"replica 1 .* batch_size=8.* must agree"):
        Population(QMIX, "UAVURLLC-v0", seeds=[0, 1], replica_kwargs=[{}, {"batch_size": 8}])
    with pytest.raises(ValueError, match=r"replica 1 .* transforms=.* must agree .* shaping_separation"):
        env = lambda seed: make_uav_vec_env(2, seed=seed, shaping_separation=float(seed))  # noqa: E731
        Population(QMIX, env, seeds=[0, 1], reward_transforms={"potential_shaping": 1.0})
    with pytest.raises(ValueError, match=r"replica 1 .* transforms=\(\('training_cost'"):
        Population(QMIX, "UAVURLLC-v0", seeds=[0, 1], replica_kwargs=[{}, {"reward_transforms": {"training_cost": 0.0}}])
    with pytest.raises(ValueError, match="distinct"):
        Population(QMIX, "UAVURLLC-v0", seeds=[0, 0])
    population = Population(QMIX, "UAVURLLC-v0", seeds=[0, 1], replica_kwargs=[{}, {"exploration_final_eps": 0.2}])
    assert [model.exploration_final_eps for model in population.models] == [0.05, 0.2]
    with pytest.raises(ValueError, match="one per replica"):
        population.learn(20, callback=[None])


def test_save_and_load_the_population(tmp_path):
    population = Population(QMIX, lambda seed: make_uav_vec_env(2, seed=seed), seeds=[0, 1], **SMALL)
    population.learn(200)
    population.save(tmp_path / "population")
    loaded = Population.load(tmp_path / "population", QMIX, env=lambda seed: make_uav_vec_env(2, seed=seed))
    assert loaded.seeds == [0, 1] and len(loaded) == 2
    venv = UAVURLLCVecEnv(2)
    venv.seed(5)
    obs = venv.reset()
    for before, after in zip(population.models, loaded.models):
        np.testing.assert_array_equal(before.predict(obs, deterministic=True)[0], after.predict(obs, deterministic=True)[0])
    loaded.learn(100, reset_num_timesteps=False)  # goes on training, counting on
    for before, after in zip(population.models, loaded.models):  # (whole rollouts of 2 envs x 20 steps)
        assert before.num_timesteps + 100 <= after.num_timesteps < before.num_timesteps + 140
    with pytest.raises(FileNotFoundError, match=r"population\.json"):
        Population.load(tmp_path / "nothing")


def test_a_loaded_population_keeps_each_replicas_random_stream(tmp_path):
    """Random actions (before learning_starts) on the same env come from each replica's own stream, also after loading."""
    same_env = lambda seed: make_uav_vec_env(2, seed=0)  # noqa: E731
    population = Population(QMIX, same_env, seeds=[0, 1], **{**SMALL, "learning_starts": 10_000})
    population.learn(40)
    population.save(tmp_path / "population")
    loaded = Population.load(tmp_path / "population", QMIX, env=same_env)
    loaded.learn(200, reset_num_timesteps=False)
    first, second = (model.replay_buffer.actions[: model.replay_buffer.n_episodes] for model in loaded.models)
    assert first.shape[0] > 0 and not np.array_equal(first, second)


def test_the_benchmark_with_population_gives_the_runs_alone(tmp_path):
    import json

    from sb3_gaxnet.reproduce.cli import main

    arguments = ["--smoke", "--learners", "qmix", "greedy", "--workers", "1"]
    main([*arguments, "--out", str(tmp_path / "alone")])
    main([*arguments, "--population", "--out", str(tmp_path / "population")])
    for learner in ("qmix", "greedy"):
        for seed in (0, 1):
            runs = [
                tmp_path / out / "paper" / "paper" / learner / f"seed_{seed}" / "summary.json"
                for out in ("alone", "population")
            ]
            alone, population = (json.loads(run.read_text()) for run in runs)
            assert population["return_mean"] == pytest.approx(alone["return_mean"], abs=1e-6)
            assert population.get("population") == (2 if learner == "qmix" else None)
