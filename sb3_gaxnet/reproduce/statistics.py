"""Statistics over seeds, as rliable recommends (Agarwal et al., 2021, https://arxiv.org/abs/2108.13264).

* :func:`iqm`: the interquartile mean;
* :func:`bootstrap_ci`: a point estimate with a percentile-bootstrap confidence interval that
  resamples the seeds (``scipy.stats.bootstrap``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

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
