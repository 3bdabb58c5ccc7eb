"""``python -m sb3_gaxnet.reproduce`` (``make reproduce``): every learner x seeds, then tables and figures.

The budget counts training iterations of one episode each (the paper: 5 000). Each run
(:mod:`sb3_gaxnet.reproduce.runs`) goes to ``<out>/<variant>/<hparams>/<learner>/seed_<k>/``. A
finished run with the same identity is not redone; a finished run with another identity is refused
with the differences named (``--force`` reruns it); an unfinished one restarts from scratch. Runs
execute in parallel worker processes, one torch thread each; the workers exit when the main
process dies. Then ``results.md``, ``results.csv``, ``paper_comparison.md`` and ``figures/``
(:mod:`sb3_gaxnet.reproduce.reports`) are written from exactly the runs asked for.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_gaxnet.reproduce.runs import (
    HPARAMS,
    LEARNERS,
    PPO_LEARNERS,
    REFERENCES,
    SMOKE_OVERRIDES,
    VARIANTS,
    RunSpec,
    check_done,
    run_one,
    run_population,
)

DEFAULT_OUT = "benchmark_runs"
SMOKE_OUT = DEFAULT_OUT + "_smoke"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_gaxnet.reproduce", description=__doc__.split("\n\n")[0])
    parser.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=LEARNERS)
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["paper"],
        choices=list(VARIANTS),
        help="task variants (paper: UAVURLLC-v0; the others are beyond the paper)",
    )
    parser.add_argument(
        "--hparams",
        nargs="+",
        default=["paper"],
        choices=list(HPARAMS),
        help="paper: zoo_configs/<algo>.yml (Table I); fast: <algo>_fast.yml (tuned by hand on seed 0); "
        "tuned: <algo>_tuned.yml (the recommended configurations, tuned on seeds 0 to 2)",
    )
    parser.add_argument("--episodes", type=int, default=5000, help="training iterations of one episode (paper: 5000)")
    parser.add_argument("--eval-every", type=int, default=100, help="iterations between greedy evaluations")
    parser.add_argument(
        "--population",
        action="store_true",
        help="train the seeds of each value learner as one sb3_gaxnet.Population (same results, one process each)",
    )
    add_run_arguments(parser, DEFAULT_OUT, eval_episodes=20)
    smoke = {"seeds": 2, "episodes": 20, "eval_every": 10, "eval_episodes": 4, "final_episodes": 4}
    return finish_run_arguments(parser, parser.parse_args(argv), DEFAULT_OUT, smoke)


def add_run_arguments(parser: argparse.ArgumentParser, default_out: str, eval_episodes: int) -> None:
    """The arguments every benchmark command shares: seeds, evaluation sizes, workers, output, resuming."""
    parser.add_argument("--seeds", type=int, default=5, help="how many seeds: first-seed .. first-seed + n - 1")
    parser.add_argument("--first-seed", type=int, default=0, help="the first seed (10 for the held-out seeds 10 to 14)")
    parser.add_argument("--eval-episodes", type=int, default=eval_episodes, help="episodes per evaluation during training")
    parser.add_argument("--final-episodes", type=int, default=100, help="episodes of the final evaluation")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="parallel processes")
    parser.add_argument("--out", help=f"output folder (default: {default_out}, or {default_out}_smoke with --smoke)")
    parser.add_argument("--aggregate-only", action="store_true", help="only rebuild tables and figures")
    parser.add_argument("--force", action="store_true", help="rerun finished runs whose settings differ")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget to check the pipeline (2 seeds)")


def finish_run_arguments(
    parser: argparse.ArgumentParser, args: argparse.Namespace, default_out: str, smoke: dict[str, int]
) -> argparse.Namespace:
    """Apply ``--smoke`` (the budget ``smoke``, output ``<default_out>_smoke``) and the default ``--out``,
    then exit with a usage error naming the first count out of range; returns ``args``."""
    if args.smoke:
        for name, value in smoke.items():
            setattr(args, name, value)
    args.out = args.out or (f"{default_out}_smoke" if args.smoke else default_out)
    if args.first_seed < 0:
        parser.error(f"--first-seed must be >= 0, got {args.first_seed}")
    for name in (*smoke, "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return args


def specs_of(args: argparse.Namespace) -> list[RunSpec]:
    """The runs the arguments ask for."""
    return [
        RunSpec(
            learner,
            variant,
            seed,
            args.episodes,
            args.eval_every,
            args.eval_episodes,
            args.final_episodes,
            args.out,
            hparams,
            SMOKE_OVERRIDES.get(learner, ()) if args.smoke else (),
        )
        for variant in args.variants
        for hparams in args.hparams
        for seed in range(args.first_seed, args.first_seed + args.seeds)
        for learner in args.learners
    ]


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


def main(argv: list[str] | None = None) -> None:
    from sb3_gaxnet.reproduce.reports import aggregate

    args = parse_args(argv)
    specs = specs_of(args)
    if not args.aggregate_only:
        todo = todo_of(specs, args.force)
        print(
            f"{len(specs)} runs, {len(specs) - len(todo)} already done, {len(todo)} to do on {args.workers} workers",
            flush=True,
        )
        if args.population:
            run_all(populations_of(todo), args.workers, run_batch)
        else:
            run_all(todo, args.workers)
    for variant in args.variants:
        for hparams in args.hparams:
            root = Path(args.out) / variant / hparams
            group = [spec for spec in specs if spec.variant == variant and spec.hparams == hparams]
            print(f"\n## {variant} ({VARIANTS[variant]}), {hparams} hyperparameters\n")
            print(aggregate(group, root))
            print(f"\nTables and figures in {root}")


def populations_of(todo: list[RunSpec]) -> list[list[RunSpec]]:
    """The runs grouped for ``--population``: a value learner's seeds of one variant and hyperparameter set
    together, every other run alone."""
    groups: dict[tuple, list[RunSpec]] = {}
    for spec in todo:
        alone = spec.learner in (*REFERENCES, *PPO_LEARNERS)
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
