"""The seed-robust tuner: a study end to end, and worker processes sharing one study through its storage."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import optuna
import pytest
import yaml

from sb3_gaxnet import search_spaces, studies, task_spaces, tune
from sb3_gaxnet.reproduce.runs import FINAL_SEED
from sb3_gaxnet.reproduce.seeds import SeedResult
from sb3_gaxnet.search_spaces import HAND_TUNED, PPO_DEFAULTS, TIME_AWARE, sample_hyperparams

TINY = ["--episodes", "20", "--eval-every", "10", "--eval-episodes", "2", "--final-episodes", "2"]


def _finished(study) -> list[int]:
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return sorted(trial.number for trial in study.get_trials(states=states))


@pytest.fixture
def untrained(monkeypatch):
    """Trials that train nothing (every seed returns 0), for the tests of the study's bookkeeping."""
    untrained_seed = SeedResult(final=0.0, seconds=1.0, seconds_to_target=None)
    monkeypatch.setattr(tune, "train_seeds", lambda learner, params, budget, *_: [untrained_seed] * len(budget.seeds))


def _quick(tmp_path, *args: str) -> list[str]:
    return ["--learner", "qmix", "--seeds", "1", "--workers", "1", "--out", str(tmp_path), *TINY, *args]


def test_a_two_trial_two_seed_study_end_to_end(tmp_path, capsys):
    tune.main(["--learner", "qmix", "--trials", "2", "--seeds", "2", "--workers", "1", "--out", str(tmp_path), *TINY])
    folder = tmp_path / "qmix"
    for name in ("study.journal", "top10.md", "trials.csv", "history.png", "best.json", "zoo.yml"):
        assert (folder / name).exists(), name
    best = json.loads((folder / "best.json").read_text())
    assert len(best["seed_returns"]) == 2
    assert best["params"] in (HAND_TUNED, TIME_AWARE)  # the two enqueued configurations ran first
    table = (folder / "top10.md").read_text()
    assert table.count("\n| ") == 4  # header, separator and two trials
    capsys.readouterr()
    tune.main(["--learner", "qmix", "--trials", "2", "--seeds", "2", "--workers", "1", "--out", str(tmp_path), *TINY])
    assert "2 trials done, 0 to run" in capsys.readouterr().out  # a finished study is resumed, not redone
    tune.main(["--learner", "qmix", "--report", "--out", str(tmp_path)])  # the default budget on the command line
    assert "seeds 0, 1 by the Optuna study 'qmix' (trial" in (folder / "zoo.yml").read_text()
    assert "; 20 episodes per seed and trial)" in (folder / "zoo.yml").read_text()  # what the trials spent


@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_two_workers_share_one_study_without_losing_or_duplicating_a_trial(tmp_path, kind):
    storage = str(tmp_path / "study.journal") if kind == "journal" else f"sqlite:///{tmp_path / 'study.db'}"
    common = ["--learner", "qmix", "--seeds", "1", "--storage", storage, "--out", str(tmp_path), "--no-enqueue", *TINY]
    tune.main([*common, "--trials", "4", "--workers", "2"])
    args = tune.parse_args(common)
    assert _finished(studies.open_study(args)) == [0, 1, 2, 3]
    tune.main([*common, "--trials", "5", "--workers", "2"])  # resume: exactly the one missing trial
    assert _finished(studies.open_study(args)) == [0, 1, 2, 3, 4]


def test_a_late_worker_stops_at_the_studys_target(tmp_path):
    """A worker whose share was counted before other workers finished trials stops at the study's target
    (two tuner processes started at different times on one journal once ran one trial too many)."""
    common = ["--learner", "qmix", "--seeds", "1", "--out", str(tmp_path), "--no-enqueue", *TINY]
    tune.main([*common, "--trials", "2", "--workers", "1"])
    tune.work(tune.parse_args([*common, "--trials", "3"]), n_trials=5, worker=1)  # a share of 5, counted too early
    assert _finished(studies.open_study(tune.parse_args(common))) == [0, 1, 2]


