"""One configuration trained on several seeds, as a tuning trial trains it (:mod:`sb3_gaxnet.tune`), on any task
of :mod:`sb3_gaxnet.tasks`: each seed's final greedy return, and its training seconds to a target return."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, NamedTuple

from sb3_gaxnet.reproduce.learners import PPO_LEARNERS, build_learner, build_population, entries_per_copy, value_actor
from sb3_gaxnet.reproduce.periodic import PeriodicEvaluation, TrainingClock
from sb3_gaxnet.reproduce.runs import EVAL_SEED, FINAL_SEED
from sb3_gaxnet.tasks import get_task


@dataclasses.dataclass(frozen=True)
class Budget:
    """What one trial spends, and what it measures.

    :param seeds: the seeds of its runs (the tuning seeds 0, 1, 2)
    :param train: each run's training budget, in its task's unit (UAV: episodes; MPE, LBF: joint env steps)
    :param eval_every: training episodes or steps between evaluations (reported to the pruner)
    :param eval_episodes: episodes of each evaluation during training
    :param final_episodes: episodes of the final evaluation
    :param env_id: the task
    :param target: the return whose first reach by an evaluation is timed (None: not timed)
    """

    seeds: tuple[int, ...] = (0, 1, 2)
    train: int = 2500
    eval_every: int = 500
    eval_episodes: int = 20
    final_episodes: int = 100
    env_id: str = "UAVURLLC-v0"
    target: float | None = None

    @property
    def reports_per_seed(self) -> int:
        """The evaluations of a seed reported to the pruner: those before the end of its run."""
        return math.ceil(self.train / self.eval_every) - 1


class SeedResult(NamedTuple):
    """A seed's run: its final greedy return, its training seconds (evaluations excluded, one torch thread), and
    the training seconds until an evaluation first reached the target (None: never, or no target)."""

    final: float
    seconds: float
    seconds_to_target: float | None


def train_seeds(
    learner: str,
    params: dict[str, Any],
    budget: Budget,
    report: Callable[[int, float], None] | None = None,
    population: bool = False,
) -> list[SeedResult]:
    """Train one configuration on every seed of ``budget``, one after the other. Each seed's run is the one
    ``python -m sb3_gaxnet.reproduce`` would train (one ``learn`` call over the whole budget, so that every
    schedule runs over it), paused for evaluations.

    :param params: Zoo-style hyperparameters with the policy
    :param report: called as ``report(step, return)`` after every ``eval_every`` of a seed with that seed's mean
        greedy evaluation return; seed i's k-th evaluation is step ``i * C + k - 1`` (C evaluations per seed),
        so that a pruner compares like with like across trials (it may raise ``optuna.TrialPruned``)
    :param population: train the seeds at once, as one :class:`~sb3_gaxnet.Population` (value learners only):
        the same runs and steps, reported in the order the seeds reach them, the training seconds shared
    """
    import torch

    if population and learner in PPO_LEARNERS:
        raise ValueError(f"a population trains a value learner (gaxnet, attention, qmix), not {learner!r}")
    torch.set_num_threads(1)
    task = get_task(budget.env_id)
    config = task.make_config(params.get("env_kwargs") or {})
    per_seed = budget.reports_per_seed

    def evaluations(i: int, model, actor, entries: int, clock: TrainingClock | None = None) -> PeriodicEvaluation:
        reached: list[float] = []

        def evaluation(progress: int) -> None:
            k, seconds = progress // budget.eval_every, callback.clock.seconds
            reports = report is not None and 1 <= k <= per_seed
            if not reports and (budget.target is None or reached):
                return
            mean = float(task.evaluate(actor(model), budget.eval_episodes, EVAL_SEED, config).returns.mean())
            if budget.target is not None and not reached and mean >= budget.target:
                reached.append(seconds)
            if reports:
                report(i * per_seed + k - 1, mean)

        callback = PeriodicEvaluation(budget.eval_every, budget.train, entries, evaluation, unit=task.unit, clock=clock)
        callback.reached = reached
        return callback

    def result(model, actor, callback: PeriodicEvaluation) -> SeedResult:
        final = float(task.evaluate(actor(model), budget.final_episodes, FINAL_SEED, config).returns.mean())
        return SeedResult(final, callback.clock.seconds, callback.reached[0] if callback.reached else None)

    if population:
        replicas = build_population(params, list(budget.seeds), config, env_id=budget.env_id)
        clock = TrainingClock(share=len(budget.seeds))
        callbacks = [evaluations(i, model, value_actor, 1, clock) for i, model in enumerate(replicas.models)]
        replicas.learn(task.joint_steps(budget.train, config), callback=callbacks)
        return [result(model, value_actor, callback) for model, callback in zip(replicas.models, callbacks)]
    results = []
    for i, seed in enumerate(budget.seeds):
        model, actor = build_learner(learner, params, seed, config, env_id=budget.env_id)
        entries = entries_per_copy(model, params)
        callback = evaluations(i, model, actor, entries)
        model.learn(task.joint_steps(budget.train, config) * entries, callback=callback)
        results.append(result(model, actor, callback))
    return results
