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

``--env`` tunes on any task of :mod:`sb3_gaxnet.tasks` (its budget unit, Zoo entries and env options), or on
several at once: a multi-task study scores one learning rule on every task, each task's return normalised between
random play (0) and the task's score reference (1), with ``--budget-scale`` times each task's own budget, and
``--finalists K`` trains the best K trials again at the full budgets (:func:`multi_task_objective`);
``--objective time-to-target`` scores the final return and the training seconds to ``--target`` (two objectives,
a Pareto front; ``docs/tuning.rst``); ``--space cost`` keeps the learner's recommended rule and searches what an
iteration costs (updates per episode, batch size, n_envs, network widths, learning rate, target schedule).

    python -m sb3_gaxnet.tune --learner gaxnet --trials 12 --seeds 3 --episodes 2500 --workers 2
    python -m sb3_gaxnet.tune --learner gaxnet --report
    python -m sb3_gaxnet.tune --learner qmix --env MPESimpleSpread-v4 --steps 200000
    python -m sb3_gaxnet.tune --learner qmix --env UAVURLLC-v0 MPESimpleSpread-v4 LBF-Foraging-8x8-2p-2f-coop-v3 \
        --budget-scale 0.25 --finalists 3
    python -m sb3_gaxnet.tune --learner gaxnet --objective time-to-target --target 26
    python -m sb3_gaxnet.tune --learner gaxnet --space cost --objective time-to-target --episodes 5000 --eval-every 100
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from sb3_gaxnet.reproduce.runs import FINAL_SEED
from sb3_gaxnet.reproduce.seeds import Budget, train_seeds
from sb3_gaxnet.search_spaces import PPO_LEARNERS, SPACES, enqueued_trials
from sb3_gaxnet.studies import (
    DEFAULTS,
    finished_trials,
    open_study,
    pruning_report,
    record_worker,
    retry_stale_trials,
    sampler_seed,
    storage_argument,
    study_name,
)
from sb3_gaxnet.study_report import write_report
from sb3_gaxnet.task_spaces import LEARNERS, learner_hyperparams, task_neutral_hyperparams
from sb3_gaxnet.tasks import TASKS, get_task

#: Where studies go unless ``--out`` says otherwise (the committed studies are under ``docs/results/tuning``).
DEFAULT_OUT = "tuning_runs"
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
    from sb3_gaxnet.reproduce.statistics import iqm

    task = get_task(budget.env_id)
    params = learner_hyperparams(learner, trial, budget.env_id, space)
    record_worker(trial)
    recorded = {"seeds": list(budget.seeds), task.unit: budget.train, "env_id": budget.env_id, "target": budget.target}
    trial.set_user_attr("budget", recorded)
    results = train_seeds(learner, params, budget, None if timed else pruning_report(trial), population)
    trial.set_user_attr("seed_returns", [result.final for result in results])
    trial.set_user_attr("seed_seconds", [result.seconds for result in results])
    trial.set_user_attr("seed_seconds_to_target", [result.seconds_to_target for result in results])
    final = iqm([result.final for result in results])
    if not timed:
        return final
    times = [result.seconds_to_target if result.seconds_to_target is not None else 2 * result.seconds for result in results]
    return final, float(np.median(times))


def multi_task_objective(trial, learner: str, budgets: list[Budget], population: bool = False) -> float:
    """A multi-task study's score: one configuration (:func:`~sb3_gaxnet.task_spaces.task_neutral_hyperparams`)
    trained on the seeds of every budget's task, each task's IQM final return normalised between random play (0) and
    the task's score reference (1) on the same final-evaluation episodes (:meth:`~sb3_gaxnet.tasks.Task.score_range`),
    averaged over the tasks. The evaluations are reported task after task (task j's steps follow all those of the
    tasks before it), so that a step always means the same task, seed and budget."""
    from sb3_gaxnet.reproduce.statistics import iqm

    per_task = task_neutral_hyperparams(learner, trial, [budget.env_id for budget in budgets])
    record_worker(trial)
    tasks = {budget.env_id: {get_task(budget.env_id).unit: budget.train} for budget in budgets}
    trial.set_user_attr("budget", {"seeds": list(budgets[0].seeds), "tasks": tasks})
    offset, returns, ranges, scores = 0, {}, {}, {}
    for budget in budgets:
        task, params = get_task(budget.env_id), per_task[budget.env_id]
        results = train_seeds(learner, params, budget, pruning_report(trial, offset), population)
        offset += len(budget.seeds) * budget.reports_per_seed
        config = task.make_config(params.get("env_kwargs") or {})
        low, high = task.score_range(config, range(FINAL_SEED, FINAL_SEED + budget.final_episodes))
        returns[task.env_id], ranges[task.env_id] = [result.final for result in results], [low, high]
        scores[task.env_id] = (iqm(returns[task.env_id]) - low) / (high - low)
    trial.set_user_attr("task_returns", returns)
    trial.set_user_attr("task_score_ranges", ranges)
    trial.set_user_attr("task_scores", scores)
    return float(np.mean(list(scores.values())))


