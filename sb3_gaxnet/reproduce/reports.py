"""Tables of ``python -m sb3_gaxnet.reproduce``: results per learner, and the paper's claims beside the measurements.

* :func:`aggregate` reads the summaries and evaluations of exactly the runs it is given and writes
  ``results.md``, ``results.csv``, ``paper_comparison.md`` and the figures of one variant and setting;
* :func:`results_table` (Markdown) and :func:`write_csv`, where a value may be a number or a
  ``(point, low, high)`` interval; :func:`format_interval` formats one interval.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_gaxnet.reproduce import figures
from sb3_gaxnet.reproduce.figures import PathLike
from sb3_gaxnet.reproduce.runs import LABELS, REFERENCES, RunSpec, env_kwargs
from sb3_gaxnet.reproduce.statistics import bootstrap_ci
from uav_urllc import UAVURLLCConfig

#: Summary key -> row key of the results tables.
SUMMARY_COLUMNS = {
    "return_mean": "return",
    "collisions_per_episode": "collisions",
    "time_in_range_frac": "in_range",
    "agent_arrival_slot": "arrival",
    "agent_arrival_slot_last": "last_arrival",
    "agent_slots_out_after_arrival": "out_after_arrival",
    "approach_detour_m": "detour_m",
    "approach_detour_m_worst": "worst_detour_m",
    "latency_mean_capped_us": "latency_us",
    "latency_mean_capped_us_after_arrival": "latency_after_arrival_us",
    "reliability_ok_frac": "reliability",
    "sr_asymmetry_mse": "sr_asymmetry_mse",
    "attention_asymmetry_mse": "attention_asymmetry_mse",
    "wall_time_s": "wall_time_s",
}
#: Columns of ``results.md``: (row key, header, format).
TABLE_COLUMNS = [
    ("learner", "learner", "{}"),
    ("seeds", "seeds", "{}"),
    ("return", "final return", "{:.1f}"),
    ("best_eval", "best evaluation", "{:.1f}"),
    ("last5_eval", "mean of last 5 evaluations", "{:.1f}"),
    ("collisions", "collisions / episode", "{:.2f}"),
    ("in_range", "slots in range", "{:.2f}"),
    ("arrival", "UAV arrival slot", "{:.1f}"),
    ("last_arrival", "last UAV's arrival slot", "{:.1f}"),
    ("out_after_arrival", "slots out of range after arrival / UAV", "{:.2f}"),
    ("detour_m", "approach detour / UAV [m]", "{:.0f}"),
    ("worst_detour_m", "worst UAV's detour [m]", "{:.0f}"),
    ("latency_us", "mean latency [us]", "{:.0f}"),
    ("latency_after_arrival_us", "latency after arrival [us]", "{:.1f}"),
    ("reliability", "slots at 1e-7", "{:.2f}"),
    ("wall_time_s", "wall time [s]", "{:.0f}"),
]


def _is_interval(value: Any) -> bool:
    return isinstance(value, tuple | list) and len(value) == 3


def _format_number(value: Any, fmt: str) -> str:
    if isinstance(value, int | float | np.number) and not isinstance(value, bool | np.bool_):
        return "n/a" if math.isnan(float(value)) else fmt.format(value)
    return str(value)


def _cell(value: Any, fmt: str) -> str:
    if value is None:
        return "n/a"
    if _is_interval(value):
        point, low, high = value
        if math.isnan(float(point)):
            return "n/a"
        return f"{_format_number(point, fmt)} [{_format_number(low, fmt)}, {_format_number(high, fmt)}]"
    return _format_number(value, fmt)


def results_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str, str]]) -> str:
    """A Markdown table with one row per learner.

    A value may be a string, a number (formatted with the column's format) or a ``(point, low, high)``
    tuple, rendered as ``point [low, high]``; NaN, ``None`` and a key missing from a row render as ``n/a``.

    :param rows: one mapping per learner
    :param columns: ``(key, header, format)``, e.g. ``("return", "final return", "{:.1f}")``
    :return: the table, one line per row, with a header and a separator line
    """
    if not columns:
        raise ValueError("columns is empty; expected (key, header, format) triples")
    for column in columns:
        if not isinstance(column, tuple | list) or len(column) != 3:
            raise ValueError(f"each column must be a (key, header, format) triple, got {column!r}")
        if rows and not any(column[0] in row for row in rows):
            raise ValueError(f"column key {column[0]!r} is in none of the rows (keys: {sorted({k for r in rows for k in r})})")

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"

    lines = [line([header for _, header, _ in columns]), "|" + "|".join(" --- " for _ in columns) + "|"]
    lines += [line([_cell(row.get(key), fmt) for key, _, fmt in columns]) for row in rows]
    return "\n".join(lines) + "\n"


def write_csv(rows: Sequence[Mapping[str, Any]], path: PathLike) -> Path:
    """Write the rows of :func:`results_table` as CSV, one column per key in order of first
    appearance; a ``(point, low, high)`` value fills the columns ``key``, ``key_low`` and ``key_high``.
    Missing values are empty; floats are written in full precision (``repr``).

    :param rows: one mapping per learner
    :param path: CSV file to write
    :return: the path written
    """
    fieldnames: list[str] = []
    flat_rows = []
    for row in rows:
        flat: dict[str, Any] = {}
        for key, value in row.items():
            if _is_interval(value):
                flat.update({key: value[0], f"{key}_low": value[1], f"{key}_high": value[2]})
            else:
                flat[key] = value
        for name in flat:
            if name not in fieldnames:
                fieldnames.append(name)
        flat_rows.append({k: repr(float(v)) if isinstance(v, float | np.floating) else v for k, v in flat.items()})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=fieldnames)
        writer.writeheader()
        writer.writerows(flat_rows)
    return path


def format_interval(interval: tuple[float, float, float], fmt: str = "{:.1f}") -> str:
    """``point [low, high]`` with each number formatted by ``fmt`` (``n/a`` for a NaN point)."""
    return _cell(interval, fmt)


def aggregate(specs: Sequence[RunSpec], root: Path) -> str:
    """Write ``results.md``, ``results.csv``, ``paper_comparison.md`` and ``figures/`` under ``root``
    from the finished runs ``specs`` (one variant and setting; every learner and seed asked for).

    :return: the Markdown table (with the paper comparison when GAXNet and QMIX are there)
    """
    variants = {spec.variant for spec in specs}
    if len(variants) != 1:
        raise ValueError(f"aggregate one variant at a time, got {sorted(variants)}")
    config = UAVURLLCConfig(**env_kwargs(variants.pop()))
    root.mkdir(parents=True, exist_ok=True)
    rows, seeds, curves, finals, references = [], [], {}, {}, {}
    for learner in dict.fromkeys(spec.learner for spec in specs):
        runs = [spec.path for spec in specs if spec.learner == learner and (spec.path / "summary.json").exists()]
        if not runs:
            continue
        results = [_final(run, config) for run in runs]
        summaries = [_summary(run, result) for run, result in zip(runs, results)]
        label = LABELS[learner]
        row: dict[str, Any] = {"learner": label, "seeds": len(summaries)}
        for key, name in SUMMARY_COLUMNS.items():
            row[name] = bootstrap_ci([summary.get(key, float("nan")) for summary in summaries])
        evaluations = [_evaluations(run) for run in runs]
        # the best and the mean of the last 5 greedy evaluations during training (NaN without evaluations)
        means = [np.full(1, np.nan) if curve is None else curve[1] for curve in evaluations]
        row["best_eval"] = bootstrap_ci([curve.max() for curve in means])
        row["last5_eval"] = bootstrap_ci([curve[-5:].mean() for curve in means])
        rows.append(row)
        seeds.extend(
            {
                "learner": label,
                "seed": summary["seed"],
                "return": summary["return_mean"],
                "collisions": summary["collisions_per_episode"],
            }
            for summary in summaries
        )
        if learner in REFERENCES:
            references[label] = row["return"][0]
        loaded = [curve for curve in evaluations if curve is not None]
        if loaded:
            k = min(len(iterations) for iterations, _ in loaded)
            curves[label] = (loaded[0][0][:k], np.array([returns[:k] for _, returns in loaded]))
        finals[label] = results[0]
    table = results_table(rows, TABLE_COLUMNS)
    (root / "results.md").write_text(table + "\n")
    write_csv(rows, root / "results.csv")
    write_csv(seeds, root / "seeds.csv")
    _draw(root / "figures", curves, references, finals)
    comparison = paper_comparison({row["learner"]: row for row in rows}, curves)
    if comparison:
        (root / "paper_comparison.md").write_text(comparison + "\n")
        table += "\n\n" + comparison
    return table


def _final(run: Path, config: UAVURLLCConfig):
    """A run's final evaluation (an :class:`~sb3_gaxnet.evaluation.EvaluationResult`), None without ``final.npz``."""
    from sb3_gaxnet.evaluation import EvaluationResult

    if not (run / "final.npz").exists():
        return None
    with np.load(run / "final.npz") as data:
        return EvaluationResult(config=config, **{key: data[key] for key in data.files})


def _summary(run: Path, result) -> dict[str, Any]:
    """A run's stored summary, completed with the measures its final evaluation ``result`` gives that the
    summary lacks (measures added after the run was made)."""
    stored = json.loads((run / "summary.json").read_text())
    return stored if result is None else {**result.summary(), **stored}


def _evaluations(run: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's training evaluations: their iterations and mean returns, None without ``evaluations.npz``."""
    if not (run / "evaluations.npz").exists():
        return None
    with np.load(run / "evaluations.npz") as data:
        return data["iterations"], data["returns"].mean(axis=1)


def _draw(folder: Path, curves, references, finals) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    if curves:
        figures.plot_learning_curves(curves, references, folder / "learning_curves.png")
    if finals:
        figures.plot_trajectories(finals, folder / "trajectories.png")
        figures.plot_urllc_per_slot(finals, folder / "urllc_per_slot.png")
    trained = {label: result for label, result in finals.items() if label not in references}
    if any(result.attention is not None for result in trained.values()):
        figures.plot_attention(trained, folder / "attention.png")


def paper_comparison(rows: Mapping[str, Mapping[str, Any]], curves: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """The paper's claims (its section IV) next to what the runs measured (Markdown); empty without GAXNet and QMIX."""
    gax, qmix = rows.get(LABELS["gaxnet"]), rows.get(LABELS["qmix"])
    if gax is None or qmix is None:
        return ""
    lines = ["| the paper | measured here (IQM over seeds [95% bootstrap CI]) |", "| --- | --- |"]
    lines.append(f"| GAXNet converges near 26 | final return {format_interval(gax['return'])} |")
    if LABELS["gaxnet"] in curves:
        x, y = curves[LABELS["gaxnet"]]
        mean = y.mean(axis=0)
        reached = int(x[np.argmax(mean >= 0.95 * mean[-1])])
        lines.append(f"| ... by iteration 3 100 | mean curve first within 5 % of its final value at iteration {reached} |")
    if LABELS["qmix"] in curves:
        qx, qy = curves[LABELS["qmix"]]
        after = qx >= qx[-1] / 5  # after the first fifth of training (iteration 1 000 of 5 000)
        late = qy.mean(axis=0)[after]
        lines.append(
            f"| QMIX fluctuates between -3 and 11 | mean curve after iteration {int(qx[after][0])} between {late.min():.1f} "
            f"and {late.max():.1f} |"
        )
        if LABELS["gaxnet"] in curves:
            _, gi, qi = np.intersect1d(x, qx, return_indices=True)
            g_mean, q_mean = y.mean(axis=0)[gi], qy.mean(axis=0)[qi]
            valid = q_mean > 1.0
            lines.append(
                f"| up to 4.5x higher reward than QMIX in training | up to {(g_mean[valid] / q_mean[valid]).max():.1f}x "
                f"(mean curves where QMIX > 1); {gax['return'][0] / qmix['return'][0]:.2f}x at the end |"
            )
    q_latency, g_latency = qmix["latency_us"][0], gax["latency_us"][0]
    lines.append(
        f"| 6.5x lower latency than QMIX at execution | {q_latency / g_latency:.2f}x (mean over slots, infeasible "
        f"counted at the 1 ms cap: QMIX {q_latency:.0f} us, GAXNet {g_latency:.0f} us) |"
    )
    attention = rows.get(LABELS["attention"])
    if attention is not None:
        lines.append(
            "| attention asymmetry MSE 0.043 without exchange, 0.014 with | "
            f"{format_interval(attention['attention_asymmetry_mse'], '{:.3f}')} without exchange (w of AttentionPolicy), "
            f"{format_interval(gax['sr_asymmetry_mse'], '{:.3f}')} with (wbar of GAXNetPolicy) |"
        )
    return "\n".join(lines)
