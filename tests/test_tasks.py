"""The task registry and the one runner: the UAV task, MPE, LBF and a task registered here, through the same
RunSpec, run_one and tables; and the time-to-target functions on synthetic curves."""

import csv
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from coop_env import DistinctChoiceEnv

from sb3_gaxnet import PettingZooJointEnv
from sb3_gaxnet.lbf import FORAGING_ID
from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID
from sb3_gaxnet.reproduce import cli
from sb3_gaxnet.reproduce.periodic import TrainingClock
from sb3_gaxnet.reproduce.reports import aggregate, write_summary
from sb3_gaxnet.reproduce.runs import FINAL_SEED, RunSpec, run_one
from sb3_gaxnet.reproduce.statistics import first_reach, settling_index, time_to_target
from sb3_gaxnet.tasks import TASKS, RunBudget, get_task, joint_env_task, register_task

TOY_ID = "DistinctChoiceJoint-v0"


def _smoke_spec(learner, variant, out, seed=0):
    """The run ``--smoke`` makes of ``learner`` on ``variant`` (budgets in the task's unit)."""
    args = ["--smoke", "--learners", learner, "--variants", variant, "--first-seed", str(seed), "--seeds", "1"]
    (spec,) = cli.specs_of(cli.parse_args([*args, "--out", str(out)]))
    return spec


def _csv_rows(path):
    with path.open(newline="") as file:
        return {row["learner"]: row for row in csv.DictReader(file)}


# ------------------------------------------------------------------------------------------------------ the registry


def test_the_registered_tasks():
    assert {"UAVURLLC-v0", "UAVURLLCRandomInit-v0", "UAVURLLC6-v0", "UAVURLLC8-v0", SIMPLE_SPREAD_ID, FORAGING_ID} <= set(
        TASKS
    )
    uav, spread, foraging = get_task("UAVURLLC-v0"), get_task(SIMPLE_SPREAD_ID), get_task(FORAGING_ID)
    assert (uav.unit, uav.target, uav.budget.train, sorted(uav.references)) == (
        "episodes",
        26.0,
        5000,
        ["clairvoyant", "greedy", "random"],
    )
    assert uav.ppo is not None and uav.joint_steps(3, uav.make_config({})) == 60
    assert get_task("UAVURLLC6-v0").make_config({"time_feature": True}).n_uavs == 6
    assert (spread.unit, spread.target, spread.budget.train) == ("steps", None, 200_000)
    assert spread.ppo is not None and foraging.ppo is not None  # PS-PPO and MAPPO on the agents' own observations
    assert sorted(spread.references) == ["fixed_assignment", "random"] and sorted(foraging.references) == ["random"]
    with pytest.raises(KeyError, match=r"no task is registered for 'UAVURLLCSingle-v0'; the registered ones are \["):
        get_task("UAVURLLCSingle-v0")
    with pytest.raises(ValueError, match="unit must be 'episodes' or 'steps', got 'slots'"):
        dataclasses.replace(uav, unit="slots")
    with pytest.raises(ValueError, match="MPESimpleSpread-v4 counts its budget in episodes, so it needs episode_length"):
        dataclasses.replace(spread, unit="episodes")
    assert (uav.score_reference, spread.score_reference, foraging.score_reference) == ("greedy", "fixed_assignment", 1.0)
    assert foraging.budget.train == 1_000_000


