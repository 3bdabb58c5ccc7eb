"""``python -m sb3_gaxnet.tune``: a seed-robust Optuna study of a learner's hyperparameters.

The learners are the benchmark's: GAXNetQMIX's (``gaxnet``, ``attention``, ``qmix``), whose search
space is :func:`~sb3_gaxnet.search_spaces.sample_hyperparams`, and the PPO ones (``ps_ppo``, ``mappo``),
whose search space is :func:`~sb3_gaxnet.search_spaces.sample_ppo_hyperparams`. Each trial draws one
configuration from its learner's search space, trains it on K seeds (default 3: the tuning seeds 0, 1,
2), one after the other, and scores the interquartile mean over seeds of the final greedy evaluation.
After every ``--eval-every`` episodes of a seed its greedy evaluation is reported (seed by seed, so that
the same step always means the same seed and budget), and Optuna's median pruner stops trials that fall
behind.
Evaluation episodes are seeded apart from every training seed.

Trials run in ``--workers`` processes that share one study through Optuna's storage: a journal
file by default (``<out>/<learner>/study.journal``, with ``--out`` default ``tuning_runs``), so that a
study stops and resumes without losing a trial, or an RDB URL (``--storage postgresql://...``, or
``sqlite:///study.db``) for workers on several machines. ``--trials`` is the study's target: a
resumed study runs only the trials it still lacks, retries the trials of workers that were killed
(:func:`retry_stale_trials`) and draws new configurations (:func:`sampler_seed`); a journal cut by a
kill during a write is repaired when it is opened (:func:`repair_journal`). ``--report`` writes the
top-10 table, all trials as CSV, Optuna's optimisation history and parameter importances, and the best
configuration (as ``best.json`` and as a Zoo file).

    python -m sb3_gaxnet.tune --learner gaxnet --trials 12 --seeds 3 --episodes 2500 --workers 2
    python -m sb3_gaxnet.tune --learner gaxnet --report
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import socket
import sys
from pathlib import Path
from typing import Any

from sb3_gaxnet.reproduce.runs import EVAL_SEED, FINAL_SEED, TRAINED
from sb3_gaxnet.search_spaces import ADDED_PARAMETERS, PPO_LEARNERS, enqueued_trials, trial_hyperparams
from sb3_gaxnet.studies import retry_stale_trials, sampler_seed, storage_argument, storage_of

#: Learner name -> (Zoo file, policy override) of the trained learners (the benchmark's table).
LEARNERS = TRAINED
#: Where studies go unless ``--out`` says otherwise (the committed studies are under ``docs/results/tuning``).
DEFAULT_OUT = "tuning_runs"


def learner_hyperparams(learner: str, trial) -> dict[str, Any]:
    """The Zoo-style hyperparameters a trial draws for ``learner``, with its policy: the override of
    :data:`LEARNERS`, else its Zoo file's (``MlpPolicy``, ``StateCriticPolicy``)."""
    from sb3_gaxnet.zoo import load_hyperparams

    zoo_file, policy = LEARNERS[learner]
    return trial_hyperparams(learner, trial, policy or load_hyperparams(zoo_file, "UAVURLLC-v0")["policy"])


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

    :param params: Zoo-style hyperparameters with the policy (:func:`learner_hyperparams`)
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

    params = learner_hyperparams(learner, trial)

    def report(step: int, value: float) -> None:
        trial.report(value, step)
        if trial.should_prune():
            raise optuna.TrialPruned()

    trial.set_user_attr("worker", {"host": socket.gethostname(), "pid": os.getpid()})  # see retry_stale_trials
    trial.set_user_attr("budget", {"seeds": list(budget.seeds), "episodes": budget.episodes})
    finals = train_seeds(learner, params, budget, report, population)
    trial.set_user_attr("seed_returns", finals)
    return iqm(finals)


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
    """One worker: up to ``n_trials`` trials of the shared study (TPE seeded by :func:`sampler_seed`), and none once
    the study has ``args.trials`` finished trials, whoever finished them (another process on the same storage, too)."""
    import optuna

    study = open_study(args)
    seed = sampler_seed(args.sampler_seed, worker, len(study.get_trials(deepcopy=False)))
    study.sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=args.startup_trials)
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
    """Run the trials the study still lacks, spread over ``args.workers`` processes, after retrying those of killed
    workers."""
    study = open_study(args)
    if stale := retry_stale_trials(study):
        print(f"study {study.study_name}: trials {stale} were left running by killed workers; they run again", flush=True)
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
        params = learner_hyperparams(args.learner, fixed)  # the arguments it stands for
        data = {"number": best.number, "score": best.value, "params": best.params, **best.user_attrs}
        (folder / "best.json").write_text(json.dumps({**data, "constructor": params}, indent=2, default=str) + "\n")
        (folder / "zoo.yml").write_text(zoo_file(args, best.number, params, best.user_attrs.get("budget")))
    return folder


def zoo_file(
    args: argparse.Namespace, number: int, params: dict[str, Any], budget: dict[str, Any] | None, episodes: int = 5000
) -> str:
    """The best configuration as an RL Zoo hyperparameter file (keyed by the task ids), for ``episodes`` episodes;
    ``budget`` (``seeds``, ``episodes``) is what the trial spent as it recorded it (None for trials made before the
    tuner recorded it: the header says so rather than guess from the command line)."""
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
    study = f"the Optuna study '{args.study_name or args.learner}'"
    if budget is None:
        tuned = f"TUNED by {study} (trial {number}, which did not record its seeds and budget)"
    else:
        seeds = ", ".join(map(str, budget["seeds"]))
        tuned = f"TUNED on seeds {seeds} by {study} (trial {number}; {budget['episodes']} episodes per seed and trial)"
    header = (
        f"# {zoo_algo}: {tuned}, reported\n"
        f"# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner {args.learner} --report.\n"
    )
    body = yaml.safe_dump({"UAVURLLC-v0": entry}, sort_keys=False)
    return header + body


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m sb3_gaxnet.tune",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--learner", choices=list(LEARNERS), default="gaxnet", help="the learner whose study it is")
    parser.add_argument("--trials", type=int, default=12, help="the study's target number of finished trials")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per trial: 0 .. n-1 (tuning seeds)")
    parser.add_argument("--episodes", type=int, default=2500, help="training episodes per seed and trial")
    parser.add_argument("--eval-every", type=int, default=500, help="episodes between the reports to the pruner")
    parser.add_argument("--eval-episodes", type=int, default=20, help="episodes of each intermediate evaluation")
    parser.add_argument("--final-episodes", type=int, default=100, help="episodes of the final evaluation")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="parallel processes")
    parser.add_argument(
        "--storage",
        type=storage_argument,
        help="a journal file or an RDB URL (sqlite:///study.db, postgresql://user@host/db); "
        "None: <out>/<learner>/study.journal",
    )
    parser.add_argument("--study-name", help="None: the learner")
    parser.add_argument("--out", default=DEFAULT_OUT, help="folder of the journal and the report")
    parser.add_argument(
        "--sampler-seed", type=int, default=0, help="TPE's seed, drawn with the worker and the study's size (sampler_seed)"
    )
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