def test_the_default_out_is_outside_the_committed_docs(tmp_path, monkeypatch, untrained):
    monkeypatch.chdir(tmp_path)
    tune.main(["--learner", "qmix", "--trials", "1", "--seeds", "1", "--workers", "1", "--no-enqueue", *TINY])
    assert (tmp_path / "tuning_runs" / "qmix" / "study.journal").exists() and not (tmp_path / "docs").exists()
    assert not tune.DEFAULT_OUT.startswith("docs")


def test_the_reports_budget_is_what_the_trial_recorded(tmp_path, untrained):
    """The Zoo header states the best trial's recorded budget, not the command line's (a report with the default
    --episodes once wrote 2500 episodes into the header of a study of 2 000)."""
    tune.main([*_quick(tmp_path, "--trials", "1", "--no-enqueue"), "--episodes", "40", "--eval-every", "20"])
    tune.main(["--learner", "qmix", "--report", "--out", str(tmp_path)])
    assert "(trial 0; 40 episodes per seed and trial)" in (tmp_path / "qmix" / "zoo.yml").read_text()
    study = studies.open_study(tune.parse_args(_quick(tmp_path)))
    trial = study.ask()
    task_spaces.learner_hyperparams("qmix", trial)
    study.tell(trial, 1.0)  # the best trial, made before trials recorded their budget
    tune.main(["--learner", "qmix", "--report", "--out", str(tmp_path)])
    header = (tmp_path / "qmix" / "zoo.yml").read_text().splitlines()[0]
    assert "(trial 1, which did not record its seeds and budget)" in header and "2500" not in header


def test_a_journal_cut_by_a_kill_is_repaired(tmp_path, capsys, untrained):
    tune.main(_quick(tmp_path, "--trials", "1", "--no-enqueue"))
    journal = tmp_path / "qmix" / "study.journal"
    original = journal.read_bytes()
    journal.write_bytes(original[:-7])  # a kill during the last write
    lines = original.count(b"\n")
    tune.main(_quick(tmp_path, "--trials", "2", "--no-enqueue"))
    assert f"line {lines} of {lines} is not a complete record" in capsys.readouterr().out
    assert (tmp_path / "qmix" / "study.journal.0.bak").read_bytes() == original[:-7]
    tune.main(_quick(tmp_path, "--trials", "3", "--no-enqueue"))  # once failed here: JSONDecodeError on every read
    assert len(_finished(studies.open_study(tune.parse_args(_quick(tmp_path))))) == 3


def test_a_killed_workers_trial_runs_again(tmp_path, capsys, untrained):
    """A trial left RUNNING by a killed worker is failed and run again, here the enqueued hand-tuned configuration
    (it once stayed RUNNING for ever, so that configuration never ran); a live worker's trial is left alone."""
    args = tune.parse_args(_quick(tmp_path, "--trials", "2"))
    study = studies.open_study(args)
    for params in search_spaces.enqueued_trials("qmix"):
        study.enqueue_trial(params)
    killed, live = study.ask(), study.ask()
    for trial in (killed, live):
        task_spaces.learner_hyperparams("qmix", trial)
    gone = subprocess.Popen([sys.executable, "-c", ""])
    gone.wait()
    killed.set_user_attr("worker", {"host": socket.gethostname(), "pid": gone.pid})
    live.set_user_attr("worker", {"host": socket.gethostname(), "pid": os.getpid()})
    tune.main(_quick(tmp_path, "--trials", "2"))
    assert "trials [0] were left running by killed workers" in capsys.readouterr().out
    states = {trial.number: trial.state.name for trial in studies.open_study(args).trials}
    assert states == {0: "FAIL", 1: "RUNNING", 2: "COMPLETE", 3: "COMPLETE"}
    complete = [trial.params for trial in studies.open_study(args).trials if trial.state.name == "COMPLETE"]
    assert HAND_TUNED in complete