def test_a_tasks_score_range_is_random_play_and_its_reference():
    """What scores 0 and 1 in a multi-task study: random play's and the reference's mean returns on the episodes."""
    from sb3_gaxnet.evaluation import RandomPolicy
    from uav_urllc import GreedyChasePolicy

    uav, episodes = get_task("UAVURLLC-v0"), range(FINAL_SEED, FINAL_SEED + 4)
    config = uav.make_config({})
    low, high = uav.score_range(config, episodes)
    assert low == pytest.approx(uav.evaluate(RandomPolicy(0), 4, FINAL_SEED, config).returns.mean())
    assert high == pytest.approx(uav.evaluate(GreedyChasePolicy(config), 4, FINAL_SEED, config).returns.mean())
    assert high > low
    assert dataclasses.replace(uav, score_reference=30.0).score_range(config, episodes) == (low, 30.0)
    with pytest.raises(ValueError, match="UAVURLLC-v0 declares no score_reference"):
        dataclasses.replace(uav, score_reference=None).score_range(config, episodes)
    with pytest.raises(ValueError, match=r"its score reference -100.0 \(-100.0\) is no better than random play"):
        dataclasses.replace(uav, score_reference=-100.0).score_range(config, episodes)


def test_an_extra_that_is_not_installed_fails_only_where_its_task_is_used(monkeypatch):
    monkeypatch.setitem(sys.modules, "mpe2", None)  # as if the mpe extra were not installed
    spec = RunSpec("qmix", SIMPLE_SPREAD_ID, 0, 400, 200, 2, 2, "out")
    assert spec.identity()["hyperparams"]["mixer"] == "qmix"  # planning the run needs no mpe2
    with pytest.raises(ImportError, match="MPESimpleSpread-v4 needs mpe2: pip install"):
        spec.task.make_env(1, spec.config(), 0, None)


def test_a_learner_that_cannot_run_on_a_task_is_refused():
    with pytest.raises(
        ValueError, match=r"unknown learner 'greedy' on LBF-Foraging-8x8-2p-2f-coop-v3: .* references \(random\)"
    ):
        RunSpec("greedy", FORAGING_ID, 0, 400, 200, 2, 2, "out")
    with pytest.raises(KeyError, match="no task is registered for 'UAVURLLCSingle-v0'"):
        RunSpec("qmix", "UAVURLLCSingle-v0", 0, 10, 5, 1, 1, "out")


def test_vdn_is_qmix_with_the_sum_mixer_on_every_task():
    for variant in ("paper", "uav6", SIMPLE_SPREAD_ID):
        qmix, vdn = (RunSpec(learner, variant, 0, 10, 5, 1, 1, "out").hyperparams() for learner in ("qmix", "vdn"))
        assert qmix.pop("mixer") == "qmix" and vdn.pop("mixer") == "vdn"
        assert qmix == vdn


def test_the_fixed_assignment_reference_scores_the_committed_table():
    """MPE's scripted reference (also docs/results/simple_spread/references.py's) on the 100 final episodes scores
    the -36.6 of that folder's references.md."""
    pytest.importorskip("mpe2")
    table = (Path(__file__).resolve().parents[1] / "docs" / "results" / "simple_spread" / "references.md").read_text()
    committed = float(table.split("| agent i drives to landmark i |")[1].split("|")[0])
    task = get_task(SIMPLE_SPREAD_ID)
    policy = task.references["fixed_assignment"].make(task.make_config({}), 0, range(FINAL_SEED, FINAL_SEED + 100))
    assert round(task.evaluate(policy, 100, FINAL_SEED, task.make_config({})).returns.mean(), 1) == committed


