"""Tables of the benchmark: results per learner, and for the UAV task the paper's claims beside the measurements.

* :func:`aggregate` reads the summaries and evaluations of exactly the runs it is given and writes
  ``results.md``, ``results.csv``, ``seeds.csv`` and the learning curves of one variant and setting, then
  the task's own report (:attr:`sb3_gaxnet.tasks.Task.report`; the UAV task's is :func:`paper_report`);
* :func:`results_table` (Markdown) and :func:`write_csv`, where a value may be a number or a
  ``(point, low, high)`` interval; :func:`format_interval` formats one interval;
* :func:`write_summary`: one CSV of the final returns and best evaluations over several tasks.

**Time to target.** From each run's greedy evaluations during training (``evaluations.npz``), the
training it took until the mean evaluation return first reached the threshold (``--target``, default the
task's :attr:`~sb3_gaxnet.tasks.Task.target`) and until it stayed within the task's
:attr:`~sb3_gaxnet.tasks.Task.settle_tolerance` of its final level
(:func:`~sb3_gaxnet.reproduce.statistics.time_to_target`), as training episodes (``episodes_to_*``),
joint env steps (``timesteps_to_*``) and training seconds without the evaluations (``seconds_to_*``);
``reached`` counts the seeds that reached the threshold, and the IQM and its interval are over those.
Runs recorded before the steps and seconds were leave those columns empty.
"""

from __future__ import annotations

import csv
import importlib
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_gaxnet.evaluation import EvaluationResult
from sb3_gaxnet.reproduce import figures
from sb3_gaxnet.reproduce.figures import PathLike
from sb3_gaxnet.reproduce.learners import LABELS, is_trained, label_of
from sb3_gaxnet.reproduce.runs import FINAL_SEED, RunSpec
from sb3_gaxnet.reproduce.statistics import bootstrap_ci, time_to_target
from sb3_gaxnet.tasks import Task

#: The first columns of ``results.md``: (row key, header, format).
TABLE_COLUMNS = [("learner", "learner", "{}"), ("seeds", "seeds", "{}")]
#: The return columns after them: (row key, header), written in the task's :attr:`~sb3_gaxnet.tasks.Task.return_format`.
RETURN_COLUMNS = [("return", "final return"), ("best_eval", "best evaluation"), ("last5_eval", "mean of last 5 evaluations")]
WALL_TIME_COLUMN = ("wall_time_s", "wall time [s]", "{:.0f}")
#: The training axes of ``evaluations.npz``: name in the tables -> array.
AXES = {"episodes": "iterations", "timesteps": "timesteps", "seconds": "seconds"}
#: A task's unit -> its axis of :data:`AXES`, the axis's name in the headers, the x label of the learning curves.
UNIT_AXES = {
    "episodes": ("episodes", "episodes", "training iteration (episodes)"),
    "steps": ("timesteps", "env steps", "joint env steps"),
}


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
        if point is None or math.isnan(float(point)):
            return "n/a"
        return f"{_format_number(point, fmt)} [{_format_number(low, fmt)}, {_format_number(high, fmt)}]"
    return _format_number(value, fmt)


