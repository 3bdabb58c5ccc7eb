"""The paper's evaluation measures, and the benchmark command end to end on a tiny budget."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.evaluation import RandomPolicy, attention_symmetry, evaluate, pairwise_matrix
from uav_urllc import GreedyChasePolicy


def test_evaluate_replays_seeded_gym_episodes():
    result = evaluate(GreedyChasePolicy(), n_episodes=3, seed=5)
    policy = GreedyChasePolicy()
    for i in range(3):
        env = gym.make("UAVURLLC-v0")
        obs, _ = env.reset(seed=5 + i)
        total, latencies = 0.0, []
        for _ in range(20):
            obs, reward, _, _, info = env.step(policy.predict(obs)[0])
            total += reward
            latencies.append(info["latency_s"])
        assert result.returns[i] == pytest.approx(total)
        np.testing.assert_allclose(result.latency_s[i], latencies)
    assert result.positions.shape == (3, 21, 4, 2) and result.target.shape == (3, 21, 2)
    assert result.attention is None


def test_summary_of_the_greedy_reference():
    summary = evaluate(GreedyChasePolicy(), n_episodes=20, seed=0).summary()
    assert summary["return_mean"] > 25 and summary["collisions_per_episode"] == 0
    # once a UAV has arrived the user is served within budget at the target error rate
    assert summary["reliability_ok_frac_after_arrival"] == 1.0 and summary["latency_ok_frac_after_arrival"] == 1.0
    assert summary["latency_mean_capped_us_after_arrival"] < 39 < summary["latency_mean_capped_us"]
    assert 0 < summary["time_in_range_frac"] < 1 and 5 < summary["first_arrival_slot"] < 15


def test_infeasible_latency_is_reported_apart():
    result = evaluate(RandomPolicy(0), n_episodes=2, grid_size=20_000.0, target_orbit_radius=0.0)
    summary = result.summary()
    assert np.isinf(result.latency_s).all()
    assert summary["latency_infeasible_frac"] == 1.0 and np.isnan(summary["latency_mean_feasible_us"])
    assert summary["latency_mean_capped_us"] == pytest.approx(1000.0)  # the 1 ms cap
    assert np.isnan(summary["reliability_ok_frac_after_arrival"])  # nobody ever arrives
    assert result.first_arrival.tolist() == [20, 20]


def test_pairwise_matrix_and_attention_symmetry():
    weights = np.array([[0.2, 0.3], [0.5, 0.7], [0.1, 0.9]])  # row n: n's weights on its others in order
    full = pairwise_matrix(weights)
    np.testing.assert_array_equal(full, [[0, 0.2, 0.3], [0.5, 0, 0.7], [0.1, 0.9, 0]])
    symmetric = pairwise_matrix(np.array([[1.0, 2.0], [1.0, 3.0], [2.0, 3.0]]))
    np.testing.assert_array_equal(symmetric, symmetric.T)
    everyone = np.ones((3, 2))
    gaps = [0.2 - 0.5, 0.3 - 0.1, 0.7 - 0.9]  # A[0,1]-A[1,0], A[0,2]-A[2,0], A[1,2]-A[2,1]
    result = attention_symmetry(weights, everyone)
    assert result["asymmetry_mse"] == pytest.approx(np.mean(np.square(gaps)))  # each pair counted twice, same value
    assert result["asymmetry_max"] == pytest.approx(0.3) and result["observable_pairs"] == 6
    only_01 = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])  # only agents 0 and 1 see each other
    assert attention_symmetry(weights, only_01)["asymmetry_mse"] == pytest.approx(0.09)
    assert attention_symmetry(np.array([[1.0, 2.0], [1.0, 3.0], [2.0, 3.0]]), everyone)["asymmetry_max"] == 0.0
    assert np.isnan(attention_symmetry(weights, np.zeros((3, 2)))["asymmetry_mse"])


def test_evaluate_records_attention_of_gaxnet():
    model = GAXNetQMIX("UAVURLLC-v0", seed=0)
    result = evaluate(model, n_episodes=4, seed=0, init="random")
    assert result.attention.shape == (4, 20, 4, 3) and result.sr.shape == (4, 20, 4, 3)
    summary = result.summary()
    assert {"attention_asymmetry_mse", "sr_asymmetry_mse", "sr_asymmetry_max"} <= set(summary)
    assert np.all(result.attention[result.observable[:, :-1] == 0] == 0)


def test_evaluate_plays_the_task_the_model_observes():
    timed = GAXNetQMIX("UAVURLLC-v0", seed=0)
    result = evaluate(timed, n_episodes=2, seed=0)  # the time feature, as the model learnt it
    assert result.config.time_feature and result.returns.shape == (2,)
    paper = GAXNetQMIX(gym.make("UAVURLLC-v0", time_feature=False), seed=0)
    assert not evaluate(paper, n_episodes=2).config.time_feature  # the paper's observation
    assert evaluate(GreedyChasePolicy(), n_episodes=2).config.time_feature  # no observation space: the default task
    with pytest.raises(ValueError, match="observation 'own' has shape"):
        evaluate(timed, n_episodes=2, time_feature=False)  # asked for explicitly: the mismatch is reported


def test_evaluate_rejects_no_episodes():
    with pytest.raises(ValueError, match="n_episodes must be >= 1, got 0"):
        evaluate(RandomPolicy(), n_episodes=0)


def test_benchmark_smoke_run_is_complete_and_resumable(tmp_path):
    command = [
        sys.executable,
        "-m",
        "sb3_gaxnet.reproduce",
        "--smoke",
        "--out",
        str(tmp_path),
        "--workers",
        "2",
        "--seeds",
        "1",
        "--first-seed",
        "1",
        "--learners",
        "gaxnet",
        "attention",
        "qmix",
        "ps_ppo",
        "greedy",
        "random",
    ]
    env = {"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg"}
    first = subprocess.run(command, capture_output=True, text=True, timeout=900, env=env)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    root = tmp_path / "paper" / "paper"
    table = (root / "results.md").read_text()
    for label in ("GAXNet", "Attention (no exchange)", "QMIX", "PS-PPO", "greedy chase", "random"):
        assert f"| {label} |" in table
    assert "| best evaluation | mean of last 5 evaluations |" in table
    assert "| slots at 1e-7 | episodes to 26 | training s to 26 | seeds reaching 26 | episodes to final ±0.5 |" in table
    header = (root / "results.csv").read_text().splitlines()[0].split(",")
    assert {"episodes_to_target", "timesteps_to_target", "seconds_to_target", "reached", "seconds_to_settle"} <= set(header)
    seeds = (root / "seeds.csv").read_text().splitlines()
    assert seeds[0] == "learner,seed,return,collisions" and len(seeds) == 1 + 6
    for figure in ("learning_curves", "trajectories", "urllc_per_slot", "attention"):
        assert (root / "figures" / f"{figure}.png").stat().st_size > 10_000
    comparison = (root / "paper_comparison.md").read_text()
    for claim in ("converges near 26", "between -3 and 11", "4.5x higher reward", "6.5x lower latency", "0.043"):
        assert claim in comparison
    run = root / "gaxnet" / "seed_1"
    config = json.loads((run / "config.json").read_text())
    assert config["hyperparams"]["batch_size"] == 4 and config["seed"] == 1
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["iterations"].tolist() == [0, 10, 20] and evaluations["returns"].shape == (3, 4)
    assert evaluations["timesteps"].tolist() == [0, 200, 400] and np.all(np.diff(evaluations["seconds"]) > 0)
    assert (run / "model.zip").exists() and (run / "monitor.csv").exists() and "--seeds" in (run / "command.txt").read_text()
    summary = json.loads((run / "summary.json").read_text())
    assert summary["wall_time_s"] > 0 and "sr_asymmetry_mse" in summary
    again = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert again.returncode == 0 and "6 runs, 6 already done, 0 to do" in again.stdout


def test_agent_arrival_slots_agree_with_the_served_slots():
    result = evaluate(GreedyChasePolicy(), n_episodes=5, seed=0)
    arrival = result.agent_arrival
    assert arrival.shape == (5, 4)
    np.testing.assert_array_equal(arrival.min(axis=1), result.first_arrival)  # the first UAV in range serves first
    summary = result.summary()
    assert 10 < summary["agent_arrival_slot"] <= summary["agent_arrival_slot_last"] < 20
    assert (evaluate(RandomPolicy(0), n_episodes=2, seed=0).agent_arrival == 20).mean() > 0.5
    np.testing.assert_array_equal(result.agent_in_range.any(axis=-1), result.n_in_range > 0)
    assert summary["agent_slots_out_after_arrival"] < 0.5  # the greedy chase keeps the user once it has it


def test_approach_detour_is_zero_on_the_greedy_line_and_counts_wall_presses():
    """The greedy chase flies the best move of almost every slot (it guesses the user's next position);
    a UAV that presses into its corner's walls for k slots first loses about k whole steps more."""
    greedy = GreedyChasePolicy()
    result = evaluate(greedy, n_episodes=4, seed=0)
    assert result.approach_detour.shape == (4, 4)
    assert result.approach_detour.max() < 5.0  # metres, against 125 m per step

    class PressFirst:
        """UAV 0 (corner (0, 0)) flies south-west, into both walls, for ``slots`` slots."""

        def __init__(self, slots):
            self.slots, self.t = slots, 0

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            actions, _ = greedy.predict(observation)
            if self.t < self.slots:
                actions[:, 0] = 7  # SW
            self.t += 1
            return actions, None

    pressed = evaluate(PressFirst(2), n_episodes=4, seed=0)
    step = pressed.config.uav_step
    np.testing.assert_allclose(pressed.approach_detour[:, 0] - result.approach_detour[:, 0], 2 * step, rtol=0.05)
    assert pressed.approach_detour[:, 1:].max() < 5.0
    assert pressed.summary()["approach_detour_m_worst"] > 1.9 * step