def test_the_uav_task_and_mpe_run_through_one_runner(tmp_path):
    """VDN and the greedy chase on the UAV task, QMIX and the fixed assignment on MPE: one RunSpec, one run_one
    and one aggregate (the UAV task's tables: tests/test_evaluation_benchmark.py); each task keeps its unit and
    its measures."""
    pytest.importorskip("mpe2")
    uav = [_smoke_spec(learner, "paper", tmp_path) for learner in ("vdn", "greedy")]
    spread = [_smoke_spec(learner, SIMPLE_SPREAD_ID, tmp_path) for learner in ("qmix", "fixed_assignment")]
    summaries = [run_one(spec) for spec in (*uav, *spread)]
    assert [summary["identity"] for summary in summaries] == [spec.identity() for spec in (*uav, *spread)]
    assert "collisions_per_episode" in summaries[0]  # the UAV task's measures; MPE's are returns only
    assert set(summaries[2]) == {"return_mean", "return_std", "wall_time_s", "learner", "seed", "identity"}
    with np.load(uav[0].path / "evaluations.npz") as data:
        assert data["iterations"].tolist() == [0, 10, 20] and data["timesteps"].tolist() == [0, 200, 400]
        assert np.all(np.diff(data["seconds"]) > 0) and data["returns"].shape == (3, 4)
    with np.load(spread[0].path / "evaluations.npz") as data:
        assert data["timesteps"].tolist() == [0, 200, 400] and data["iterations"].tolist() == [
            0,
            8,
            16,
        ]  # 25-step episodes, 2 envs
    assert uav[0].identity()["episodes"] == 20 and spread[0].identity()["steps"] == 400
    assert "--variants MPESimpleSpread-v4" in (spread[0].path / "command.txt").read_text()
    assert "--steps 400" in (spread[0].path / "command.txt").read_text()

    table = aggregate(spread, tmp_path / SIMPLE_SPREAD_ID / "paper")
    assert "| QMIX | 1 |" in table and "| agent i to landmark i | 1 |" in table
    assert "collisions" not in table and "reaching" not in table  # returns only, and MPE has no threshold
    assert "| env steps to final ±2 |" in table  # MPE's settle tolerance
    assert not (tmp_path / SIMPLE_SPREAD_ID / "paper" / "figures" / "trajectories.png").exists()


def test_constructor_defaults_run_through_the_runner_and_one_summary_covers_the_tasks(tmp_path):
    """``--hparams defaults`` reads no Zoo file: the learners are built as GAXNetQMIX(env) and PPO(policy, env) are,
    with only the learner's policy (and --smoke's batches); ``--summary`` gathers every task's final and best."""
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.reproduce.learners import build_learner

    pytest.importorskip("mpe2")
    gaxnet = RunSpec("gaxnet", "paper", 0, 20, 10, 2, 2, str(tmp_path), "defaults")
    assert gaxnet.hyperparams() == {"policy": "GAXNetPolicy"} and gaxnet.path.parts[-3] == "defaults"
    assert RunSpec("mappo", "paper", 0, 20, 10, 2, 2, str(tmp_path), "defaults").hyperparams() == {
        "policy": "StateCriticPolicy"
    }
    model, _ = build_learner("gaxnet", gaxnet.hyperparams(), 0, gaxnet.config(), env_id=gaxnet.env_id)
    reference = GAXNetQMIX("UAVURLLC-v0", seed=0)
    for name in ("learning_rate", "batch_size", "gradient_steps", "td_lambda", "exploration_initial_eps", "n_envs"):
        assert getattr(model, name) == getattr(reference, name), name

    both = cli.specs_of(cli.parse_args(["--smoke", "--env", "paper", SIMPLE_SPREAD_ID, "--learners", "qmix", "references"]))
    assert [(spec.variant, spec.learner) for spec in both if spec.seed == 0] == [
        ("paper", "qmix"),
        ("paper", "greedy"),
        ("paper", "clairvoyant"),
        ("paper", "random"),
        (SIMPLE_SPREAD_ID, "qmix"),
        (SIMPLE_SPREAD_ID, "random"),
        (SIMPLE_SPREAD_ID, "fixed_assignment"),
    ]  # "references": each task's own

    argv = ["--smoke", "--variants", SIMPLE_SPREAD_ID, "--hparams", "defaults", "paper", "--seeds", "1"]
    argv += ["--learners", "qmix", "fixed_assignment", "--out", str(tmp_path)]
    specs = cli.specs_of(cli.parse_args(argv))
    assert dict(specs[0].overrides) == {"batch_size": 4, "buffer_size": 50, "n_envs": 2}
    assert specs[0].hyperparams() == {"batch_size": 4, "buffer_size": 50, "n_envs": 2, "policy": "RNNPolicy"}
    for spec in specs:
        run_one(spec)
    summary = tmp_path / "summary" / "results.csv"
    cli.main([*argv, "--aggregate-only", "--summary", str(summary)])
    with summary.open(newline="") as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0])[:7] == ["task", "learner", "seeds", "final", "final_low", "final_high", "best"]
    assert [(row["hparams"], row["learner"]) for row in rows] == [
        (hparams, learner) for hparams in ("defaults", "paper") for learner in ("QMIX", "agent i to landmark i")
    ]
    for row in rows:
        assert row["task"] == SIMPLE_SPREAD_ID and row["seeds"] == "1"
        table = _csv_rows(tmp_path / SIMPLE_SPREAD_ID / row["hparams"] / "results.csv")[row["learner"]]
        assert float(row["final"]) == float(table["return"]) and row["best"] == (
            "" if table["best_eval"] == "nan" else table["best_eval"]
        )
    qmix = rows[0]
    best, final = float(qmix["best"]), float(qmix["final"])
    assert float(qmix["drop_from_best"]) == pytest.approx((best - final) / abs(best))
    assert rows[1]["best"] == rows[1]["drop_from_best"] == ""  # a reference has no evaluations during training