def trial_budgets(args: argparse.Namespace) -> list[Budget]:
    """What a trial spends on each task: one task's budget is ``--episodes`` or ``--steps`` (by its unit) with
    evaluations every ``--eval-every``; each task of several trains ``--budget-scale`` times its own default budget
    and evaluates as often as that budget does (:attr:`sb3_gaxnet.tasks.Task.budget`)."""
    seeds = tuple(range(args.seeds))
    if len(args.env) == 1:
        train = args.steps if get_task(args.env[0]).unit == "steps" else args.episodes
        return [Budget(seeds, train, args.eval_every, args.eval_episodes, args.final_episodes, args.env[0], args.target)]
    scaled = [(env_id, get_task(env_id).budget) for env_id in args.env]
    return [
        Budget(
            seeds,
            max(1, round(budget.train * args.budget_scale)),
            max(1, round(budget.eval_every * args.budget_scale)),
            args.eval_episodes,
            args.final_episodes,
            env_id,
        )
        for env_id, budget in scaled
    ]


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
    spent, timed = trial_budgets(args), args.objective == "time-to-target"

    def scored(trial):
        if len(spent) > 1:
            return multi_task_objective(trial, args.learner, spent, args.population)
        return objective(trial, args.learner, spent[0], args.population, timed, args.space)

    study.optimize(scored, n_trials=n_trials, callbacks=[enough])


