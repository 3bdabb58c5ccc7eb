"""Statistics over seeds, as rliable recommends (Agarwal et al., 2021, https://arxiv.org/abs/2108.13264).

* :func:`iqm`: the interquartile mean;
* :func:`bootstrap_ci`: a point estimate with a percentile-bootstrap confidence interval that
  resamples the seeds (``scipy.stats.bootstrap``);
* :func:`first_reach`, :func:`settling_index` and :func:`time_to_target`: from one run's learning curve,
  when it first reaches a threshold and when it settles within a tolerance of its final level.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy import stats


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the values left after dropping the lowest and highest quarter
    (``scipy.stats.trim_mean(values, 0.25)``, as in rliable).

    :param values: one number per seed (any shape; flattened)
    :return: the IQM; NaN if ``values`` is empty or holds a NaN
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size == 0 or np.isnan(values).any():
        return float("nan")
    return float(stats.trim_mean(values, 0.25))


def _vectorised(statistic: Callable[[np.ndarray], float]) -> Callable[..., np.ndarray] | None:
    """The statistic with an ``axis`` argument, for the statistics known here (faster resampling)."""
    if statistic is iqm:
        return lambda samples, axis: stats.trim_mean(samples, 0.25, axis=axis)
    if statistic in (np.mean, np.nanmean):
        return lambda samples, axis: samples.mean(axis=axis)
    if statistic in (np.median, np.nanmedian):
        return lambda samples, axis: np.median(samples, axis=axis)
    return None


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[[np.ndarray], float] = iqm,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Point estimate and percentile-bootstrap confidence interval of ``statistic`` over seeds.

    The seeds are resampled with replacement ``n_resamples`` times (``scipy.stats.bootstrap``,
    ``method="percentile"``); the interval is the ``(1 - confidence) / 2`` and
    ``(1 + confidence) / 2`` quantiles of the resampled statistic. NaN values are dropped first.

    :param values: one number per seed (any shape; flattened)
    :param statistic: maps a 1-D array to a number (default: :func:`iqm`; ``np.mean`` for the mean)
    :param confidence: coverage of the interval, in (0, 1)
    :param n_resamples: bootstrap resamples, >= 1
    :param seed: seed of the resampling (the result is deterministic given it)
    :return: ``(point, low, high)``; ``(v, v, v)`` when every value is the same, three NaNs if no value is left
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if int(n_resamples) != n_resamples or n_resamples < 1:
        raise ValueError(f"n_resamples must be an integer >= 1, got {n_resamples}")
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[~np.isnan(values)]
    if values.size == 0:
        return (float("nan"),) * 3
    point = float(statistic(values))
    if np.all(values == values[0]):  # every resample is the same: no spread to estimate
        return point, point, point
    fast = _vectorised(statistic)
    result = stats.bootstrap(
        (values,),
        fast if fast is not None else statistic,
        vectorized=fast is not None,
        n_resamples=int(n_resamples),
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def first_reach(curve: Sequence[float] | np.ndarray, threshold: float) -> int | None:
    """The index of the first evaluation of a learning curve at or above ``threshold``.

    :param curve: one run's mean greedy-evaluation return at each evaluation point, in order
    :param threshold: the return to reach
    :return: the index, None if the curve never reaches it
    """
    hits = np.flatnonzero(np.asarray(curve, dtype=np.float64) >= threshold)
    return int(hits[0]) if hits.size else None


def settling_index(curve: Sequence[float] | np.ndarray, tolerance: float) -> int | None:
    """The index of the first evaluation from which a learning curve stays within ``tolerance`` of its
    final level (its last evaluation).

    :param curve: one run's mean greedy-evaluation return at each evaluation point, in order
    :param tolerance: how far from the final level the curve may be, in return units (the benchmark uses its
        task's :attr:`~sb3_gaxnet.tasks.Task.settle_tolerance`)
    :return: the index (the last one if the curve only settles there), None for an empty curve
    """
    curve = np.asarray(curve, dtype=np.float64)
    if curve.size == 0:
        return None
    outside = np.flatnonzero(np.abs(curve - curve[-1]) > tolerance)
    return int(outside[-1]) + 1 if outside.size else 0


def time_to_target(
    curve: Sequence[float] | np.ndarray,
    axes: Mapping[str, Sequence[float] | np.ndarray | None],
    threshold: float | None,
    tolerance: float,
) -> dict[str, float]:
    """How much training a run took to reach ``threshold`` and to settle at its final level, in every unit
    of ``axes``.

    :param curve: one run's mean greedy-evaluation return at each evaluation point (K values)
    :param axes: unit name -> the training spent at each evaluation point (K values, e.g. ``episodes``,
        ``timesteps``, ``seconds``), None where the run did not record it
    :param threshold: the return to reach (None: no threshold)
    :param tolerance: see :func:`settling_index`
    :return: ``{unit}_to_target`` (at :func:`first_reach`) and ``{unit}_to_settle`` (at :func:`settling_index`)
        for every unit; NaN where the curve never reaches the threshold, there is none, or the unit is None
    """
    reached = None if threshold is None else first_reach(curve, threshold)
    settled = settling_index(curve, tolerance)
    out = {}
    for name, index in (("target", reached), ("settle", settled)):
        for unit, values in axes.items():
            out[f"{unit}_to_{name}"] = float("nan") if values is None or index is None else float(values[index])
    return out
