"""``python -m sb3_gaxnet.reproduce`` (``make reproduce``): every learner x seeds, then tables and figures.

The tasks are the UAV task's variants (``--variants``, default ``paper``) or any registered env ids
(``--env``, the same option; :mod:`sb3_gaxnet.tasks`). Budgets count what the task counts: the UAV task
``--episodes``, training iterations of one episode (the paper: 5 000), MPE and LBF ``--steps``, joint
env steps; without a budget option a run gets its task's default. Each run
(:mod:`sb3_gaxnet.reproduce.runs`) goes to ``<out>/<variant>/<hparams>/<learner>/seed_<k>/``. A
finished run with the same identity is not redone; a finished run with another identity is refused
with the differences named (``--force`` reruns it); an unfinished one goes on from its last checkpoint
(:func:`~sb3_gaxnet.reproduce.runs.run_one`; ``--restart`` starts it from scratch, as ``--population`` does). Runs
execute in parallel worker processes, one torch thread each; the workers exit when the main
process dies. Then ``results.md``, ``results.csv``, ``seeds.csv`` and ``figures/`` (with the UAV
task, ``paper_comparison.md`` too; :mod:`sb3_gaxnet.reproduce.reports`) are written from exactly the
runs asked for, with the time to ``--target`` (default: the task's threshold, 26 for the UAV task).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import functools
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_gaxnet.reproduce.learners import DERIVED, PPO_LEARNERS, TRAINED, check_learner, is_trained
from sb3_gaxnet.reproduce.runs import HPARAMS, VARIANTS, RunSpec, check_done, env_id_of, run_one, run_population
from sb3_gaxnet.tasks import TASKS, RunBudget, Task, get_task

DEFAULT_OUT = "benchmark_runs"
SMOKE_OUT = DEFAULT_OUT + "_smoke"
#: What ``--smoke`` runs: 2 seeds, on the task's smoke budget.
SMOKE_SEEDS = 2
#: The ``--learners`` name of every reference of each task asked for (the UAV task's greedy chase, clairvoyant planner
#: and random play; MPE's fixed assignment and random play; ...).
REFERENCES = "references"


@dataclasses.dataclass(frozen=True)
class Command:
    """A benchmark command: its name, and its defaults for ``--learners``, ``--variants`` and ``--out``."""

    prog: str
    description: str
    learners: tuple[str, ...]
    variants: tuple[str, ...]
    out: str


BENCHMARK = Command(
    "python -m sb3_gaxnet.reproduce",
    __doc__.split("\n\n")[0],
    ("gaxnet", "attention", "qmix", "ps_ppo", "mappo", "greedy", "clairvoyant", "random"),
    ("paper",),
    DEFAULT_OUT,
)


def parse_args(argv: list[str] | None = None, command: Command = BENCHMARK) -> argparse.Namespace:
    """The arguments of ``command``, checked: ``--smoke`` applied, the default ``--out`` set; exits with a
    usage error naming the first count out of range or a budget option no task asked for counts in."""
    parser = argparse.ArgumentParser(
        prog=command.prog, description=command.description, formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "--learners",
        nargs="+",
        default=list(command.learners),
        help=f"trained learners ({', '.join([*TRAINED, *DERIVED])}) or references of the tasks "
        f"({', '.join(sorted({name for task in TASKS.values() for name in task.references}))}); "
        f"{REFERENCES!r}: every reference of each task asked for",
    )
    parser.add_argument(
        "--variants",
        "--env",
        nargs="+",
        default=list(command.variants),
        choices=[*VARIANTS, *TASKS],
        metavar="TASK",
        help=f"UAV variants ({', '.join(VARIANTS)}; paper: UAVURLLC-v0, the others are beyond the paper) or registered "
        f"env ids ({', '.join(TASKS)})",
    )
    parser.add_argument(
        "--hparams",
        nargs="+",
        default=["paper"],
        choices=list(HPARAMS),
        help="paper: zoo_configs/<algo>.yml (Table I); fast: <algo>_fast.yml (tuned by hand on seed 0); "
        "tuned: <algo>_tuned.yml (the recommended configurations, tuned on seeds 0 to 2); defaults: no file, the "
        "constructors' defaults (GAXNetQMIX(env, policy=...), PPO(policy, env))",
    )
    parser.add_argument("--episodes", type=int, help="training iterations of one episode, for the UAV task (paper: 5000)")
    parser.add_argument("--steps", type=int, help="training joint env steps, for MPE and LBF (default 200 000)")
    parser.add_argument(
        "--eval-every", type=int, help="episodes or steps between greedy evaluations (default: the task's, 100 or 10 000)"
    )
    parser.add_argument("--eval-episodes", type=int, help="episodes per evaluation during training (default: 20 or 32)")
    parser.add_argument("--final-episodes", type=int, help="episodes of the final evaluation (default 100)")
    parser.add_argument(
        "--seeds", type=int, help=f"how many seeds: first-seed .. first-seed + n - 1 (5; {SMOKE_SEEDS} with --smoke)"
    )
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed (10 for the held-out seeds 10 to 14)")
    parser.add_argument(
        "--target", type=float, help="return threshold of the time-to-target columns (default: the task's, 26 for UAV)"
    )
    parser.add_argument(
        "--population",
        action="store_true",
        help="train the seeds of each value learner as one sb3_gaxnet.Population (same results, one process each)",
    )
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="parallel processes")
    parser.add_argument("--out", help=f"output folder ({command.out}, or {command.out}_smoke with --smoke)")
    parser.add_argument("--aggregate-only", action="store_true", help="only rebuild tables and figures")
    parser.add_argument(
        "--summary",
        type=Path,
        help="also write one CSV over every task and hyperparameter set asked for (task, learner, seeds, final, "
        "final_low, final_high, best, drop_from_best, hparams)",
    )
    parser.add_argument("--force", action="store_true", help="rerun finished runs whose settings differ")
    parser.add_argument(
        "--restart", action="store_true", help="start unfinished runs from scratch (default: go on from their checkpoint)"
    )
    parser.add_argument(
        "--smoke", action="store_true", help="a tiny budget to check the pipeline (options given explicitly still apply)"
    )
    args = parser.parse_args(argv)
    if args.seeds is None:
        args.seeds = SMOKE_SEEDS if args.smoke else 5
    args.out = args.out or (f"{command.out}_smoke" if args.smoke else command.out)
    if args.first_seed < 0:
        parser.error(f"--first-seed must be >= 0, got {args.first_seed}")
    for name in ("seeds", "episodes", "steps", "eval_every", "eval_episodes", "final_episodes", "workers"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    units = {get_task(env_id_of(variant)).unit for variant in args.variants}
    for unit in ("episodes", "steps"):
        if getattr(args, unit) is not None and unit not in units:
            parser.error(f"--{unit} is the budget of tasks counted in {unit}; none of {' '.join(args.variants)} is")
    return args


def smoke_overrides(learner: str, task: Task) -> tuple[tuple[str, Any], ...]:
    """``--smoke``'s hyperparameters of ``learner`` on ``task``: batches small enough for its smoke budget.

    :raises ValueError: the learner cannot run on the task (:func:`~sb3_gaxnet.reproduce.learners.check_learner`)
    """
    check_learner(learner, task)
    if not is_trained(learner):
        return ()
    return task.ppo.smoke_overrides if learner in PPO_LEARNERS else task.smoke_overrides


def budget_of(args: argparse.Namespace, task: Task) -> RunBudget:
    """The budget of ``task``'s runs: its smoke budget with ``--smoke``, else its default, with the options given."""
    given = {"train": getattr(args, task.unit), "eval_every": args.eval_every, "eval_episodes": args.eval_episodes}
    given["final_episodes"] = args.final_episodes
    base = task.smoke if args.smoke else task.budget
    return dataclasses.replace(base, **{name: value for name, value in given.items() if value is not None})