def run(args: argparse.Namespace) -> None:
    """Run the trials the study still lacks, spread over ``args.workers`` processes, after retrying those of killed
    workers."""
    study = open_study(args)
    if stale := retry_stale_trials(study):
        print(f"study {study.study_name}: trials {stale} were left running by killed workers; they run again", flush=True)
    if not study.trials and not args.no_enqueue:
        for params in enqueued_trials(args.learner, args.space):
            study.enqueue_trial(params)
    remaining = max(0, args.trials - finished_trials(study))
    shares = [remaining // args.workers + (i < remaining % args.workers) for i in range(args.workers)]
    shares = [share for share in shares if share]
    print(
        f"study {study.study_name}: {finished_trials(study)} trials done, {remaining} to run on {len(shares)} workers",
        flush=True,
    )
    if len(shares) == 1:
        work(args, shares[0], 0)
    elif shares:
        from sb3_gaxnet.reproduce.cli import worker_pool

        with worker_pool(len(shares)) as pool:
            for future in [pool.submit(work, args, share, i) for i, share in enumerate(shares)]:
                future.result()
    if args.finalists:
        run_finalists(args)


def finalists_args(args: argparse.Namespace) -> argparse.Namespace:
    """The options of a study's finalists: the study ``<study>_finalists``, at the full budgets (a budget scale of
    1), unpruned, of ``--finalists`` trials."""
    changes = {"study_name": study_name(args) + "_finalists", "budget_scale": 1.0, "trials": args.finalists}
    return argparse.Namespace(**{**vars(args), **changes, "finalists": 0, "finalist_of": study_name(args), "no_enqueue": True})


def run_finalists(args: argparse.Namespace) -> None:
    """Train the best ``--finalists`` complete trials of the study again, at the full budgets, as the trials of the
    study :func:`finalists_args` names (enqueued once, when it is new; a resumed one runs what it still lacks)."""
    import optuna

    final = finalists_args(args)
    complete = open_study(args).get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    best = sorted(complete, key=lambda trial: trial.value, reverse=True)[: args.finalists]
    study = open_study(final)
    if not study.trials:
        for trial in best:
            study.enqueue_trial(trial.params, user_attrs={"finalist_of": trial.number})
    final.trials = len(best)
    run(final)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m sb3_gaxnet.tune",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--learner", choices=list(LEARNERS), default="gaxnet", help="the learner whose study it is")
    parser.add_argument(
        "--env",
        nargs="+",
        choices=list(TASKS),
        default=["UAVURLLC-v0"],
        metavar="ID",
        help="the task (sb3_gaxnet.tasks), or several: a multi-task study of one rule",
    )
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
    parser.add_argument(
        "--budget-scale",
        type=float,
        help="several tasks: each trains this times its own budget (None: 1; UAV 5 000 episodes, MPE 200 000 steps, "
        "LBF 1 000 000 steps)",
    )
    parser.add_argument(
        "--finalists", type=int, default=0, help="several tasks: then train the best K trials again at the full budgets"
    )
    parser.add_argument("--report", action="store_true", help="only write the report of the study")
    parser.set_defaults(finalist_of=None)  # the study whose finalists a study trains (finalists_args)
    args = parser.parse_args(argv)
    args.env = list(dict.fromkeys(args.env))  # each task once
    tasks = [get_task(env_id) for env_id in args.env]
    if len(tasks) == 1:
        _check_one_task(parser, args, tasks[0])
    else:
        _check_several_tasks(parser, args, tasks)
    args.min_final = -math.inf if args.min_final is None else args.min_final
    for task in tasks:
        if args.learner in PPO_LEARNERS and task.ppo is None:
            parser.error(f"{args.learner} cannot run on {task.env_id}: its task has no PPO face")
    if args.space == "cost" and args.learner in PPO_LEARNERS:
        parser.error(f"--space cost searches a value learner's recommended rule (gaxnet, attention, qmix), not {args.learner}")
    if args.population and args.learner in PPO_LEARNERS:
        parser.error(f"--population trains a value learner (gaxnet, attention, qmix), not {args.learner}")
    for name in ("trials", "seeds", "episodes", "steps", "eval_every", "eval_episodes", "final_episodes", "workers"):
        if getattr(args, name) < (0 if name == "trials" else 1):
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return args


def _check_one_task(parser: argparse.ArgumentParser, args: argparse.Namespace, task) -> None:
    """A study of one task: its evaluations every 10 000 steps if ``--eval-every`` was left at its default for
    episodes, its default ``--target``; no multi-task option."""
    if args.budget_scale is not None or args.finalists:
        parser.error(
            "--budget-scale and --finalists are for a study of several tasks; one task's budget is --episodes or --steps"
        )
    if task.unit == "steps" and args.eval_every == parser.get_default("eval_every"):
        args.eval_every = task.budget.eval_every
    args.target = task.target if args.target is None else args.target
    args.min_final = args.target if args.min_final is None else args.min_final
    if args.objective == "time-to-target" and args.target is None:
        parser.error(f"--objective time-to-target needs a --target: {task.env_id}'s task has no default")


def _check_several_tasks(parser: argparse.ArgumentParser, args: argparse.Namespace, tasks: list) -> None:
    """A multi-task study: the full space and the final return only, each task's own budget scaled, tasks that can
    be scored (a score reference)."""
    if args.objective != "final" or args.space != "full":
        parser.error("a study of several tasks scores the final return over the full space (--objective final, --space full)")
    for name in ("episodes", "steps", "eval_every"):
        if getattr(args, name) != parser.get_default(name):
            parser.error(
                f"--{name.replace('_', '-')} sets one task's budget; several tasks train --budget-scale times their own"
            )
    args.budget_scale = 1.0 if args.budget_scale is None else args.budget_scale
    if not args.budget_scale > 0 or args.finalists < 0:
        parser.error(f"--budget-scale must be > 0 and --finalists >= 0, got {args.budget_scale} and {args.finalists}")
    if unscored := [task.env_id for task in tasks if task.score_reference is None]:
        parser.error(f"{unscored} declare no score reference (Task.score_reference), so a multi-task study cannot score them")


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if not args.report:
        run(args)
    for study in [args, finalists_args(args)] if args.finalists else [args]:
        folder = write_report(study)
        print((folder / "top10.md").read_text())
        print(f"report in {folder}")


if __name__ == "__main__":
    main(sys.argv[1:])
