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

``--env`` tunes on any task of :mod:`sb3_gaxnet.tasks` (its budget unit, Zoo entries and env options);
``--objective time-to-target`` scores the final return and the training seconds to ``--target`` (two objectives,
a Pareto front; ``docs/tuning.rst``); ``--space cost`` keeps the learner's recommended rule and searches what an
iteration costs (updates per episode, batch size, n_envs, network widths, learning rate, target schedule).

    python -m sb3_gaxnet.tune --learner gaxnet --trials 12 --seeds 3 --episodes 2500 --workers 2
    python -m sb3_gaxnet.tune --learner gaxnet --report
    python -m sb3_gaxnet.tune --learner qmix --env MPESimpleSpread-v4 --steps 200000
    python -m sb3_gaxnet.tune --learner gaxnet --objective time-to-target --target 26
    python -m sb3_gaxnet.tune --learner gaxnet --space cost --objective time-to-target --episodes 5000 --eval-every 100
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
from pathlib import Path
from typing import Any

import numpy as np

from sb3_gaxnet.reproduce.learners import TRAINED
from sb3_gaxnet.reproduce.seeds import Budget, train_seeds
from sb3_gaxnet.search_spaces import (
    ADDED_PARAMETERS,
    PPO_LEARNERS,
    SPACES,
    enqueued_trials,
    sample_cost_hyperparams,
    trial_hyperparams,
)
from sb3_gaxnet.studies import retry_stale_trials, sampler_seed, storage_argument, storage_of
from sb3_gaxnet.tasks import TASKS, get_task

#: Learner name -> (Zoo file, policy override) of the trained learners (the benchmark's table).
LEARNERS = TRAINED
#: Where studies go unless ``--out`` says otherwise (the committed studies are under ``docs/results/tuning``).
DEFAULT_OUT = "tuning_runs"
#: The defaults of the options that name a study's kind (written into a report's Zoo file when they differ).
DEFAULTS = {"space": "full", "objective": "final"}


def learner_hyperparams(learner: str, trial, env_id: str = "UAVURLLC-v0", space: str = "full") -> dict[str, Any]:
    """The Zoo-style hyperparameters a trial draws for ``learner`` on ``env_id``'s task from ``space``
    (:data:`~sb3_gaxnet.search_spaces.SPACES`), with its policy: the override of :data:`LEARNERS`, else its Zoo
    file's (``MlpPolicy``, ``StateCriticPolicy``). ``full``: the task's env options and whether it declares a shaping
    potential shape the space (:mod:`sb3_gaxnet.tasks`); ``cost``: the learner's recommended entry
    (``zoo_configs/<algo>_tuned.yml``) is the base whose cost is searched."""
    from sb3_gaxnet.zoo import load_hyperparams

    zoo_file, policy = LEARNERS[learner]
    task = get_task(env_id)
    if space == "cost":
        base = load_hyperparams(f"{zoo_file}_tuned", env_id, fallback=task.zoo_fallback)
        return sample_cost_hyperparams(trial, {**base, "policy": policy or base["policy"]})
    policy = policy or load_hyperparams(zoo_file, env_id, fallback=task.zoo_fallback)["policy"]
    return trial_hyperparams(learner, trial, policy, dict(task.env_options), task.declares_shaping)


#: ``--objective``: what a trial scores. ``final``: the IQM over seeds of the final greedy return (one objective,
#: pruned); ``time-to-target``: that and the median over seeds of the training seconds until an evaluation first
#: reaches ``--target`` (two objectives, a Pareto front; a seed that never reaches it counts twice its seconds).
OBJECTIVES = ("final", "time-to-target")


def objective(
    trial, learner: str, budget: Budget, population: bool = False, timed: bool = False, space: str = "full"
) -> float | tuple:
    """What a trial scores (:data:`OBJECTIVES`; ``timed``: the two objectives of ``time-to-target``), training its
    configuration from ``space`` on the budget's seeds (``population``: see
    :func:`~sb3_gaxnet.reproduce.seeds.train_seeds`)."""
    import optuna

    from sb3_gaxnet.reproduce.statistics import iqm

    task = get_task(budget.env_id)
    params = learner_hyperparams(learner, trial, budget.env_id, space)

    def report(step: int, value: float) -> None:
        trial.report(value, step)
        if trial.should_prune():
            raise optuna.TrialPruned()

    trial.set_user_attr("worker", {"host": socket.gethostname(), "pid": os.getpid()})  # see retry_stale_trials
    recorded = {"seeds": list(budget.seeds), task.unit: budget.train, "env_id": budget.env_id, "target": budget.target}
    trial.set_user_attr("budget", recorded)
    results = train_seeds(learner, params, budget, None if timed else report, population)
    trial.set_user_attr("seed_returns", [result.final for result in results])
    trial.set_user_attr("seed_seconds", [result.seconds for result in results])
    trial.set_user_attr("seed_seconds_to_target", [result.seconds_to_target for result in results])
    final = iqm([result.final for result in results])
    if not timed:
        return final
    times = [result.seconds_to_target if result.seconds_to_target is not None else 2 * result.seconds for result in results]
    return final, float(np.median(times))


