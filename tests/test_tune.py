"""The seed-robust tuner: a study end to end, and worker processes sharing one study through its storage."""

import json

import optuna
import pytest

from sb3_gaxnet import tune

TINY = ["--episodes", "20", "--eval-every", "10", "--eval-episodes", "2", "--final-episodes", "2"]


def _finished(study) -> list[int]:
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return sorted(trial.number for trial in study.get_trials(states=states))


def test_a_two_trial_two_seed_study_end_to_end(tmp_path, capsys):
    tune.main(["--learner", "qmix", "--trials", "2", "--seeds", "2", "--workers", "1", "--out", str(tmp_path), *TINY])
    folder = tmp_path / "qmix"
    for name in ("study.journal", "top10.md", "trials.csv", "history.png", "best.json", "zoo.yml"):
        assert (folder / name).exists(), name
    best = json.loads((folder / "best.json").read_text())
    assert len(best["seed_returns"]) == 2
    assert best["params"] in (tune.HAND_TUNED, tune.TIME_AWARE)  # the two enqueued configurations ran first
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
    assert _finished(tune.open_study(args)) == [0, 1, 2, 3]
    tune.main([*common, "--trials", "5", "--workers", "2"])  # resume: exactly the one missing trial
    assert _finished(tune.open_study(args)) == [0, 1, 2, 3, 4]


def test_a_late_worker_stops_at_the_studys_target(tmp_path):
    """A worker whose share was counted before other workers finished trials stops at the study's target
    (two tuner processes started at different times on one journal once ran one trial too many)."""
    common = ["--learner", "qmix", "--seeds", "1", "--out", str(tmp_path), "--no-enqueue", *TINY]
    tune.main([*common, "--trials", "2", "--workers", "1"])
    tune.work(tune.parse_args([*common, "--trials", "3"]), n_trials=5, worker=1)  # a share of 5, counted too early
    assert _finished(tune.open_study(tune.parse_args(common))) == [0, 1, 2]


def test_the_search_space_gives_constructor_arguments():
    params = tune.sample_hyperparams(optuna.trial.FixedTrial({**tune.HAND_TUNED, "lr_decay": True}))
    assert params["gradient_steps"] == 4 and params["n_envs"] == 8 and params["learning_rate"] == "lin_0.002"
    assert params["env_kwargs"] == {"time_feature": False, "shaping_separation": 0.0} and params["tau"] == 1.0
    assert tune.sample_hyperparams(optuna.trial.FixedTrial(tune.TIME_AWARE))["gamma"] == 1.0
    separated = tune.sample_hyperparams(optuna.trial.FixedTrial({**tune.HAND_TUNED, "shaping_separation": 5.0}))
    assert separated["env_kwargs"]["shaping_separation"] == 5.0


@pytest.mark.parametrize(
    ("learner", "trial", "episodes"),
    [
        ("qmix", {**tune.HAND_TUNED, "lr_decay": True, "batch_size": 32}, 64),
        ("mappo", {**tune.PPO_DEFAULTS, "n_envs": 4, "n_steps": 40, "lr_decay": True, "normalize": True}, 16),
    ],
)
def test_a_trials_runs_equal_whole_runs(learner, trial, episodes):
    """A trial's seed, paused for evaluations, ends where one uninterrupted run ends (the tuner once trained
    in chunks of learn() calls, which restarted epsilon and the learning rate schedules in every chunk)."""
    from sb3_gaxnet.evaluation import evaluate
    from sb3_gaxnet.reproduce.runs import build_learner
    from uav_urllc import UAVURLLCConfig

    params = tune.trial_hyperparams(learner, optuna.trial.FixedTrial(trial))
    budget = tune.Budget(seeds=(0,), episodes=episodes, eval_every=episodes // 2, eval_episodes=2, final_episodes=4)
    reports = []
    chunked = tune.train_seeds(learner, params, budget, report=lambda step, value: reports.append(step))
    config = UAVURLLCConfig(**params["env_kwargs"])
    model, actor = build_learner(learner, params, 0, config)
    model.learn(episodes * 20 * (4 if learner == "mappo" else 1))
    whole = evaluate(actor(model), 4, seed=tune.FINAL_SEED, config=config).returns.mean()
    assert reports == [0] and chunked == [pytest.approx(whole, abs=1e-9)]


def test_a_population_trial_trains_the_same_seeds():
    """``--population`` trains a trial's seeds as one Population: the same final returns and reports."""
    params = tune.trial_hyperparams("qmix", optuna.trial.FixedTrial({**tune.HAND_TUNED, "batch_size": 32}))
    budget = tune.Budget(seeds=(0, 1), episodes=64, eval_every=32, eval_episodes=2, final_episodes=4)
    alone, together = [], []
    finals = tune.train_seeds("qmix", params, budget, report=lambda step, value: alone.append((step, value)))
    pooled = tune.train_seeds("qmix", params, budget, lambda step, value: together.append((step, value)), population=True)
    assert pooled == pytest.approx(finals, abs=1e-6) and len(set(finals)) == 2
    assert [step for step, _ in sorted(together)] == [step for step, _ in alone] == [0, 1]
    assert [value for _, value in sorted(together)] == pytest.approx([value for _, value in alone], abs=1e-6)
    with pytest.raises(ValueError, match="not 'mappo'"):
        tune.train_seeds("mappo", params, budget, population=True)
    with pytest.raises(SystemExit):
        tune.parse_args(["--learner", "ps_ppo", "--population"])
