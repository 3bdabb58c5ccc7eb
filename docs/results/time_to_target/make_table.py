"""The time-to-target table: how long each learner trains until its greedy evaluation first reaches a return, from the
runs of one sitting of the benchmark (``python -m sb3_gaxnet.reproduce ... --eval-every 100``).

For each learner: ``seeds``, the median over seeds of the episodes and of the training seconds (one torch thread,
evaluations excluded, as the run measured them) to the target, a 95 % percentile-bootstrap interval of the median
seconds (seeds resampled; a seed that never reaches the target counts as never, ``inf``, so a median over mostly
unreached seeds is ``inf``), how many seeds reached it, the IQM over seeds of the final return (100 evaluation
episodes) and the mean collisions per episode.

Run from the repository root, naming the benchmark's result folders (``<out>/paper/<hparams>``) of the sitting:
python docs/results/time_to_target/make_table.py benchmark_runs_time/paper/fast benchmark_runs_time/paper/tuned \\
    --out docs/results/time_to_target/results.csv
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from sb3_gaxnet.reproduce.learners import LABELS
from sb3_gaxnet.reproduce.reports import run_evaluations
from sb3_gaxnet.reproduce.statistics import first_reach, iqm

COLUMNS = ["learner", "hparams", "seeds", "episodes_to_target", "seconds_to_target", "seconds_low", "seconds_high"]
COLUMNS += ["reached", "final", "collisions"]


def median_interval(values: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """The 2.5 and 97.5 percentiles of the median over resampled seeds (``inf`` for a never)."""
    rng = np.random.default_rng(seed)
    medians = np.median(rng.choice(values, size=(n_resamples, values.size)), axis=1)
    low, high = np.percentile(medians, [2.5, 97.5], method="inverted_cdf")  # no interpolation: inf stays inf
    return float(low), float(high)


def learner_row(folder: Path, target: float) -> dict | None:
    """The row of one learner's folder of runs (``seed_*``), None if none has finished."""
    episodes, seconds, finals, collisions = [], [], [], []
    for run in sorted(folder.glob("seed_*")):
        if not (run / "summary.json").exists() or not (run / "evaluations.npz").exists():
            continue
        summary = json.loads((run / "summary.json").read_text())
        curve = run_evaluations(run)
        reached = first_reach(curve["returns"], target)
        episodes.append(np.inf if reached is None else float(curve["episodes"][reached]))  # never: inf
        seconds.append(np.inf if reached is None or curve["seconds"] is None else float(curve["seconds"][reached]))
        finals.append(summary["return_mean"])
        collisions.append(summary.get("collisions_per_episode", np.nan))
    if not finals:
        return None
    seconds_array = np.array(seconds)
    low, high = median_interval(seconds_array)
    return {
        "learner": LABELS.get(folder.name, folder.name),
        "hparams": folder.parent.name,
        "seeds": len(finals),
        "episodes_to_target": float(np.median(episodes)),
        "seconds_to_target": float(np.median(seconds_array)),
        "seconds_low": low,
        "seconds_high": high,
        "reached": int(np.isfinite(seconds_array).sum()),
        "final": iqm(finals),
        "collisions": float(np.mean(collisions)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", type=Path, nargs="+", help="benchmark result folders: <out>/<variant>/<hparams>")
    parser.add_argument("--target", type=float, default=26.0, help="the return to reach")
    parser.add_argument("--out", type=Path, default=Path("time_to_target_out/results.csv"), help="the CSV to write")
    args = parser.parse_args()
    rows = [row for root in args.roots for folder in sorted(root.iterdir()) if (row := learner_row(folder, args.target))]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    target = f"{args.target:g}"
    print(f"| learner | hparams | seeds | episodes to {target} | training s to {target} [95 % CI] | reached | final |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        print(
            f"| {row['learner']} | {row['hparams']} | {row['seeds']} | {row['episodes_to_target']:.0f} | "
            f"{row['seconds_to_target']:.0f} [{row['seconds_low']:.0f}, {row['seconds_high']:.0f}] | "
            f"{row['reached']}/{row['seeds']} | {row['final']:.2f} |"
        )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
