"""Figures of the paper's evaluation (its section IV), from :class:`~sb3_gaxnet.evaluation.EvaluationResult`\\ s.

Figures are PNGs drawn with :class:`matplotlib.figure.Figure` on the Agg canvas (pyplot's global
state is never touched), at 100 dpi:

* :func:`plot_learning_curves`: greedy-evaluation return over training, mean over seeds with a 95%
  bootstrap band, and reference lines (greedy, random);
* :func:`plot_trajectories`: one evaluation episode per learner (:func:`uav_urllc.rendering.plot_trajectories`);
* :func:`plot_urllc_per_slot`: latency and error rate of the served user per slot;
* :func:`plot_attention`: the weighted attention graphs A (w) and Abar (wbar) with their asymmetry.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sb3_gaxnet.evaluation import EvaluationResult, attention_symmetry, pairwise_matrix
from sb3_gaxnet.reproduce.statistics import bootstrap_ci
from uav_urllc.rendering import plot_trajectories as _plot_episode

DPI = 100
_COLOURS = matplotlib.colormaps["tab10"].colors
_REFERENCE_COLOURS = ("0.25", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")

PathLike = str | os.PathLike


# -------------------------------------------------------------------------------------------------------------- figures


def _new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: PathLike) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")


def _check_results(results: Mapping[str, EvaluationResult]) -> None:
    if not results:
        raise ValueError("results is empty; expected a mapping from learner name to EvaluationResult")
    for name, result in results.items():
        if not isinstance(result, EvaluationResult):
            raise TypeError(f"results[{name!r}] must be an EvaluationResult, got {type(result).__name__}")


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def plot_learning_curves(
    curves: Mapping[str, tuple[Sequence[float] | np.ndarray, np.ndarray]],
    references: Mapping[str, float],
    path: PathLike,
    xlabel: str = "training iteration (episodes)",
    ylabel: str = "team return",
    value_format: str = "{:.1f}",
) -> Figure:
    """Learning curves: per learner, the mean over seeds of the greedy-evaluation return at each
    evaluation point, with a 95% percentile-bootstrap band of the mean (where two or more seeds have
    a value there), and reference returns as dashed horizontal lines.

    :param curves: learner name -> ``(x, y)`` with ``x`` of shape (K,) and ``y`` of shape (S, K) (S
        seeds; a 1-D ``y`` of shape (K,) is one seed); NaN in ``y`` marks a missing evaluation
    :param references: name (e.g. ``"greedy"``, ``"random"``) -> return
    :param path: PNG file to write
    :param xlabel: x-axis label
    :param ylabel: y-axis label
    :param value_format: how the legend writes a reference's return (``str.format``, e.g. ``"{:.3f}"``)
    :return: the figure
    """
    if not curves:
        raise ValueError("curves is empty; expected a mapping from learner name to (x, y)")
    checked = {}
    for name, curve in curves.items():
        if not isinstance(curve, Sequence | np.ndarray) or len(curve) != 2:
            raise ValueError(f"curves[{name!r}] must be a pair (x, y), got {type(curve).__name__}")
        x, y = np.asarray(curve[0], dtype=np.float64), np.asarray(curve[1], dtype=np.float64)
        if y.ndim == 1:
            y = y[None, :]
        if x.ndim != 1 or y.ndim != 2 or y.shape[1] != x.shape[0] or y.shape[0] < 1:
            x_desc = f"of length {x.shape[0]}" if x.ndim == 1 else f"of shape {x.shape}"
            raise ValueError(
                f"curves[{name!r}] has x {x_desc} but y of shape {np.shape(curve[1])}; expected y of shape (S, K)"
            )
        checked[name] = (x, y)
    for name, value in references.items():
        if not isinstance(value, int | float | np.number) or not math.isfinite(value):
            raise ValueError(f"references[{name!r}] must be a finite number, got {value!r}")

    fig = _new_figure((7.5, 4.5))
    ax = fig.add_subplot()
    for i, (name, (x, y)) in enumerate(checked.items()):
        colour = _COLOURS[i % len(_COLOURS)]
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Mean of empty slice", RuntimeWarning)
            mean = np.nanmean(y, axis=0)
        ax.plot(x, mean, color=colour, lw=2, label=f"{name} ({_seeds(y.shape[0])})")
        if y.shape[0] > 1:
            band = np.array([bootstrap_ci(y[:, k], statistic=np.mean, seed=k)[1:] for k in range(x.shape[0])])
            enough = (~np.isnan(y)).sum(axis=0) >= 2
            ax.fill_between(x, band[:, 0], band[:, 1], where=enough, color=colour, alpha=0.2, lw=0)
    for i, (name, value) in enumerate(references.items()):
        colour = _REFERENCE_COLOURS[i % len(_REFERENCE_COLOURS)]
        ax.axhline(float(value), ls="--", lw=1.5, color=colour, label=f"{name} ({value_format.format(float(value))})")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    bands = " (band: 95% bootstrap CI of the mean over seeds)" if any(y.shape[0] > 1 for _, y in checked.values()) else ""
    ax.set_title(f"Greedy-evaluation return, mean over seeds{bands}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    _save(fig, path)
    return fig


def plot_trajectories(results: Mapping[str, EvaluationResult], path: PathLike, episode: int = 0) -> Figure:
    """UAV and target trajectories of one evaluation episode, one panel per learner (drawn by
    :func:`uav_urllc.rendering.plot_trajectories`). Evaluation episode ``i`` has the same seed for
    every learner, so the panels start from the same scene.

    :param results: learner name -> its evaluation
    :param path: PNG file to write
    :param episode: index of the evaluation episode
    :return: the figure
    """
    _check_results(results)
    for name, result in results.items():
        n_episodes = result.positions.shape[0]
        if not -n_episodes <= episode < n_episodes:
            raise ValueError(f"episode {episode} is out of range for results[{name!r}] with {n_episodes} episodes")
    n = len(results)
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    fig = _new_figure((4.2 * ncols, 4.4 * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, (name, result) in zip(axes, results.items()):
        title = f"{name}: return {result.returns[episode]:.1f}, {int(result.collisions[episode].sum())} collisions"
        _plot_episode(result.positions[episode], result.target[episode], result.config, ax=ax, title=title)
        ax.tick_params(labelsize=7)
    for ax in axes[n:]:
        ax.set_axis_off()
    fig.suptitle(f"Trajectories of evaluation episode {episode} (o: start, triangle: end, dashed: ground user)", fontsize=10)
    _save(fig, path)
    return fig


def _shared_config_value(results: Mapping[str, EvaluationResult], field: str) -> float:
    values = {name: getattr(result.config, field) for name, result in results.items()}
    if len(set(values.values())) > 1:
        raise ValueError(f"results disagree on config.{field}: {values}; plot them in separate figures")
    return next(iter(values.values()))


def plot_urllc_per_slot(results: Mapping[str, EvaluationResult], path: PathLike) -> Figure:
    """URLLC of the served user per slot: (a) the mean latency over episodes (infeasible slots, with
    ``inf`` latency, counted at the cap ``max_channel_uses / bandwidth_hz``) against the latency
    budget; (b) the median over episodes of log10 of the error rate at the latency budget against the
    target error rate, on a symlog axis (linear in [-10, 0], logarithmic below) so that the target
    (-7) and very small error rates (log10 down to -10^4) both stay readable.

    :param results: learner name -> its evaluation (all with the same budget and target)
    :param path: PNG file to write
    :return: the figure
    """
    _check_results(results)
    budget_s = _shared_config_value(results, "latency_budget_s")
    target = _shared_config_value(results, "target_error_rate")
    caps_us = {result.config.max_channel_uses / result.config.bandwidth_hz * 1e6 for result in results.values()}

    fig = _new_figure((12.0, 4.5))
    ax_lat, ax_err = fig.subplots(1, 2)
    for i, (name, result) in enumerate(results.items()):
        colour = _COLOURS[i % len(_COLOURS)]
        cap_s = result.config.max_channel_uses / result.config.bandwidth_hz
        slots = np.arange(1, result.latency_s.shape[1] + 1)
        latency_us = np.minimum(result.latency_s, cap_s).mean(axis=0) * 1e6
        ax_lat.plot(slots, latency_us, marker="o", ms=3, color=colour, label=name)
        log_error = np.median(result.log10_error_rate, axis=0)
        ax_err.plot(slots, log_error, marker="o", ms=3, color=colour, label=name)
    ax_lat.axhline(budget_s * 1e6, ls="--", color="tab:red", label=f"latency budget ({budget_s * 1e6:g} µs)")
    for cap_us in sorted(caps_us):
        ax_lat.axhline(cap_us, ls=":", color="0.4", label=f"cap, infeasible ({cap_us:g} µs)")
    ax_lat.set_yscale("log")
    ax_lat.set_xlabel("slot")
    ax_lat.set_ylabel("latency of the served user (µs)")
    ax_lat.set_title("(a) mean latency over episodes (inf counted at the cap)", fontsize=10)
    ax_err.axhline(math.log10(target), ls="--", color="tab:red", label=f"target error rate ({target:g})")
    ax_err.set_yscale("symlog", linthresh=10.0)
    ax_err.set_ylim(top=1.0)  # log10 of a probability is <= 0
    ax_err.set_xlabel("slot")
    ax_err.set_ylabel(f"log10 error rate at the {budget_s * 1e6:g} µs budget\n(symlog axis: linear in [-10, 0])")
    ax_err.set_title("(b) median over episodes of log10 error rate (lower is better)", fontsize=10)
    for ax in (ax_lat, ax_err):
        ax.grid(alpha=0.3, which="both")
        ax.set_xticks(np.arange(1, max(r.latency_s.shape[1] for r in results.values()) + 1, 2))
        ax.legend(fontsize=8, loc="best")
    _save(fig, path)
    return fig


def _mean_graph(weights: np.ndarray, observable: np.ndarray) -> np.ndarray:
    """(N, N) mean over the leading axes of A[n, m], counting only the slots where m is observable to
    n; NaN where a pair is never observable, and on the diagonal."""
    a = pairwise_matrix(np.asarray(weights, dtype=np.float64)).reshape(-1, weights.shape[-2], weights.shape[-2])
    seen = (pairwise_matrix(np.asarray(observable, dtype=np.float64)) > 0).reshape(a.shape)
    count = seen.sum(axis=0)
    total = np.where(seen, a, 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        graph = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    np.fill_diagonal(graph, np.nan)
    return graph


def plot_attention(
    results: Mapping[str, EvaluationResult],
    path: PathLike,
    episode: int | None = None,
    slot: int | None = None,
) -> Figure:
    """Heatmaps of the weighted attention graphs of the learners that have attention: A[n, m] = w,
    the weight UAV n gives UAV m, and Abar[n, m] = wbar, the exchanged semantic representation (only
    when it differs from w, i.e. with exchange). Each cell is the mean of the weight over the selected
    slots in which m is observable to n (blank where never observable). Each panel is annotated with
    the paper's asymmetry measures from :func:`attention_symmetry` over all episodes and slots (as in
    :meth:`EvaluationResult.summary`), whatever the selection. The colour scale is shared.

    :param results: learner name -> its evaluation; those without attention are skipped
    :param path: PNG file to write
    :param episode: average over this evaluation episode only (default: all episodes)
    :param slot: average over this slot (0-based) only (default: all slots)
    :return: the figure
    """
    _check_results(results)
    with_attention = {name: result for name, result in results.items() if result.attention is not None}
    if not with_attention:
        raise ValueError(f"none of the results {sorted(results)} has attention weights (an attention policy's evaluation)")
    panels = []  # (title, graph, symmetry)
    for name, result in with_attention.items():
        n_episodes, n_slots = result.attention.shape[:2]
        if episode is not None and not -n_episodes <= episode < n_episodes:
            raise ValueError(f"episode {episode} is out of range for results[{name!r}] with {n_episodes} episodes")
        if slot is not None and not -n_slots <= slot < n_slots:
            raise ValueError(f"slot {slot} is out of range for results[{name!r}] with {n_slots} slots")
        observable = result.observable[:, :-1]
        pick_e = slice(None) if episode is None else slice(episode % n_episodes, episode % n_episodes + 1)
        pick_t = slice(None) if slot is None else slice(slot % n_slots, slot % n_slots + 1)
        layers = [("w (attention)", result.attention)]
        if result.sr is not None and not np.array_equal(result.sr, result.attention):
            layers.append(("wbar (exchanged SR)", result.sr))
        for label, weights in layers:
            graph = _mean_graph(weights[pick_e, pick_t], observable[pick_e, pick_t])
            panels.append((f"{name}: {label}", graph, attention_symmetry(weights, observable)))

    finite = np.concatenate([graph[np.isfinite(graph)] for _, graph, _ in panels])
    vmin = min(0.0, float(finite.min())) if finite.size else 0.0
    vmax = float(finite.max()) if finite.size and finite.max() > vmin else vmin + 1.0
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.88")

    fig = _new_figure((3.6 * len(panels) + 1.2, 4.8))
    axes = fig.subplots(1, len(panels), squeeze=False).ravel()
    image = None
    for ax, (title, graph, symmetry) in zip(axes, panels):
        n = graph.shape[0]
        image = ax.imshow(np.ma.masked_invalid(graph), cmap=cmap, vmin=vmin, vmax=vmax)
        for row in range(n):
            for col in range(n):
                value = graph[row, col]
                if np.isfinite(value):
                    light = (value - vmin) / (vmax - vmin) > 0.6
                    ax.text(
                        col, row, f"{value:.2f}", ha="center", va="center", fontsize=8, color="black" if light else "white"
                    )
        ax.set_xticks(range(n))
        ax.set_yticks(range(n))
        ax.set_xlabel("UAV m (receives the weight)", fontsize=8)
        ax.set_ylabel("UAV n (gives the weight)", fontsize=8)
        ax.set_title(
            f"{title}\nasymmetry MSE {symmetry['asymmetry_mse']:.4f}, max {symmetry['asymmetry_max']:.3f}", fontsize=9
        )
    fig.colorbar(image, ax=axes.tolist(), shrink=0.8, label="weight")
    where = ("all episodes" if episode is None else f"episode {episode}") + (
        ", all slots" if slot is None else f", slot {slot}"
    )
    fig.suptitle(
        f"Attention graphs A[n, m]: mean over {where} where m is observable to n (grey: never)\n"
        "asymmetry |A - A^T| over all episodes and slots, observable pairs",
        fontsize=9,
    )
    _save(fig, path)
    return fig
