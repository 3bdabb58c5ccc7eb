"""``python -m sb3_gaxnet.tune``: a seed-robust Optuna study of a learner's hyperparameters.

The learners are the benchmark's: GAXNetQMIX's (``gaxnet``, ``attention``, ``qmix``), whose search
space is :func:`sample_hyperparams`, and the PPO ones (``ps_ppo``, ``mappo``), whose search space is
:func:`sample_ppo_hyperparams`. Each trial draws one configuration from its learner's search space,
trains it on K seeds (default 3: the tuning seeds 0, 1, 2), one after the other, and scores the
interquartile mean over seeds of the final greedy evaluation. After every ``--eval-every``
episodes of a seed its greedy evaluation is reported (seed by seed, so that the same step always
means the same seed and budget), and Optuna's median pruner stops trials that fall behind.
Evaluation episodes are seeded apart from every training seed.

Trials run in ``--workers`` processes that share one study through Optuna's storage: a journal
file by default (``<out>/<learner>/study.journal``, which can be committed, so that a study stops
and resumes without losing a trial), or an RDB URL (``--storage postgresql://...``, or
``sqlite:///study.db``) for workers on several machines. ``--trials`` is the study's target: a
resumed study runs only the trials it still lacks. ``--report`` writes the top-10 table, all trials
as CSV, Optuna's optimisation history and parameter importances, and the best configuration.

    python -m sb3_gaxnet.tune --learner gaxnet --trials 12 --seeds 3 --episodes 2500 --workers 2
    python -m sb3_gaxnet.tune --learner gaxnet --report
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from sb3_gaxnet.reproduce.runs import EVAL_SEED, FINAL_SEED, PPO_LEARNERS, TRAINED

#: Learner name -> (Zoo file, policy override) of the trained learners (the benchmark's table).
LEARNERS = TRAINED
DEFAULT_OUT = "docs/results/tuning"
#: Target-network updates: a hard copy every k episodes, or Polyak averaging after every rollout.
TARGET_UPDATES = {
    "hard_25": {"tau": 1.0, "target_update_interval": 25},
    "hard_50": {"tau": 1.0, "target_update_interval": 50},
    "hard_100": {"tau": 1.0, "target_update_interval": 100},
    "hard_200": {"tau": 1.0, "target_update_interval": 200},
    "polyak_0.01": {"tau": 0.01, "target_update_interval": 1},
    "polyak_0.05": {"tau": 0.05, "target_update_interval": 1},
}


def sample_hyperparams(trial, n_envs: int | None = None) -> dict[str, Any]:
    """The search space: one configuration drawn by an Optuna ``trial``. The RL Zoo's ``--optimize`` uses
    it too (:func:`sb3_gaxnet.zoo.sample_gaxnet_qmix_params`), with the Zoo's ``n_envs`` and without the
    env options (the Zoo builds the env from ``--env-kwargs``).

    ============================  =====================================================================
    trial parameter               range (what it sets)
    ============================  =====================================================================
    ``n_envs``                    4, 8, 16: episodes collected per iteration
    ``updates_per_episode``       0.5, 1, 2, 4: ``gradient_steps = updates_per_episode * n_envs``
    ``gamma``                     0.9, 0.95, 0.98, 0.99, 0.995, 1.0
    ``td_lambda``                 0, 0.5, 0.8, 0.9
    ``target``                    a hard copy every 25, 50, 100 or 200 episodes, or Polyak tau 0.01, 0.05
    ``learning_rate``             3e-4 to 3e-3, log-uniform
    ``lr_decay``                  constant, or linear to 0 over the run (the Zoo's ``lin_``)
    ``batch_size``                32, 64, 128 episodes
    ``exploration_initial_eps``   0.3, 0.6, 1.0
    ``exploration_final_eps``     0.01, 0.05
    ``exploration_fraction``      0.05, 0.1, 0.2, 0.4
    ``share_parameters``          one set of agent weights (with an agent id), or one per agent
    ``mixer``                     ``qmix`` or ``vdn`` (the sum)
    ``dueling``                   a dueling head on every agent's Q (V + A - mean A)
    ``shaping_coef``              0, 1, 3: potential-based shaping of the training reward
    ``agent_td_coef``             0 or 1: the per-agent TD loss on each agent's part of the reward
    ``prioritized_replay``        uniform or prioritised episode replay
    ``time_feature``              the task's time feature, with episode ends as terminations
    ``shaping_separation``        0 or 5: weight of the separation term of the task's shaping potential
    ============================  =====================================================================

    :param n_envs: a fixed number of environments (recorded as a one-choice parameter), or None to search it
    :return: the constructor arguments of ``GAXNetQMIX`` plus ``n_envs`` and, unless ``n_envs`` is
        given, ``env_kwargs``
    """
    with_env_options = n_envs is None
    n_envs = trial.suggest_categorical("n_envs", [4, 8, 16] if n_envs is None else [n_envs])
    updates = trial.suggest_categorical("updates_per_episode", [0.5, 1.0, 2.0, 4.0])
    learning_rate = trial.suggest_float("learning_rate", 3e-4, 3e-3, log=True)
    params: dict[str, Any] = {
        "n_envs": n_envs,
        "gradient_steps": max(1, round(updates * n_envs)),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99, 0.995, 1.0]),
        "td_lambda": trial.suggest_categorical("td_lambda", [0.0, 0.5, 0.8, 0.9]),
        **TARGET_UPDATES[trial.suggest_categorical("target", list(TARGET_UPDATES))],
        "learning_rate": f"lin_{learning_rate!r}" if trial.suggest_categorical("lr_decay", [False, True]) else learning_rate,
        "batch_size": trial.suggest_categorical("batch_size", [32, 64, 128]),
        "exploration_initial_eps": trial.suggest_categorical("exploration_initial_eps", [0.3, 0.6, 1.0]),
        "exploration_final_eps": trial.suggest_categorical("exploration_final_eps", [0.01, 0.05]),
        "exploration_fraction": trial.suggest_categorical("exploration_fraction", [0.05, 0.1, 0.2, 0.4]),
        "mixer": trial.suggest_categorical("mixer", ["qmix", "vdn"]),
        "policy_kwargs": {
            "share_parameters": trial.suggest_categorical("share_parameters", [False, True]),
            "dueling": trial.suggest_categorical("dueling", [False, True]),
        },
        "shaping_coef": trial.suggest_categorical("shaping_coef", [0.0, 1.0, 3.0]),
        "agent_td_coef": trial.suggest_categorical("agent_td_coef", [0.0, 1.0]),
        "prioritized_replay": trial.suggest_categorical("prioritized_replay", [False, True]),
    }
    if with_env_options:
        params["env_kwargs"] = {
            "time_feature": trial.suggest_categorical("time_feature", [False, True]),
            "shaping_separation": trial.suggest_categorical("shaping_separation", [0.0, 5.0]),
        }
    return params


#: Trial parameters of the hand-tuned rule of ``zoo_configs/*_fast.yml``, enqueued as a study's first trial.
HAND_TUNED = {
    "n_envs": 8,
    "updates_per_episode": 0.5,
    "gamma": 0.9,
    "td_lambda": 0.8,
    "target": "hard_50",
    "learning_rate": 2e-3,
    "lr_decay": False,
    "batch_size": 64,
    "exploration_initial_eps": 0.3,
    "exploration_final_eps": 0.05,
    "exploration_fraction": 0.2,
    "share_parameters": False,
    "mixer": "qmix",
    "dueling": False,
    "shaping_coef": 0.0,
    "agent_td_coef": 0.0,
    "prioritized_replay": False,
    "time_feature": False,
    "shaping_separation": 0.0,
}
#: Values of the parameters the search space gained later, as studies made before them ran (their reports
#: rebuild a trial's configuration with them).
ADDED_PARAMETERS = {"mixer": "qmix", "dueling": False, "agent_td_coef": 0.0, "shaping_separation": 0.0}
#: The same with the finite-horizon reading of the task (time feature, undiscounted, one update per episode).
TIME_AWARE = {**HAND_TUNED, "updates_per_episode": 1.0, "gamma": 1.0, "time_feature": True}


def sample_ppo_hyperparams(trial) -> dict[str, Any]:
    """The search space of the PPO learners (PS-PPO and the MAPPO-style variant, on the per-agent
    VecEnv of :func:`sb3_gaxnet.ps_ppo.make_ps_ppo_env`, 4 entries per copy of the task):

    ============================  =====================================================================
    trial parameter               range (what it sets)
    ============================  =====================================================================
    ``n_envs``                    4, 8, 16 copies of the task
    ``n_steps``                   40, 80, 160 steps per entry and rollout (2, 4, 8 episodes)
    ``batch_size``                64, 128, 256, 512 agent-steps per minibatch
    ``n_epochs``                  4, 10, 15
    ``learning_rate``             1e-4 to 3e-3, log-uniform
    ``lr_decay``                  constant, or linear to 0 over the run (the Zoo's ``lin_``)
    ``gamma``                     0.9, 0.95, 0.98, 0.99, 0.995, 1.0
    ``gae_lambda``                0.9, 0.95, 0.98, 1.0
    ``clip_range``                0.1, 0.2, 0.3
    ``ent_coef``                  0, 0.001, 0.01, 0.03
    ``vf_coef``                   0.25, 0.5, 1.0
    ``max_grad_norm``             0.5, 1, 10
    ``net_width``                 64, 128, 256 units in the two hidden layers of actor and critic
    ``normalize``                 observations normalised with running statistics (``VecNormalize``)
    ``time_feature``              the task's time feature, with episode ends as terminations
    ============================  =====================================================================

    :return: the PPO constructor arguments plus ``n_envs``, ``normalize`` and ``env_kwargs``
    """
    learning_rate = trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    width = trial.suggest_categorical("net_width", [64, 128, 256])
    return {
        "n_envs": trial.suggest_categorical("n_envs", [4, 8, 16]),
        "n_steps": trial.suggest_categorical("n_steps", [40, 80, 160]),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
        "n_epochs": trial.suggest_categorical("n_epochs", [4, 10, 15]),
        "learning_rate": f"lin_{learning_rate!r}" if trial.suggest_categorical("lr_decay", [False, True]) else learning_rate,
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99, 0.995, 1.0]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98, 1.0]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_categorical("ent_coef", [0.0, 0.001, 0.01, 0.03]),
        "vf_coef": trial.suggest_categorical("vf_coef", [0.25, 0.5, 1.0]),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.5, 1.0, 10.0]),
        "policy_kwargs": {"net_arch": {"pi": [width, width], "vf": [width, width]}},
        "normalize": trial.suggest_categorical("normalize", [False, True]),
        "env_kwargs": {"time_feature": trial.suggest_categorical("time_feature", [False, True])},
    }


#: Trial parameters of the untuned PPO settings (``zoo_configs/ppo.yml``), enqueued as a PPO study's first trial.
PPO_DEFAULTS = {
    "n_envs": 8,
    "n_steps": 80,
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "lr_decay": False,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.01,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "net_width": 64,
    "normalize": False,
    "time_feature": False,
}


def trial_hyperparams(learner: str, trial) -> dict[str, Any]:
    """The Zoo-style hyperparameters (with the policy) a trial draws from ``learner``'s search space."""
    from sb3_gaxnet.zoo import load_hyperparams

    zoo_file, policy = LEARNERS[learner]
    if learner in PPO_LEARNERS:  # the policy of the learner's Zoo file (MlpPolicy, StateCriticPolicy)
        return {"policy": load_hyperparams(zoo_file, "UAVURLLC-v0")["policy"], **sample_ppo_hyperparams(trial)}
    return {"policy": policy, **sample_hyperparams(trial)}


def enqueued_trials(learner: str) -> list[dict[str, Any]]:
    """The configurations a new study of ``learner`` starts with (the known settings, so TPE starts from them)."""
    return [PPO_DEFAULTS] if learner in PPO_LEARNERS else [HAND_TUNED, TIME_AWARE]


@dataclasses.dataclass(frozen=True)
class Budget:
    """What one trial spends."""

    seeds: tuple[int, ...] = (0, 1, 2)
    episodes: int = 2500
    eval_every: int = 500
    eval_episodes: int = 20
    final_episodes: int = 100


def train_seeds(learner: str, params: dict[str, Any], budget: Budget, report=None, population: bool = False) -> list[float]:
    """Train one configuration on every seed of ``budget``, one after the other; return each seed's final
    greedy return. Each seed's run is the one ``python -m sb3_gaxnet.reproduce`` would train (one
    ``learn`` call over the whole budget, so that every schedule runs over it), paused for evaluations.

    :param params: Zoo-style hyperparameters with the policy (:func:`trial_hyperparams`)
    :param report: called as ``report(step, return)`` after every ``eval_every`` episodes of a seed with
        that seed's mean greedy evaluation return; seed i's k-th evaluation is step ``i * C + k - 1``
        (C evaluations per seed), so that the pruner compares like with like across trials (it may
        raise ``optuna.TrialPruned``, which stops the trial)
    :param population: train the seeds at once, as one :class:`~sb3_gaxnet.Population` (value learners
        only): the same runs and steps, reported in the order the seeds reach them
    """
    import torch

    from sb3_gaxnet.evaluation import evaluate
    from sb3_gaxnet.reproduce.runs import PeriodicEvaluation, build_learner, build_population, value_actor
    from uav_urllc import UAVURLLCConfig

    if population and learner in PPO_LEARNERS:
        raise ValueError(f"a population trains a value learner (gaxnet, attention, qmix), not {learner!r}")
    torch.set_num_threads(1)
    config = UAVURLLCConfig(**(params.get("env_kwargs") or {}))
    agents_per_entry = config.n_uavs if learner in PPO_LEARNERS else 1  # PPO: one VecEnv entry per UAV
    per_seed = math.ceil(budget.episodes / budget.eval_every) - 1  # evaluations before the end
    timesteps = budget.episodes * config.episode_length * agents_per_entry

    def evaluations(i: int, model, actor) -> PeriodicEvaluation:
        def evaluation(episodes: int) -> None:
            k = episodes // budget.eval_every
            if report is not None and k <= per_seed:
                returns = evaluate(actor(model), budget.eval_episodes, seed=EVAL_SEED, config=config).returns
                report(i * per_seed + k - 1, float(returns.mean()))

        return PeriodicEvaluation(budget.eval_every, budget.episodes, agents_per_entry, evaluation)

    def final(model, actor) -> float:
        return float(evaluate(actor(model), budget.final_episodes, seed=FINAL_SEED, config=config).returns.mean())

    if population:
        replicas = build_population(params, list(budget.seeds), config)
        replicas.learn(timesteps, callback=[evaluations(i, model, value_actor) for i, model in enumerate(replicas.models)])
        return [final(model, value_actor) for model in replicas.models]
    finals = []
    for i, seed in enumerate(budget.seeds):
        model, actor = build_learner(learner, params, seed, config)
        model.learn(timesteps, callback=evaluations(i, model, actor))
        finals.append(final(model, actor))
    return finals


def objective(trial, learner: str, budget: Budget, population: bool = False) -> float:
    """The IQM over seeds of the final greedy return of the trial's configuration (``population``: see
    :func:`train_seeds`)."""
    import optuna

    from sb3_gaxnet.reproduce.statistics import iqm

    params = trial_hyperparams(learner, trial)

    def report(step: int, value: float) -> None:
        trial.report(value, step)
        if trial.should_prune():
            raise optuna.TrialPruned()

    trial.set_user_attr("budget", {"seeds": list(budget.seeds), "episodes": budget.episodes})
    finals = train_seeds(learner, params, budget, report, population)
    trial.set_user_attr("seed_returns", finals)
    return iqm(finals)


def storage_of(storage: str | None, out: Path, learner: str):
    """An Optuna storage: an RDB URL as it is, else a journal file (default ``<out>/<learner>/study.journal``)."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if storage is not None and "://" in storage:
        return storage
    path = Path(storage) if storage is not None else out / learner / "study.journal"
    path.parent.mkdir(parents=True, exist_ok=True)
    return optuna.storages.JournalStorage(JournalFileBackend(str(path)))


def open_study(args: argparse.Namespace):
    import optuna

    return optuna.create_study(
        study_name=args.study_name or args.learner,
        storage=storage_of(args.storage, Path(args.out), args.learner),
        direction="maximize",
        load_if_exists=True,
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=1),
    )


def _budget(args: argparse.Namespace) -> Budget:
    return Budget(tuple(range(args.seeds)), args.episodes, args.eval_every, args.eval_episodes, args.final_episodes)


def work(args: argparse.Namespace, n_trials: int, worker: int) -> None:
    """One worker: up to ``n_trials`` trials of the shared study (TPE seeded per worker), and none once the study
    has ``args.trials`` finished trials, whoever finished them (another process on the same storage, too)."""
    import optuna

    study = open_study(args)
    study.sampler = optuna.samplers.TPESampler(seed=args.sampler_seed + worker, n_startup_trials=args.startup_trials)
    enough = optuna.study.MaxTrialsCallback(
        args.trials, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    )
    study.optimize(
        lambda trial: objective(trial, args.learner, _budget(args), args.population), n_trials=n_trials, callbacks=[enough]
    )


def _finished(study) -> int:
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def run(args: argparse.Namespace) -> None:
    """Run the trials the study still lacks, spread over ``args.workers`` processes."""
    study = open_study(args)
    if not study.trials and not args.no_enqueue:
        for params in enqueued_trials(args.learner):
            study.enqueue_trial(params)
    remaining = max(0, args.trials - _finished(study))
    shares = [remaining // args.workers + (i < remaining % args.workers) for i in range(args.workers)]
    shares = [share for share in shares if share]
    print(f"study {study.study_name}: {_finished(study)} trials done, {remaining} to run on {len(shares)} workers", flush=True)
    if len(shares) == 1:
        work(args, shares[0], 0)
    elif shares:
        from sb3_gaxnet.reproduce.cli import worker_pool

        with worker_pool(len(shares)) as pool:
            for future in [pool.submit(work, args, share, i) for i, share in enumerate(shares)]:
                future.result()


def write_report(args: argparse.Namespace) -> Path:
    """The study's artefacts under ``<out>/<learner>/``: ``top10.md``, ``trials.csv``, ``history.png``,
    ``importance.png`` and ``best.json`` (the best trial's parameters, seed returns and constructor arguments)."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    from optuna.visualization import matplotlib as optuna_plots

    study = open_study(args)
    folder = Path(args.out) / args.learner
    folder.mkdir(parents=True, exist_ok=True)
    complete = sorted(
        (t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE), key=lambda t: t.value, reverse=True
    )
    study.trials_dataframe().to_csv(folder / "trials.csv", index=False)
    names = sorted({name for trial in complete for name in trial.params})
    lines = [
        f"Top trials of study `{study.study_name}` ({len(complete)} complete, {_finished(study) - len(complete)} pruned; "
        f"score: IQM over seeds of the final greedy return)",
        "",
        "| trial | score | seed returns | " + " | ".join(names) + " |",
        "|" + " --- |" * (3 + len(names)),
    ]
    for trial in complete[:10]:
        seeds = ", ".join(f"{value:.1f}" for value in trial.user_attrs.get("seed_returns", []))
        cells = [str(trial.params.get(name, "")) for name in names]
        lines.append(f"| {trial.number} | {trial.value:.2f} | {seeds} | " + " | ".join(cells) + " |")
    (folder / "top10.md").write_text("\n".join(lines) + "\n")
    for plot, name in (
        (optuna_plots.plot_optimization_history, "history"),
        (optuna_plots.plot_param_importances, "importance"),
    ):
        try:
            axes = plot(study)
        except (ValueError, RuntimeError) as error:  # too few complete trials for importances
            print(f"no {name} plot: {error}")
            continue
        axes.figure.set_size_inches(8, 5)
        axes.figure.tight_layout()
        axes.figure.savefig(folder / f"{name}.png", dpi=100)
        matplotlib.pyplot.close(axes.figure)
    if complete:
        best = complete[0]
        fixed = optuna.trial.FixedTrial({**ADDED_PARAMETERS, **best.params})
        params = trial_hyperparams(args.learner, fixed)  # the arguments it stands for
        data = {"number": best.number, "score": best.value, "params": best.params, **best.user_attrs}
        (folder / "best.json").write_text(json.dumps({**data, "constructor": params}, indent=2, default=str) + "\n")
        budget = best.user_attrs.get("budget", {"seeds": list(range(args.seeds)), "episodes": args.episodes})
        (folder / "zoo.yml").write_text(zoo_file(args, best.number, params, budget))
    return folder


def zoo_file(
    args: argparse.Namespace, number: int, params: dict[str, Any], budget: dict[str, Any], episodes: int = 5000
) -> str:
    """The best configuration as an RL Zoo hyperparameter file (keyed by the task ids), for ``episodes`` episodes;
    ``budget`` (``seeds``, ``episodes``) is what the trial spent (recorded with it; the command line's for trials
    made before the tuner recorded it)."""
    import yaml

    from sb3_gaxnet.zoo import load_hyperparams
    from uav_urllc import UAVURLLCConfig

    zoo_algo = LEARNERS[args.learner][0]
    params = dict(params)
    config = UAVURLLCConfig()
    if args.learner in PPO_LEARNERS:  # SB3 counts agent-steps on the per-agent VecEnv: N per slot
        n_timesteps = episodes * config.episode_length * config.n_uavs
        fixed: dict[str, Any] = {}
        policy_kwargs = params.pop("policy_kwargs")
    else:  # the network sizes the studies keep fixed: those of the paper's Zoo file
        n_timesteps = episodes * config.episode_length
        fixed = {"buffer_size": 5000, "learning_starts": 0, "train_freq": [1, "episode"], "max_grad_norm": 10, "mixer": "qmix"}
        policy_kwargs = {**load_hyperparams(zoo_algo, "UAVURLLC-v0")["policy_kwargs"], **params.pop("policy_kwargs")}
    entry = {
        "n_timesteps": float(n_timesteps),
        "policy": params.pop("policy"),
        "n_envs": params.pop("n_envs"),
        **fixed,
        **params,
        "policy_kwargs": "dict(" + ", ".join(f"{key}={value!r}" for key, value in policy_kwargs.items()) + ")",
    }
    header = (
        f"# {zoo_algo}: TUNED on seeds {', '.join(map(str, budget['seeds']))} by the Optuna study "
        f"'{args.study_name or args.learner}' (trial {number}; {budget['episodes']} episodes per seed and trial), reported\n"
        f"# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner {args.learner} --report.\n"
    )
    body = yaml.safe_dump({"UAVURLLC-v0": entry}, sort_keys=False)
    return header + body


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_gaxnet.tune", description=__doc__.split("\n\n")[0])
    parser.add_argument("--learner", choices=list(LEARNERS), default="gaxnet")
    parser.add_argument("--trials", type=int, default=12, help="the study's target number of finished trials")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per trial: 0 .. n-1 (tuning seeds)")
    parser.add_argument("--episodes", type=int, default=2500, help="training episodes per seed and trial")
    parser.add_argument("--eval-every", type=int, default=500, help="episodes between the reports to the pruner")
    parser.add_argument("--eval-episodes", type=int, default=20, help="episodes of each intermediate evaluation")
    parser.add_argument("--final-episodes", type=int, default=100, help="episodes of the final evaluation")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="parallel processes")
    parser.add_argument("--storage", help="an RDB URL, or a journal file (default: <out>/<learner>/study.journal)")
    parser.add_argument("--study-name", help="default: the learner")
    parser.add_argument("--out", default=DEFAULT_OUT, help="folder of the journal and the report")
    parser.add_argument("--sampler-seed", type=int, default=0, help="TPE's seed (worker i uses seed + i)")
    parser.add_argument("--startup-trials", type=int, default=6, help="random trials before TPE models the space")
    parser.add_argument("--no-enqueue", action="store_true", help="do not start with the hand-tuned configurations")
    parser.add_argument(
        "--population",
        action="store_true",
        help="train a trial's seeds at once as one sb3_gaxnet.Population (value learners; same results)",
    )
    parser.add_argument("--report", action="store_true", help="only write the report of the study")
    args = parser.parse_args(argv)
    if args.population and args.learner in PPO_LEARNERS:
        parser.error(f"--population trains a value learner (gaxnet, attention, qmix), not {args.learner}")
    for name in ("trials", "seeds", "episodes", "eval_every", "eval_episodes", "final_episodes", "workers"):
        if getattr(args, name) < (0 if name == "trials" else 1):
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if not args.report:
        run(args)
    folder = write_report(args)
    print((folder / "top10.md").read_text())
    print(f"report in {folder}")


if __name__ == "__main__":
    main(sys.argv[1:])