def test_a_resumed_study_draws_new_configurations(tmp_path, untrained):
    """Each resumption seeds TPE anew (it once restarted with the same seed, so that --trials 1, 2, 3 in a row
    drew the same configuration three times)."""
    for trials in ("1", "2", "3"):
        tune.main(_quick(tmp_path, "--trials", trials, "--no-enqueue"))
    draws = [trial.params for trial in studies.open_study(tune.parse_args(_quick(tmp_path))).trials]
    assert len(draws) == 3 and draws[0] != draws[1] != draws[2] != draws[0]
    assert studies.sampler_seed(0, 0, 3) != studies.sampler_seed(0, 1, 2)


@pytest.mark.parametrize("storage", ["sqlite:/study.db", "sqlite://study.db", "postgres://user@host/db", "journal:x"])
def test_a_malformed_storage_url_is_refused(storage, capsys):
    with pytest.raises(SystemExit):
        tune.parse_args(["--storage", storage])
    assert f"{storage!r} is neither a journal file path nor an RDB URL" in capsys.readouterr().err


def test_storages_journal_files_and_rdb_urls(tmp_path):
    for storage in ("sqlite:///study.db", "postgresql+psycopg2://user@host/db", "runs/study.journal", "./a:b.journal"):
        assert tune.parse_args(["--storage", storage]).storage == storage
    rdb = studies.storage_of(f"sqlite:///{tmp_path / 'study.db'}", tmp_path, "qmix")
    assert rdb.get_heartbeat_interval() == studies.HEARTBEAT_INTERVAL  # a killed worker's trial is retried there too


def test_the_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        tune.parse_args(["--help"])
    out = " ".join(capsys.readouterr().out.split())  # as wrapped for any terminal
    assert "(default: 12)" in out and f"(default: {tune.DEFAULT_OUT})" in out and "(default: gaxnet)" in out


def test_the_search_space_gives_constructor_arguments():
    params = sample_hyperparams(optuna.trial.FixedTrial({**HAND_TUNED, "lr_decay": True}))
    assert params["gradient_steps"] == 4 and params["n_envs"] == 8 and params["learning_rate"] == "lin_0.002"
    assert params["env_kwargs"] == {"time_feature": False, "shaping_separation": 0.0} and params["tau"] == 1.0
    assert sample_hyperparams(optuna.trial.FixedTrial(TIME_AWARE))["gamma"] == 1.0
    separated = sample_hyperparams(optuna.trial.FixedTrial({**HAND_TUNED, "shaping_separation": 5.0}))
    assert separated["env_kwargs"]["shaping_separation"] == 5.0
    assert not {"reward_transforms", "replay_buffer_class", "shaping_coef", "prioritized_replay"} & set(params)
    parts = sample_hyperparams(optuna.trial.FixedTrial({**HAND_TUNED, "shaping_coef": 3.0, "prioritized_replay": True}))
    assert parts["reward_transforms"] == {"potential_shaping": 3.0}  # the old parameters, as the new arguments
    assert parts["replay_buffer_class"] == "PrioritizedEpisodeReplayBuffer"
    assert parts["replay_buffer_kwargs"] == search_spaces.PRIORITIZED_REPLAY


