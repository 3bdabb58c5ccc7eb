"""The ceiling table: every committed held-out row against the exact upper bound of the team return.

The bound (``uav_urllc.upper_bounds``) and the clairvoyant planner (``uav_urllc.ClairvoyantPolicy``)
are computed on the episodes of the benchmark's final evaluation (seeds ``FINAL_SEED`` to
``FINAL_SEED + 99``), with the task the held-out runs played. The held-out rows keep their committed
``seeds`` and ``return`` (the IQM over seeds of each seed's mean return on those episodes).

Run from the repository root (a few minutes):
python docs/results/ceiling/make_ceiling.py --out docs/results/ceiling/results.csv
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from sb3_gaxnet.evaluation import evaluate
from sb3_gaxnet.reproduce.runs import FINAL_SEED
from sb3_gaxnet.zoo import load_hyperparams
from uav_urllc import ClairvoyantPolicy, GreedyChasePolicy, UAVURLLCConfig, upper_bounds

HELDOUT = Path(__file__).resolve().parents[1] / "heldout" / "results.csv"
EPISODES = 100  # the final evaluation's episodes (``--final-episodes``)
#: The Zoo files of the held-out runs (``--hparams tuned``): GAXNet and attention, QMIX, PS-PPO, MAPPO-style PPO.
ZOO_FILES = ("gaxnet_qmix_tuned", "qmix_tuned", "ppo_tuned", "mappo_tuned")


def heldout_config(zoo_file: str | None) -> UAVURLLCConfig:
    """The task of the held-out runs made with ``zoo_file`` (its ``env_kwargs``; None: the references')."""
    options = {} if zoo_file is None else load_hyperparams(zoo_file, "UAVURLLC-v0").get("env_kwargs") or {}
    return UAVURLLCConfig(**options)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("ceiling_out/results.csv"), help="the CSV to write")
    args = parser.parse_args()

    # The runs' options (time_feature, shaping_separation) change observations and training only: one bound serves all.
    configs = {heldout_config(zoo_file) for zoo_file in (None, *ZOO_FILES)}
    if len({config.replace(time_feature=False, shaping_separation=0.0) for config in configs}) != 1:
        raise ValueError(f"the held-out runs played different tasks: {configs}")
    config = heldout_config("gaxnet_qmix_tuned")
    seeds = range(FINAL_SEED, FINAL_SEED + EPISODES)

    start = time.perf_counter()
    bounds = upper_bounds(config, seeds)
    seconds = (time.perf_counter() - start) / EPISODES
    policy = ClairvoyantPolicy(config, seeds)
    results = [evaluate(policy, EPISODES, seed=FINAL_SEED, config=task) for task in configs]
    if not all(np.array_equal(result.returns, results[0].returns) for result in results):
        raise ValueError("the clairvoyant planner's returns differ between the held-out runs' configs")
    played = results[0].returns
    greedy = evaluate(GreedyChasePolicy(config), EPISODES, seed=FINAL_SEED, config=config).returns

    ceiling = bounds.mean()
    with open(HELDOUT) as f:
        rows = [(row["learner"], row["seeds"], float(row["return"])) for row in csv.DictReader(f)]
    rows += [("clairvoyant planner", "1", played.mean()), ("ceiling", "-", ceiling)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["learner", "seeds", "return", "ceiling", "fraction_of_ceiling"])
        writer.writerows([label, runs, value, ceiling, value / ceiling] for label, runs, value in rows)

    print("| learner | seeds | return | ceiling | fraction of ceiling |\n| --- | --- | --- | --- | --- |")
    for label, runs, value in rows:
        print(f"| {label} | {runs} | {value:.2f} | {ceiling:.2f} | {value / ceiling:.3f} |")
    print(f"\nbound per episode: {bounds.min():.2f} to {bounds.max():.2f}, {seconds:.2f} s per episode")
    for label, returns in (("clairvoyant planner", played), ("greedy chase", greedy)):
        gap = bounds - returns
        reached = (gap < 1e-9).sum()
        print(
            f"{label}: {returns.mean():.4f}; the bound in {reached} of {EPISODES} episodes, at most {gap.max():.2f} below it"
        )
    print(f"clairvoyant planner: {results[0].collisions.sum(axis=1).mean():.2f} collisions per episode")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