def results_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str, str]]) -> str:
    """A Markdown table with one row per learner.

    A value may be a string, a number (formatted with the column's format) or a ``(point, low, high)``
    tuple, rendered as ``point [low, high]``; NaN, ``None`` (a point too) and a key missing from a row render as ``n/a``.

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
    Missing and None values are empty; floats are written in full precision (``repr``).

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


def aggregate(specs: Sequence[RunSpec], root: Path, target: float | None = None) -> str:
    """Write ``results.md``, ``results.csv``, ``seeds.csv`` and ``figures/`` under ``root`` from the finished
    runs ``specs`` (one variant and setting; every learner and seed asked for), and the task's own report.

    :param target: the return threshold of the time-to-target columns (default: the task's; none if it has none)
    :return: the Markdown table (with what the task's report adds, e.g. the UAV task's paper comparison)
    """
    variants = {spec.variant for spec in specs}
    if len(variants) != 1:
        raise ValueError(f"aggregate one variant at a time, got {sorted(variants)}")
    task = specs[0].task
    config = task.make_config({})
    target = task.target if target is None else target
    axis, _, xlabel = UNIT_AXES[task.unit]
    root.mkdir(parents=True, exist_ok=True)
    rows, seeds, curves, finals, references = [], [], {}, {}, {}
    for learner in dict.fromkeys(spec.learner for spec in specs):
        runs = [spec.path for spec in specs if spec.learner == learner and (spec.path / "summary.json").exists()]
        if not runs:
            continue
        results = [_final(run, config, task.result_type) for run in runs]
        summaries = [_summary(run, result) for run, result in zip(runs, results)]
        name = label_of(learner, task)
        row: dict[str, Any] = {"learner": name, "seeds": len(summaries)}
        measures = [("return_mean", "return"), *((metric.summary_key, metric.key) for metric in task.metrics)]
        for key, column in (*measures, ("wall_time_s", "wall_time_s")):
            row[column] = bootstrap_ci([summary.get(key, float("nan")) for summary in summaries])
        evaluations = [run_evaluations(run) for run in runs]
        # the best and the mean of the last 5 greedy evaluations during training (NaN without evaluations)
        means = [np.full(1, np.nan) if curve is None else curve["returns"] for curve in evaluations]
        row["best_eval"] = bootstrap_ci([curve.max() for curve in means])
        row["last5_eval"] = bootstrap_ci([curve[-5:].mean() for curve in means])
        row.update(_times_to_target([curve for curve in evaluations if curve is not None], target, task.settle_tolerance))
        rows.append(row)
        seed_metrics = task.seed_metrics.items()
        seeds.extend(
            {"learner": name, "seed": s["seed"], "return": s["return_mean"], **{c: s[key] for c, key in seed_metrics}}
            for s in summaries
        )
        if not is_trained(learner):
            references[name] = row["return"][0]
        loaded = [curve for curve in evaluations if curve is not None and curve[axis] is not None]
        if loaded:
            k = min(len(curve["returns"]) for curve in loaded)
            curves[name] = (loaded[0][axis][:k], np.array([curve["returns"][:k] for curve in loaded]))
        if results[0] is not None:  # a run kept without its final.npz (a record) gives the tables, not these figures
            finals[name] = results[0]
    if task.ceiling is not None and rows:  # (the bound of the final evaluation's episodes)
        episodes = max(spec.final_episodes for spec in specs)
        ceiling = task.ceiling(config, range(FINAL_SEED, FINAL_SEED + episodes))
        rows.append({"learner": "ceiling (exact upper bound)", "seeds": "-", "return": (ceiling, ceiling, ceiling)})
        references["ceiling"] = ceiling
    table = results_table(rows, _columns(task, target))
    (root / "results.md").write_text(table + "\n")
    write_csv(rows, root / "results.csv")
    write_csv(seeds, root / "seeds.csv")
    if curves:
        figures.plot_learning_curves(
            curves, references, root / "figures" / "learning_curves.png", xlabel=xlabel, value_format=task.return_format
        )
    if task.report is not None:
        module, _, function = task.report.partition(":")
        extra = getattr(importlib.import_module(module), function)(root, rows, curves, finals, references)
        table += f"\n\n{extra}" if extra else ""
    return table


def write_summary(groups: Sequence[tuple[str, str, PathLike]], path: PathLike) -> Path:
    """One CSV over tasks and hyperparameter sets: a row per learner of each group ``(env id, hparams, root)``, read
    from the ``results.csv`` that :func:`aggregate` wrote under ``root``. Columns: ``task, learner, seeds, final,
    final_low, final_high`` (the final return, IQM over seeds and its 95 % interval), ``best`` (the IQM of each
    seed's best evaluation during training), ``drop_from_best`` (``(best - final) / |best|``: how far the run fell
    from its best; empty without evaluations, as for the references, and where the best is 0: a run that never
    scored, as on a sparse task, has no best to fall from) and ``hparams``.

    :return: the path written
    """
    rows = []
    for task, hparams, root in groups:
        with (Path(root) / "results.csv").open(newline="") as file:
            for row in csv.DictReader(file):
                final, best = float(row["return"]), float(row.get("best_eval") or "nan")  # NaN: no evaluations
                best = None if math.isnan(best) else best
                rows.append(
                    {
                        "task": task,
                        "learner": row["learner"],
                        "seeds": row["seeds"],
                        "final": (final, float(row["return_low"]), float(row["return_high"])),
                        "best": best,
                        "drop_from_best": None if not best else (best - final) / abs(best),
                        "hparams": hparams,
                    }
                )
    return write_csv(rows, path)


def _columns(task: Task, target: float | None) -> list[tuple[str, str, str]]:
    """The columns of a task's ``results.md``: returns (in its :attr:`~sb3_gaxnet.tasks.Task.return_format`), its
    measures, the time to ``target`` (unless None) and to settle in its unit and in seconds, the wall time."""
    axis, unit, _ = UNIT_AXES[task.unit]
    final = f"final ±{task.settle_tolerance:g}"
    times = [(f"{axis}_to_settle", f"{unit} to {final}", "{:.0f}"), ("seconds_to_settle", f"training s to {final}", "{:.0f}")]
    if target is not None:
        times = [
            (f"{axis}_to_target", f"{unit} to {target:g}", "{:.0f}"),
            ("seconds_to_target", f"training s to {target:g}", "{:.0f}"),
            ("reached", f"seeds reaching {target:g}", "{}"),
            *times,
        ]
    returns = [(key, header, task.return_format) for key, header in RETURN_COLUMNS]
    measures = [(metric.key, metric.header, metric.fmt) for metric in task.metrics if metric.header is not None]
    return [*TABLE_COLUMNS, *returns, *measures, *times, WALL_TIME_COLUMN]


def _times_to_target(
    evaluations: list[dict[str, np.ndarray | None]], target: float | None, tolerance: float
) -> dict[str, Any]:
    """The time-to-target entries of a learner's row from its runs' evaluations: for each axis of :data:`AXES`,
    the IQM [95 % CI] over the seeds with a value (an empty interval where none has one) of the time to
    ``target`` (unless None) and to settle within ``tolerance``, and ``reached``, how many seeds reached ``target``
    (None without evaluations)."""
    times = [
        time_to_target(curve["returns"], {axis: curve[axis] for axis in AXES}, target, tolerance) for curve in evaluations
    ]
    row: dict[str, Any] = {}
    if target is not None:
        row["reached"] = sum(not math.isnan(seed["episodes_to_target"]) for seed in times) if times else None
    for name in ("target", "settle") if target is not None else ("settle",):
        for axis in AXES:
            values = [seed[f"{axis}_to_{name}"] for seed in times]
            finite = any(not math.isnan(value) for value in values)
            row[f"{axis}_to_{name}"] = bootstrap_ci(values) if finite else (None, None, None)
    return row


def _final(run: Path, config: Any, result_type: type = EvaluationResult):
    """A run's final evaluation, a ``result_type`` (its task's :attr:`~sb3_gaxnet.tasks.Task.result_type`; default
    the UAV task's), None without ``final.npz``."""
    if not (run / "final.npz").exists():
        return None
    with np.load(run / "final.npz") as data:
        return result_type(config=config, **{key: data[key] for key in data.files})


def _summary(run: Path, result) -> dict[str, Any]:
    """A run's stored summary, completed with the measures its final evaluation ``result`` gives that the
    summary lacks (measures added after the run was made)."""
    stored = json.loads((run / "summary.json").read_text())
    return stored if result is None else {**result.summary(), **stored}


def run_evaluations(run: Path) -> dict[str, np.ndarray | None] | None:
    """A run's training evaluations: the training axes of :data:`AXES` at each (None where the file lacks
    one) and ``returns``, the mean return of each; None without ``evaluations.npz``."""
    if not (run / "evaluations.npz").exists():
        return None
    with np.load(run / "evaluations.npz") as data:
        curve = {name: data[key] if key in data.files else None for name, key in AXES.items()}
        return {**curve, "returns": data["returns"].mean(axis=1)}


def paper_report(root: Path, rows: Sequence[Mapping[str, Any]], curves, finals, references) -> str:
    """The UAV task's report (its :attr:`~sb3_gaxnet.tasks.Task.report`): the figures of the first seed's final
    evaluations (trajectories, URLLC per slot, attention graphs) and ``paper_comparison.md``.

    :return: the paper comparison (empty without GAXNet and QMIX)
    """
    folder = root / "figures"
    if finals:
        figures.plot_trajectories(finals, folder / "trajectories.png")
        figures.plot_urllc_per_slot(finals, folder / "urllc_per_slot.png")
    trained = {name: result for name, result in finals.items() if name not in references}
    if any(result.attention is not None for result in trained.values()):
        figures.plot_attention(trained, folder / "attention.png")
    comparison = paper_comparison({row["learner"]: row for row in rows}, curves)
    if comparison:
        (root / "paper_comparison.md").write_text(comparison + "\n")
    return comparison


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