def test_the_summary_of_a_learner_that_never_scored(tmp_path):
    """On a sparse task a learner's every evaluation can be 0 (LBF's QMIX before the reward scale): its row has no
    drop from a best of 0, and the other rows are written as ever."""
    (tmp_path / "results.csv").write_text(
        "learner,seeds,return,return_low,return_high,best_eval\nQMIX,5,0.0,0.0,0.0,0.0\nVDN,5,0.9,0.8,1.0,1.0\n"
    )
    rows = list(csv.DictReader(write_summary([(FORAGING_ID, "defaults", tmp_path)], tmp_path / "summary.csv").open()))
    assert rows[0]["learner"] == "QMIX" and rows[0]["best"] == "0.0" and rows[0]["drop_from_best"] == ""
    assert float(rows[1]["drop_from_best"]) == pytest.approx(0.1)


def test_foraging_runs_through_the_same_runner(tmp_path):
    pytest.importorskip("lbforaging")
    spec = _smoke_spec("qmix", FORAGING_ID, tmp_path)
    assert dict(spec.overrides) == {"batch_size": 4, "buffer_size": 50, "n_envs": 2}
    run_one(spec)
    table = aggregate([spec], tmp_path / FORAGING_ID / "paper")
    final = float(_csv_rows(tmp_path / FORAGING_ID / "paper" / "results.csv")["QMIX"]["return"])
    assert f"| QMIX | 1 | {final:.3f} [{final:.3f}, {final:.3f}] |" in table  # returns in [0, 1]: three decimals
    assert "| env steps to final ±0.05 |" in table  # and settled within the task's own tolerance


# ------------------------------------------------------------------------------------------- a task of one's own


@pytest.fixture
def toy_task():
    """The recipe of docs/reproducing.rst (How to add a task), followed once: a Gymnasium id of a joint env,
    and a task for it that borrows MPE's Zoo entries."""

    def make_toy(time_feature=True, **kwargs):  # as docs/architecture.rst's recipe registers a task
        return PettingZooJointEnv(DistinctChoiceEnv(**kwargs), time_feature=time_feature)

    gym.register(TOY_ID, entry_point=make_toy)
    smoke = RunBudget(train=100, eval_every=50, eval_episodes=2, final_episodes=2)
    task = register_task(
        joint_env_task(TOY_ID, target=4.0, zoo_fallback=SIMPLE_SPREAD_ID, smoke=smoke, ppo=False, settle_tolerance=20.0)
    )
    yield task
    TASKS.pop(TOY_ID)
    gym.registry.pop(TOY_ID)


