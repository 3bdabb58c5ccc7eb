"""Evaluations at fixed points of training, and the training seconds between them.

:class:`PeriodicEvaluation` calls an evaluation every so many episodes or joint env steps (the benchmark's runs,
:mod:`sb3_gaxnet.reproduce.runs`, and the tuner's, :mod:`sb3_gaxnet.reproduce.seeds`); :class:`TrainingClock`
counts the training seconds without the evaluations' time.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback


class TrainingClock:
    """Training seconds: the wall time since the first :meth:`start`, less the time spent inside
    :meth:`paused`, divided by ``share`` (the replicas of a population, which train at once and share one clock)."""

    def __init__(self, share: int = 1) -> None:
        self.share = share
        self._started: float | None = None
        self._paused = 0.0
        self._before = 0.0

    def resume_from(self, seconds: float) -> None:
        """Count on from ``seconds`` (the training seconds of a run's earlier parts)."""
        self._before = seconds

    def start(self) -> None:
        if self._started is None:
            self._started = time.perf_counter()

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        begin = time.perf_counter()
        try:
            yield
        finally:
            self._paused += time.perf_counter() - begin

    @property
    def seconds(self) -> float:
        return self._before + (time.perf_counter() - self._started - self._paused) / self.share


class PeriodicEvaluation(BaseCallback):
    """Calls ``evaluation(progress)`` each time the training progress passes a multiple of ``every`` and
    when it reaches ``budget``, and once at the start if ``at_start``; ``progress`` counts ``unit``:

    * ``"episodes"``: training episodes completed (an episode counts when it ends in a VecEnv entry,
      divided by ``agents_per_entry``: PPO's VecEnv has one entry per agent);
    * ``"steps"``: joint env steps, SB3's ``num_timesteps`` divided by ``agents_per_entry``.

    Whatever the unit, :attr:`episodes` and :attr:`steps` count both, and :attr:`clock` the training
    seconds, without the time spent in evaluations (a population's callbacks may share one clock).
    """

    def __init__(
        self,
        every: int,
        budget: int,
        agents_per_entry: int,
        evaluation: Callable[[int], None],
        at_start: bool = False,
        unit: str = "episodes",
        clock: TrainingClock | None = None,
    ) -> None:
        super().__init__()
        self.every, self.budget, self.agents_per_entry = every, budget, agents_per_entry
        self.evaluation, self.at_start, self.unit = evaluation, at_start, unit
        self.clock = TrainingClock() if clock is None else clock
        self.episodes, self.last, self.evaluated = 0, 0, -1

    @property
    def steps(self) -> int:
        return self.num_timesteps // self.agents_per_entry

    @property
    def progress(self) -> int:
        return self.episodes if self.unit == "episodes" else self.steps

    def _evaluate(self) -> None:
        self.evaluated = self.progress
        with self.clock.paused():
            self.evaluation(self.progress)

    def _on_training_start(self) -> None:
        self.clock.start()
        self.last = self.progress
        if self.at_start:
            self._evaluate()

    def _on_step(self) -> bool:
        self.episodes += int(np.sum(self.locals["dones"])) // self.agents_per_entry
        before, now = self.last, self.progress
        self.last = now
        # once per period, and once on reaching the budget: an algorithm may step on past it (PPO ends its rollout)
        if (now // self.every > before // self.every or before < self.budget <= now) and self.evaluated != now:
            self._evaluate()
        return True