def open_study(args: argparse.Namespace):
    import optuna

    timed = args.objective == "time-to-target"
    return optuna.create_study(
        study_name=study_name(args),
        storage=storage_of(args.storage, Path(args.out), args.learner),
        directions=["maximize", "minimize"] if timed else ["maximize"],
        load_if_exists=True,
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=1),
    )


def study_name(args: argparse.Namespace) -> str:
    """``--study-name``, else the learner's name, with the env id off the UAV task, ``_cost`` for the cost space and
    ``_time`` for time to target."""
    if args.study_name:
        return args.study_name
    name = args.learner if args.env == "UAVURLLC-v0" else f"{args.learner}_{args.env}"
    return name + ("_cost" if args.space == "cost" else "") + ("_time" if args.objective == "time-to-target" else "")


def _budget(args: argparse.Namespace) -> Budget:
    train = args.steps if get_task(args.env).unit == "steps" else args.episodes
    seeds = tuple(range(args.seeds))
    return Budget(seeds, train, args.eval_every, args.eval_episodes, args.final_episodes, args.env, args.target)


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
        lambda trial: objective(
            trial, args.learner, _budget(args), args.population, args.objective == "time-to-target", args.space
        ),
        n_trials=n_trials,
        callbacks=[enough],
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
        for params in enqueued_trials(args.learner, args.space):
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
    """The study's artefacts under ``<out>/<learner>/`` (``<out>/<study>/`` off the default study): ``top10.md``,
    ``trials.csv``, ``history.png`` and ``importance.png`` (one objective) or ``pareto_front.png`` (time to target),
    ``best.json`` (the chosen trial's parameters, results and constructor arguments) and ``zoo.yml``. With time to
    target the chosen trial is the fastest of the Pareto front whose final return is at least ``--min-final``
    (else the front's best final return)."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    from optuna.visualization import matplotlib as optuna_plots

    study, timed = open_study(args), args.objective == "time-to-target"
    folder = Path(args.out) / (args.learner if study_name(args) == args.learner else study_name(args))
    folder.mkdir(parents=True, exist_ok=True)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if timed:  # the Pareto front, fastest first
        ranked = sorted(study.best_trials, key=lambda t: t.values[1])
        eligible = [t for t in ranked if t.values[0] >= args.min_final]
        chosen = eligible[0] if eligible else max(ranked, key=lambda t: t.values[0], default=None)
        score = "Pareto front of the IQM final return and the median training seconds to the target"
        plots = (
            (lambda s: optuna_plots.plot_pareto_front(s, target_names=["final return", "seconds to target"]), "pareto_front"),
        )
    else:
        ranked = sorted(complete, key=lambda t: t.value, reverse=True)
        chosen = ranked[0] if ranked else None
        score = "IQM over seeds of the final greedy return"
        plots = ((optuna_plots.plot_optimization_history, "history"), (optuna_plots.plot_param_importances, "importance"))
    study.trials_dataframe().to_csv(folder / "trials.csv", index=False)
    names = sorted({name for trial in complete for name in trial.params})
    lines = [
        f"Top trials of study `{study.study_name}` ({len(complete)} complete, {_finished(study) - len(complete)} pruned; "
        f"score: {score})",
        "",
        "| trial | score | seed returns | seed seconds to target | " + " | ".join(names) + " |",
        "|" + " --- |" * (4 + len(names)),
    ]
    for trial in ranked[:10]:
        seeds = ", ".join(f"{value:.1f}" for value in trial.user_attrs.get("seed_returns", []))
        times = ", ".join("-" if t is None else f"{t:.0f}" for t in trial.user_attrs.get("seed_seconds_to_target", []))
        cells = [str(trial.params.get(name, "")) for name in names]
        values = ", ".join(f"{value:.2f}" for value in trial.values)
        lines.append(f"| {trial.number} | {values} | {seeds} | {times} | " + " | ".join(cells) + " |")
    (folder / "top10.md").write_text("\n".join(lines) + "\n")
    for plot, name in plots:
        try:
            axes = plot(study)
        except (ValueError, RuntimeError) as error:  # too few complete trials
            print(f"no {name} plot: {error}")
            continue
        axes.figure.set_size_inches(8, 5)
        axes.figure.tight_layout()
        axes.figure.savefig(folder / f"{name}.png", dpi=100)
        matplotlib.pyplot.close(axes.figure)
    if chosen is not None:
        fixed = optuna.trial.FixedTrial({**ADDED_PARAMETERS, **chosen.params})
        params = learner_hyperparams(args.learner, fixed, args.env, args.space)  # the arguments it stands for
        data = {"number": chosen.number, "score": chosen.values, "params": chosen.params, **chosen.user_attrs}
        (folder / "best.json").write_text(json.dumps({**data, "constructor": params}, indent=2, default=str) + "\n")
        (folder / "zoo.yml").write_text(zoo_file(args, chosen.number, params, chosen.user_attrs.get("budget")))
    return folder


def zoo_file(args: argparse.Namespace, number: int, params: dict[str, Any], budget: dict[str, Any] | None) -> str:
    """A configuration as an RL Zoo hyperparameter file keyed by the task's id, for the task's default budget;
    ``budget`` is what the trial spent as it recorded it (None for trials made before the tuner recorded it: the
    header says so rather than guess from the command line)."""
    import yaml

    from sb3_gaxnet.zoo import load_hyperparams

    task = get_task(args.env)
    zoo_algo = LEARNERS[args.learner][0]
    params = dict(params)
    if isinstance(params.get("train_freq"), tuple):  # a cost study's base entry, as load_hyperparams reads it
        params["train_freq"] = list(params["train_freq"])
    config = task.make_config(params.get("env_kwargs") or {})
    n_timesteps = task.joint_steps(task.budget.train, config)
    if args.learner in PPO_LEARNERS:  # SB3 counts agent-steps on the per-agent VecEnv: N per step
        n_timesteps *= len(task.make_env(1, config, 0, None).action_space.nvec)
        fixed: dict[str, Any] = {}
        policy_kwargs = params.pop("policy_kwargs")
    else:  # the network sizes the studies keep fixed: those of the paper's Zoo file
        fixed = {"buffer_size": 5000, "learning_starts": 0, "train_freq": [1, "episode"], "max_grad_norm": 10, "mixer": "qmix"}
        paper = load_hyperparams(zoo_algo, args.env, fallback=task.zoo_fallback)["policy_kwargs"]
        policy_kwargs = {**paper, **params.pop("policy_kwargs")}
    entry = {
        "n_timesteps": float(n_timesteps),
        "policy": params.pop("policy"),
        "n_envs": params.pop("n_envs"),
        **fixed,
        **params,
        "policy_kwargs": "dict(" + ", ".join(f"{key}={value!r}" for key, value in policy_kwargs.items()) + ")",
    }
    study = f"the Optuna study '{study_name(args)}'"
    if budget is None:
        tuned = f"TUNED by {study} (trial {number}, which did not record its seeds and budget)"
    else:
        unit = "steps" if "steps" in budget else "episodes"
        seeds = ", ".join(map(str, budget["seeds"]))
        tuned = f"TUNED on seeds {seeds} by {study} (trial {number}; {budget[unit]} {unit} per seed and trial)"
    options = "".join(
        f" --{name} {getattr(args, name)}" for name in ("space", "objective") if getattr(args, name) != DEFAULTS[name]
    )
    header = (
        f"# {zoo_algo}: {tuned}, reported\n"
        f"# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner {args.learner} --env {args.env}{options}"
        " --report.\n"
    )
    return header + yaml.safe_dump({args.env: entry}, sort_keys=False)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m sb3_gaxnet.tune",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--learner", choices=list(LEARNERS), default="gaxnet", help="the learner whose study it is")
    parser.add_argument("--env", choices=list(TASKS), default="UAVURLLC-v0", metavar="ID", help="the task (sb3_gaxnet.tasks)")
    parser.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default=DEFAULTS["objective"],
        help="final return, or final return and seconds to --target",
    )
    parser.add_argument(
        "--space",
        choices=SPACES,
        default=DEFAULTS["space"],
        help="full: the learning rule; cost: the work per unit of learning",
    )
    parser.add_argument("--target", type=float, help="the return timed by --objective time-to-target (None: the task's)")
    parser.add_argument("--min-final", type=float, help="the final return the reported trial needs (None: --target)")
    parser.add_argument("--trials", type=int, default=12, help="the study's target number of finished trials")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per trial: 0 .. n-1 (tuning seeds)")
    parser.add_argument("--episodes", type=int, default=2500, help="training episodes per seed and trial (the UAV task)")
    parser.add_argument("--steps", type=int, default=200_000, help="training joint env steps per seed and trial (MPE, LBF)")
    parser.add_argument(
        "--eval-every", type=int, default=500, help="episodes (or steps: then 10 000 if left at 500) between evaluations"
    )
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
    task = get_task(args.env)
    if task.unit == "steps" and args.eval_every == parser.get_default("eval_every"):
        args.eval_every = task.budget.eval_every
    args.target = task.target if args.target is None else args.target
    args.min_final = args.target if args.min_final is None else args.min_final
    if args.objective == "time-to-target" and args.target is None:
        parser.error(f"--objective time-to-target needs a --target: {args.env}'s task has no default")
    if args.min_final is None:
        args.min_final = -math.inf
    if args.learner in PPO_LEARNERS and task.ppo is None:
        parser.error(f"{args.learner} cannot run on {args.env}: its task has no PPO face")
    if args.space == "cost" and args.learner in PPO_LEARNERS:
        parser.error(f"--space cost searches a value learner's recommended rule (gaxnet, attention, qmix), not {args.learner}")
    if args.population and args.learner in PPO_LEARNERS:
        parser.error(f"--population trains a value learner (gaxnet, attention, qmix), not {args.learner}")
    for name in ("trials", "seeds", "episodes", "steps", "eval_every", "eval_episodes", "final_episodes", "workers"):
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