def test_a_task_registered_by_a_user_runs_through_the_same_runner(tmp_path, toy_task):
    specs = [_smoke_spec(learner, TOY_ID, tmp_path, seed) for learner in ("qmix", "random") for seed in (0, 1)]
    for spec in specs:
        run_one(spec)
    assert json.loads((specs[0].path / "summary.json").read_text())["identity"]["steps"] == 100
    table = aggregate(specs, tmp_path / TOY_ID / "paper")
    assert "| QMIX | 2 |" in table and "| random | 2 |" in table and "| env steps to 4 |" in table
    rows = _csv_rows(tmp_path / TOY_ID / "paper" / "results.csv")
    assert 5 < float(rows["random"]["return"]) < 15  # 5 steps of 3 agents, each at most 1 a step
    assert rows["QMIX"]["reached"] in ("0", "1", "2") and rows["random"]["reached"] == ""
    # the returns are 0 to 15: within the task's settle_tolerance of 20 from the first evaluation on
    assert "| env steps to final ±20 |" in table and float(rows["QMIX"]["timesteps_to_settle"]) == 0.0

    with np.load(specs[0].path / "evaluations.npz") as data:  # as runs recorded before the training seconds
        np.savez(specs[0].path / "evaluations.npz", iterations=data["iterations"], returns=data["returns"])
    with np.load(specs[1].path / "evaluations.npz") as data:
        np.savez(specs[1].path / "evaluations.npz", iterations=data["iterations"], returns=data["returns"])
    assert "| env steps to 0 |" in aggregate(specs, tmp_path / TOY_ID / "paper", target=0.0)  # reached at the start
    row = _csv_rows(tmp_path / TOY_ID / "paper" / "results.csv")["QMIX"]
    assert row["episodes_to_target"] == "0.0" and row["reached"] == "2"
    assert row["seconds_to_target"] == row["timesteps_to_target"] == row["seconds_to_settle"] == ""
    with pytest.raises(ValueError, match=f"ps_ppo cannot run on {TOY_ID}: it trains SB3's PPO on a per-agent VecEnv"):
        RunSpec("ps_ppo", TOY_ID, 0, 100, 50, 2, 2, str(tmp_path))
    register_task(joint_env_task(TOY_ID))  # no Zoo entries of its own and no fallback
    with pytest.raises(KeyError, match=f"qmix.yml has no entry for '{TOY_ID}'"):
        RunSpec("qmix", TOY_ID, 0, 100, 50, 2, 2, str(tmp_path)).hyperparams()


# ---------------------------------------------------------------------------------------------------- time to target

X = {"episodes": np.array([0, 100, 200, 300, 400]), "timesteps": np.array([0, 2000, 4000, 6000, 8000]), "seconds": None}


def test_a_curve_that_reaches_the_target_and_stays():
    curve = [-3.0, 12.0, 25.0, 26.4, 26.1]
    assert first_reach(curve, 26.0) == 3 and settling_index(curve, 0.5) == 3
    times = time_to_target(curve, X, 26.0, 0.5)
    assert times["episodes_to_target"] == 300 and times["timesteps_to_target"] == 6000
    assert times["episodes_to_settle"] == 300 and math.isnan(times["seconds_to_target"])  # no seconds recorded


def test_a_curve_that_never_reaches_the_target():
    curve = [-3.0, 12.0, 25.0, 25.9, 25.8]
    assert first_reach(curve, 26.0) is None
    times = time_to_target(curve, X, 26.0, 0.5)
    assert math.isnan(times["episodes_to_target"]) and math.isnan(times["timesteps_to_target"])
    assert times["episodes_to_settle"] == 300  # it settles all the same
    assert all(math.isnan(value) for key, value in time_to_target(curve, X, None, 0.5).items() if key.endswith("_target"))