def learners_on(learners: list[str], task: Task) -> list[str]:
    """``learners`` on ``task``: :data:`REFERENCES` stands for every reference of the task (once each, in order)."""
    expanded = [name for learner in learners for name in (task.references if learner == REFERENCES else [learner])]
    return list(dict.fromkeys(expanded))


def specs_of(args: argparse.Namespace) -> list[RunSpec]:
    """The runs the arguments ask for.

    :raises ValueError: a learner cannot run on a task (:func:`~sb3_gaxnet.reproduce.learners.check_learner`)
    """
    specs = []
    for variant in args.variants:
        task = get_task(env_id_of(variant))
        budget = budget_of(args, task)
        specs += [
            RunSpec(
                learner,
                variant,
                seed,
                budget.train,
                budget.eval_every,
                budget.eval_episodes,
                budget.final_episodes,
                args.out,
                hparams,
                smoke_overrides(learner, task) if args.smoke else (),
            )
            for hparams in args.hparams
            for seed in range(args.first_seed, args.first_seed + args.seeds)
            for learner in learners_on(args.learners, task)
        ]
    return specs


def todo_of(specs: list[RunSpec], force: bool) -> list[RunSpec]:
    """The runs of ``specs`` not finished yet (exits naming them if finished runs have other settings, unless ``force``)."""
    todo, refused = [], []
    for spec in specs:
        try:
            if not check_done(spec):
                todo.append(spec)
        except ValueError as error:  # finished with other settings
            if force:
                todo.append(spec)
            else:
                refused.append(str(error))
    if refused:
        raise SystemExit("refusing to mix runs of other settings (--force reruns them):\n" + "\n".join(refused))
    return todo