@pytest.mark.parametrize(
    ("learner", "trial", "episodes"),
    [
        ("qmix", {**HAND_TUNED, "lr_decay": True, "batch_size": 32}, 64),
        ("mappo", {**PPO_DEFAULTS, "n_envs": 4, "n_steps": 40, "lr_decay": True, "normalize": True}, 16),
    ],
)
def test_a_trials_runs_equal_whole_runs(learner, trial, episodes):
    """A trial's seed, paused for evaluations, ends where one uninterrupted run ends (the tuner once trained
    in chunks of learn() calls, which restarted epsilon and the learning rate schedules in every chunk)."""
    from sb3_gaxnet.evaluation import evaluate
    from sb3_gaxnet.reproduce.runs import build_learner
    from uav_urllc import UAVURLLCConfig

    params = task_spaces.learner_hyperparams(learner, optuna.trial.FixedTrial(trial))
    budget = tune.Budget(seeds=(0,), train=episodes, eval_every=episodes // 2, eval_episodes=2, final_episodes=4)
    reports = []
    chunked = tune.train_seeds(learner, params, budget, report=lambda step, value: reports.append(step))
    config = UAVURLLCConfig(**params["env_kwargs"])
    model, actor = build_learner(learner, params, 0, config)
    model.learn(episodes * 20 * (4 if learner == "mappo" else 1))
    whole = evaluate(actor(model), 4, seed=FINAL_SEED, config=config).returns.mean()
    assert reports == [0] and [seed.final for seed in chunked] == [pytest.approx(whole, abs=1e-9)]


def test_a_population_trial_trains_the_same_seeds():
    """``--population`` trains a trial's seeds as one Population: the same final returns and reports."""
    params = task_spaces.learner_hyperparams("qmix", optuna.trial.FixedTrial({**HAND_TUNED, "batch_size": 32}))
    budget = tune.Budget(seeds=(0, 1), train=64, eval_every=32, eval_episodes=2, final_episodes=4)
    alone, together = [], []
    finals = [seed.final for seed in tune.train_seeds("qmix", params, budget, lambda step, value: alone.append((step, value)))]
    pooled = tune.train_seeds("qmix", params, budget, lambda step, value: together.append((step, value)), population=True)
    assert [seed.final for seed in pooled] == pytest.approx(finals, abs=1e-6) and len(set(finals)) == 2
    assert [step for step, _ in sorted(together)] == [step for step, _ in alone] == [0, 1]
    assert [value for _, value in sorted(together)] == pytest.approx([value for _, value in alone], abs=1e-6)
    with pytest.raises(ValueError, match="not 'mappo'"):
        tune.train_seeds("mappo", params, budget, population=True)
    with pytest.raises(SystemExit):
        tune.parse_args(["--learner", "ps_ppo", "--population"])


def test_a_time_to_target_study_of_two_trials(tmp_path):
    """``--objective time-to-target``: two objectives (final return, seconds to the target), a Pareto front, and
    the fastest trial of the front whose final return is at least --min-final as the Zoo file."""
    args = [*_quick(tmp_path, "--trials", "2", "--objective", "time-to-target", "--target", "-1000")]
    tune.main([*args, "--min-final", "-1000"])
    folder = tmp_path / "qmix_time"
    for name in ("top10.md", "trials.csv", "pareto_front.png", "best.json", "zoo.yml"):
        assert (folder / name).exists(), name
    study = optuna.load_study(study_name="qmix_time", storage=studies.storage_of(None, tmp_path, "qmix"))
    assert [len(trial.values) for trial in study.trials] == [2, 2]
    best = json.loads((folder / "best.json").read_text())
    (seconds,) = best["seed_seconds_to_target"]  # any evaluation reaches -1000: timed at the first one
    assert 0 < seconds <= best["seed_seconds"][0] and best["score"][1] == pytest.approx(seconds)
    fastest = min(study.best_trials, key=lambda trial: trial.values[1])
    assert best["number"] == fastest.number
    with pytest.raises(SystemExit):  # MPE's task has no default target
        tune.parse_args(["--env", "MPESimpleSpread-v4", "--objective", "time-to-target"])


def test_an_unreached_target_counts_twice_the_seconds():
    params = task_spaces.learner_hyperparams("qmix", optuna.trial.FixedTrial({**HAND_TUNED, "batch_size": 32}))
    budget = tune.Budget(seeds=(0,), train=40, eval_every=20, eval_episodes=2, final_episodes=2, target=1e9)
    (seed,) = tune.train_seeds("qmix", params, budget)
    assert seed.seconds_to_target is None and seed.seconds > 0
    trial = optuna.trial.FixedTrial({**HAND_TUNED, "batch_size": 32})
    final, seconds = tune.objective(trial, "qmix", budget, timed=True)
    assert trial.user_attrs["seed_seconds_to_target"] == [None]
    assert seconds == pytest.approx(2 * trial.user_attrs["seed_seconds"][0]) and final == trial.user_attrs["seed_returns"][0]


def test_the_tuner_on_a_task_other_than_the_uav_task(tmp_path):
    """``--env``: any registered task, its budget in its unit, its env options in the search space (MPE: no shaping,
    no separation term; the time feature of PettingZooJointEnv)."""
    quick = ["--steps", "100", "--eval-every", "50", "--eval-episodes", "2", "--final-episodes", "2"]
    argv = ["--learner", "qmix", "--env", "MPESimpleSpread-v4", "--seeds", "1", "--workers", "1", "--trials", "1"]
    tune.main([*argv, "--out", str(tmp_path), "--no-enqueue", *quick, "--startup-trials", "1"])
    folder = tmp_path / "qmix_MPESimpleSpread-v4"
    best = json.loads((folder / "best.json").read_text())
    assert best["budget"] == {"seeds": [0], "steps": 100, "env_id": "MPESimpleSpread-v4", "target": None}
    assert set(best["constructor"]["env_kwargs"]) == {"time_feature"} and best["params"]["shaping_coef"] == 0.0
    assert (
        "MPESimpleSpread-v4:" in (folder / "zoo.yml").read_text() and "100 steps per seed" in (folder / "zoo.yml").read_text()
    )


def test_the_report_writes_seed_returns_in_the_tasks_format(tmp_path, untrained):
    """LBF's returns lie between 0 and 1: its top-10 table writes them with three decimals (Task.return_format)."""
    env = ["--env", "LBF-Foraging-8x8-2p-2f-coop-v3", "--steps", "100", "--eval-every", "50"]
    tune.main([*_quick(tmp_path, "--trials", "1", "--no-enqueue"), *env])
    tune.main(["--learner", "qmix", "--report", "--out", str(tmp_path), *env])
    rows = (tmp_path / "qmix_LBF-Foraging-8x8-2p-2f-coop-v3" / "top10.md").read_text().splitlines()
    assert rows[-1].startswith("| 0 | 0.00 | 0.000 | - |")


def test_the_cost_space_keeps_the_recommended_rule(tmp_path):
    """``--space cost``: the learner's recommended entry with only the work per unit of learning searched, in a study
    of two trials whose Zoo file is that entry again with the chosen cost."""
    from sb3_gaxnet.zoo import load_hyperparams

    recommended = load_hyperparams("gaxnet_qmix_tuned", "UAVURLLC-v0")
    start = search_spaces.COST_STARTS[1]
    params = task_spaces.learner_hyperparams("gaxnet", optuna.trial.FixedTrial(start), space="cost")
    assert params["gradient_steps"] == 8 and params["n_envs"] == 8 and params["batch_size"] == 32
    assert params["learning_rate"] == f"lin_{start['learning_rate']!r}" and params["target_update_interval"] == 100
    rule = ("gamma", "td_lambda", "reward_transforms", "replay_buffer_class", "env_kwargs", "agent_td_coef", "mixer")
    assert {key: params[key] for key in rule} == {key: recommended[key] for key in rule}
    assert params["policy_kwargs"] == {**recommended["policy_kwargs"], "hidden_dim": 64, "attention_dim": 32}
    qmix = task_spaces.learner_hyperparams("qmix", optuna.trial.FixedTrial(start), space="cost")
    assert qmix["policy"] == "RNNPolicy" and "attention_dim" not in qmix["policy_kwargs"]
    with pytest.raises(SystemExit):
        tune.parse_args(["--learner", "ps_ppo", "--space", "cost"])

    tune.main([*_quick(tmp_path, "--trials", "2", "--space", "cost", "--objective", "time-to-target", "--target", "-1000")])
    zoo = (tmp_path / "qmix_cost_time" / "zoo.yml").read_text()
    assert "--space cost --objective time-to-target --report" in zoo  # the command that rewrites it
    entry = next(iter(yaml.safe_load(zoo).values()))
    assert entry["gamma"] == load_hyperparams("qmix_tuned", "UAVURLLC-v0")["gamma"] and entry["train_freq"] == [1, "episode"]


MULTI_TASK = ["UAVURLLC-v0", "MPESimpleSpread-v4", "LBF-Foraging-8x8-2p-2f-coop-v3"]


def test_a_multi_task_study_scores_one_rule_on_every_task(tmp_path):
    """Several ``--env``: one configuration per trial trained on every task at ``--budget-scale`` times its own budget,
    each task's IQM final return scaled between random play and its reference on the final episodes, averaged; the
    evaluations reported task after task; a Zoo file with an entry per task."""
    from sb3_gaxnet.reproduce.statistics import iqm
    from sb3_gaxnet.tasks import get_task

    argv = ["--learner", "qmix", "--env", *MULTI_TASK, "--budget-scale", "0.0005", "--trials", "2", "--seeds", "1"]
    tune.main([*argv, "--workers", "1", "--out", str(tmp_path), "--eval-episodes", "1", "--final-episodes", "2"])
    folder = tmp_path / "_".join(["qmix", *MULTI_TASK])
    best = json.loads((folder / "best.json").read_text())
    spent = {MULTI_TASK[0]: {"episodes": 2}, MULTI_TASK[1]: {"steps": 100}, MULTI_TASK[2]: {"steps": 500}}
    assert best["budget"] == {"seeds": [0], "tasks": spent}
    assert list(best["task_scores"]) == MULTI_TASK
    assert best["score"] == [pytest.approx(np.mean(list(best["task_scores"].values())))]
    for env_id in MULTI_TASK:
        low, high = best["task_score_ranges"][env_id]
        assert best["task_scores"][env_id] == pytest.approx((iqm(best["task_returns"][env_id]) - low) / (high - low))
    uav = get_task(MULTI_TASK[0])
    config = uav.make_config(best["constructor"][MULTI_TASK[0]]["env_kwargs"])
    assert best["task_score_ranges"][MULTI_TASK[0]] == list(uav.score_range(config, range(FINAL_SEED, FINAL_SEED + 2)))
    assert best["task_score_ranges"][MULTI_TASK[2]][1] == 1.0  # LBF: every food collected
    assert set(best["constructor"][MULTI_TASK[0]]["env_kwargs"]) == {"time_feature", "shaping_separation"}
    assert set(best["constructor"][MULTI_TASK[1]]["env_kwargs"]) == {"time_feature"}
    study = optuna.load_study(study_name=folder.name, storage=studies.storage_of(None, tmp_path, "qmix"))
    # reports per seed: UAV 2 episodes evaluated every 1 -> 1 (step 0); MPE 100 steps every 5 -> 19 (steps 1 to 19);
    # LBF 500 steps every 25 -> 19 (steps 20 to 38); 8 envs step 8 joint steps at a time, so some are skipped
    for trial in study.trials:
        steps = sorted(trial.intermediate_values)
        assert steps[-1] <= 38 and any(1 <= step < 20 for step in steps) and any(step >= 20 for step in steps), steps
    zoo = yaml.safe_load((folder / "zoo.yml").read_text())
    assert list(zoo) == MULTI_TASK and {entry["policy"] for entry in zoo.values()} == {"RNNPolicy"}
    assert zoo[MULTI_TASK[1]]["n_timesteps"] == 200_000 and zoo[MULTI_TASK[2]]["n_timesteps"] == 1_000_000
    assert "--env " + " ".join(MULTI_TASK) in (folder / "zoo.yml").read_text()
    assert "task scores" in (folder / "top10.md").read_text()


def test_a_task_neutral_draw_keeps_what_is_specific_to_a_task_where_it_is_declared():
    trial = optuna.trial.FixedTrial({**HAND_TUNED, "shaping_coef": 1.0, "time_feature": True})
    per_task = task_spaces.task_neutral_hyperparams("gaxnet", trial, MULTI_TASK[:2])
    uav, spread = per_task[MULTI_TASK[0]], per_task[MULTI_TASK[1]]
    assert uav["reward_transforms"] == {"potential_shaping": 1.0} and "reward_transforms" not in spread
    assert uav["env_kwargs"] == {"time_feature": True, "shaping_separation": 0.0} and spread["env_kwargs"] == {
        "time_feature": True
    }
    rule = ("gamma", "td_lambda", "learning_rate", "batch_size", "gradient_steps", "target_update_interval")
    assert {key: uav[key] for key in rule} == {key: spread[key] for key in rule}
    assert uav["policy"] == spread["policy"] == "GAXNetPolicy"


def test_finalists_train_the_best_trials_again_at_the_full_budgets(tmp_path, monkeypatch):
    """``--finalists K``: the K best complete trials of a multi-task study, enqueued once into ``<study>_finalists``,
    trained at the tasks' own budgets and never pruned; the report covers both studies."""
    scores = iter([0.0, 2.0, 1.0])  # what the finalists' runs return does not matter here
    spent = []

    def fake_train_seeds(learner, params, budget, *_):
        spent.append(budget.train)
        return [SeedResult(final=next(scores, 0.0), seconds=1.0, seconds_to_target=None)] * len(budget.seeds)

    monkeypatch.setattr(tune, "train_seeds", fake_train_seeds)
    argv = ["--learner", "qmix", "--env", *MULTI_TASK[:2], "--budget-scale", "0.01", "--seeds", "1", "--workers", "1"]
    common = [*argv, "--out", str(tmp_path), "--eval-episodes", "2", "--final-episodes", "2", "--no-enqueue"]
    tune.main([*common, "--trials", "2", "--finalists", "1", "--startup-trials", "2"])
    args = tune.parse_args([*common, "--finalists", "1"])
    main, final = (studies.open_study(a) for a in (args, tune.finalists_args(args)))
    best = max(main.trials, key=lambda trial: trial.value)
    (finalist,) = final.trials
    assert finalist.params == best.params and finalist.user_attrs["finalist_of"] == best.number
    assert spent == [50, 2000, 50, 2000, 5000, 200_000]  # two short trials, then the finalist at the full budgets
    assert isinstance(final.pruner, optuna.pruners.NopPruner) and (tmp_path / final.study_name / "zoo.yml").exists()
    tune.main([*common, "--trials", "2", "--finalists", "1"])
    assert len(studies.open_study(tune.finalists_args(args)).trials) == 1 and len(spent) == 6  # resumed, nothing rerun


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env", *MULTI_TASK[:2], "--objective", "time-to-target", "--target", "1"], "--objective final, --space full"),
        (["--env", *MULTI_TASK[:2], "--episodes", "100"], "--episodes sets one task's budget"),
        (["--env", *MULTI_TASK[:2], "--budget-scale", "0"], "--budget-scale must be > 0"),
        (["--budget-scale", "0.5"], "are for a study of several tasks"),
        (["--env", "UAVURLLC-v0", "UAVURLLC6-v0", "--finalists", "-1"], "--finalists >= 0"),
    ],
)
def test_multi_task_options_are_checked(argv, message, capsys):
    with pytest.raises(SystemExit):
        tune.parse_args(argv)
    assert message in capsys.readouterr().err


def test_a_task_without_a_score_reference_cannot_join_a_multi_task_study(monkeypatch, capsys):
    import dataclasses

    from sb3_gaxnet.tasks import TASKS

    monkeypatch.setitem(TASKS, MULTI_TASK[1], dataclasses.replace(TASKS[MULTI_TASK[1]], score_reference=None))
    with pytest.raises(SystemExit):
        tune.parse_args(["--env", *MULTI_TASK[:2]])
    assert "['MPESimpleSpread-v4'] declare no score reference" in capsys.readouterr().err