def test_a_curve_that_reaches_the_target_then_loses_it():
    curve = [0.0, 27.0, 10.0, 8.0, 8.3]
    assert first_reach(curve, 26.0) == 1  # time to target counts the first time
    assert settling_index(curve, 0.5) == 3  # and settling the last time it left its final level's band
    times = time_to_target(curve, X, 26.0, 0.5)
    assert times["episodes_to_target"] == 100 and times["timesteps_to_settle"] == 6000
    assert settling_index([5.0], 0.5) == 0 and settling_index([], 0.5) is None
    assert settling_index([1.0, 2.0], tolerance=1.0) == 0 and settling_index([1.0, 2.0], tolerance=0.5) == 1


def test_the_training_clock_leaves_out_evaluations():
    clock, shared = TrainingClock(), TrainingClock(share=2)  # shared: by the two replicas of a population
    clock.start()
    shared.start()
    time.sleep(0.2)
    with clock.paused(), shared.paused():  # an evaluation
        time.sleep(0.3)
    assert 0.2 <= clock.seconds < 0.45 and shared.seconds == pytest.approx(clock.seconds / 2, abs=0.02)


def test_smoke_keeps_the_options_given_and_help_shows_the_defaults(capsys):
    from sb3_gaxnet.reproduce import cooperative

    assert cli.parse_args(["--smoke"]).seeds == cli.SMOKE_SEEDS and cli.parse_args([]).seeds == 5
    args = cli.parse_args(["--smoke", "--seeds", "3", "--episodes", "7", "--final-episodes", "5"])
    assert args.seeds == 3  # --smoke no longer overrides an explicit --seeds
    budget = cli.budget_of(args, get_task("UAVURLLC-v0"))
    assert budget.train == 7 and budget.final_episodes == 5
    assert budget.eval_every == get_task("UAVURLLC-v0").smoke.eval_every  # the rest: the smoke budget
    for command in (cli.BENCHMARK, cooperative.COOPERATIVE):
        with pytest.raises(SystemExit):
            cli.parse_args(["--help"], command)
        assert "(default: 0)" in capsys.readouterr().out  # --first-seed's


def test_the_uav_tables_have_the_clairvoyant_planner_and_the_ceiling(tmp_path):
    """The clairvoyant planner is a reference of the UAV task (it plans the final evaluation's episodes), and the
    tables end with the task's exact upper bound on those episodes."""
    specs = [RunSpec(learner, "paper", 0, 20, 10, 4, 4, str(tmp_path)) for learner in ("greedy", "clairvoyant")]
    summaries = [run_one(spec) for spec in specs]
    table = aggregate(specs, tmp_path / "paper" / "paper")
    with open(tmp_path / "paper" / "paper" / "results.csv") as f:
        rows = {row["learner"]: float(row["return"]) for row in csv.DictReader(f)}
    ceiling = rows["ceiling (exact upper bound)"]
    assert ceiling >= rows["clairvoyant planner"] >= ceiling - 1.0 and ceiling >= rows["greedy chase"]
    assert rows["clairvoyant planner"] == pytest.approx(summaries[1]["return_mean"])
    assert "| ceiling (exact upper bound) | - |" in table


def test_runs_kept_without_their_final_evaluation_still_give_the_tables(tmp_path):
    """A run's record without ``final.npz`` (the small files a results folder keeps of a run) rebuilds the same
    tables; only the figures of the final evaluation's episodes need the file, and they are left out."""
    specs = [RunSpec(learner, "paper", 0, 20, 10, 4, 4, str(tmp_path)) for learner in ("greedy", "random")]
    for spec in specs:
        run_one(spec)
    whole = aggregate(specs, tmp_path / "whole")
    assert (tmp_path / "whole" / "figures" / "trajectories.png").exists()
    for spec in specs:
        (spec.path / "final.npz").unlink()
    assert aggregate(specs, tmp_path / "kept") == whole
    assert not (tmp_path / "kept" / "figures" / "trajectories.png").exists()