def main(argv: list[str] | None = None, command: Command = BENCHMARK) -> None:
    from sb3_gaxnet.reproduce.reports import aggregate, write_summary

    args = parse_args(argv, command)
    try:
        specs = specs_of(args)
    except ValueError as error:
        raise SystemExit(f"{command.prog}: error: {error}") from None
    if not args.aggregate_only:
        todo = todo_of(specs, args.force)
        print(
            f"{len(specs)} runs, {len(specs) - len(todo)} already done, {len(todo)} to do on {args.workers} workers",
            flush=True,
        )
        if args.population:
            run_all(populations_of(todo), args.workers, run_batch)
        else:
            run_all(todo, args.workers, functools.partial(run_one, resume=not args.restart))
    groups = []
    for variant in args.variants:
        for hparams in args.hparams:
            root = Path(args.out) / variant / hparams
            group = [spec for spec in specs if spec.variant == variant and spec.hparams == hparams]
            env_id = env_id_of(variant)
            print(f"\n## {variant}{f' ({env_id})' if env_id != variant else ''}, {hparams} hyperparameters\n")
            print(aggregate(group, root, args.target))
            print(f"\nTables and figures in {root}")
            groups.append((env_id, hparams, root))
    if args.summary is not None:
        print(f"\nSummary over the tasks in {write_summary(groups, args.summary)}")


def populations_of(todo: list[RunSpec]) -> list[list[RunSpec]]:
    """The runs grouped for ``--population``: a value learner's seeds of one variant and hyperparameter set
    together, every other run alone."""
    groups: dict[tuple, list[RunSpec]] = {}
    for spec in todo:
        alone = not is_trained(spec.learner) or spec.learner in PPO_LEARNERS
        key = (spec.seed,) if alone else ()
        groups.setdefault((spec.learner, spec.variant, spec.hparams, *key), []).append(spec)
    return list(groups.values())


def run_batch(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """A group of :func:`populations_of`: one population, or one run alone."""
    return run_population(specs) if len(specs) > 1 else [run_one(specs[0])]


def _exit_with(parent_pid: int) -> None:
    """Worker initialiser: exit as soon as the process that started the pool is gone (even after kill -9)."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def worker_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """Spawned worker processes that die with this one."""
    context = multiprocessing.get_context("spawn")
    return concurrent.futures.ProcessPoolExecutor(workers, mp_context=context, initializer=_exit_with, initargs=(os.getpid(),))


def run_all(todo: list, workers: int, run: Callable[[Any], Any] = run_one) -> None:
    """Run the items ``todo`` (specs, or lists of specs that ``run`` returns a list of summaries for) with
    ``run`` on ``workers`` processes, a line per finished run."""
    from tqdm import tqdm

    if not todo:
        return
    with worker_pool(workers) as pool, tqdm(total=len(todo), unit="run") as bar:
        futures = {pool.submit(run, item): item for item in todo}
        for future in concurrent.futures.as_completed(futures):
            item, result = futures[future], future.result()
            for spec, summary in zip(item, result) if isinstance(item, list) else [(item, result)]:
                collisions = summary.get("collisions_per_episode")
                extra = "" if collisions is None else f", collisions {collisions:.2f}"
                bar.write(f"{spec.path}: return {summary['return_mean']:.2f}{extra}, {summary['wall_time_s']:.0f} s")
            bar.update()


if __name__ == "__main__":
    main(sys.argv[1:])
