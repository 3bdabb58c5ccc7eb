"""The exchange study: where does exchanging attention weights pay? GAXNet (messages delivered whatever the distance,
``message_range="unlimited"``), attention without exchange and QMIX, with the recommended rule, on 4 and 6 UAVs, with
the observation radius at its default (L / 2 = 1875 m), a half and about a third of it; each cell's greedy chase and
exact ceiling (``uav_urllc.upper_bounds``, the mean on the final evaluation's episodes) beside them.

It trains the runs it lacks (``--workers`` processes; resumable: a finished run is skipped), then writes
``journal/``, the study's journal: one JSON file per finished run (its ``summary.json`` with the run's identity, and
for GAXNet what its greedy policy sees), so that the tables can be rebuilt, and the study resumed, once the run
folders are gone (they are ignored by git and do not outlive the machine). A run counts as finished when its folder
or its journal entry holds its identity. Then it writes
``results.csv`` (``n_uavs, observation_radius, learner, seeds, return, return_low, return_high, collisions``: the IQM
over seeds of each seed's final return with its 95 % bootstrap interval, and the mean collisions per episode),
``gains.csv`` (GAXNet minus attention per cell: the mean over seeds of the paired difference, same seeds, with its
interval), ``seen.csv`` (per cell, GAXNet's greedy policy, the mean over its seeds: the fraction of UAV pairs in
view, the share of the exchanged representations' mass on pairs out of view, and their spread across episodes; see
:func:`what_is_seen`) and ``exchange.png``. Runs go to ``--runs``, tables to ``--out``; both default outside
``docs/``.

``--control`` adds, in the cells of the smallest radius, the control that tells exchanged information apart from the
head input unlimited messages give: attention without exchange attending to every other UAV, those out of view
included (``attend_unobserved=True``), whose runs go to ``<runs>/radius_<r>/control``; its row is in ``results.csv``
and GAXNet minus it, paired by seed, in ``control.csv`` (the columns of ``gains.csv``). ``--control`` decides only
what is trained: the tables hold every finished run, the control's included, with or without it.

Run from the repository root:
python docs/results/exchange/make_exchange.py --runs benchmark_runs_exchange --out docs/results/exchange
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import json
from pathlib import Path

import numpy as np

from sb3_gaxnet.reproduce.cli import run_all
from sb3_gaxnet.reproduce.runs import FINAL_SEED, RunSpec, check_done, env_id_of, run_one, write_json
from sb3_gaxnet.reproduce.statistics import bootstrap_ci, iqm
from sb3_gaxnet.tasks import get_task
from uav_urllc import GreedyChasePolicy, upper_bounds

RADII = (1875.0, 938.0, 563.0)
VARIANTS = {4: "paper", 6: "uav6"}
LEARNERS = {"gaxnet": "GAXNet (unlimited messages)", "attention": "Attention (no exchange)", "qmix": "QMIX"}
#: The control of ``--control``, in the cells of the smallest radius: attention without exchange over every other UAV.
CONTROL = {"attention_all": "Attention over all UAVs (no exchange)"}
LABELS = {**LEARNERS, **CONTROL}
#: What a learner of the study changes in its recommended entry's ``policy_kwargs``.
POLICY_KWARGS = {"gaxnet": {"message_range": "unlimited"}, "attention_all": {"attend_unobserved": True}}
FINAL_EPISODES = 100


def spec_of(args: argparse.Namespace, n_uavs: int, radius: float, learner: str, seed: int) -> RunSpec:
    """One run of the study: the recommended entry with the cell's observation radius (and GAXNet's messages unlimited;
    the control's attention over every other UAV)."""
    control = learner in CONTROL
    out = f"{args.runs}/radius_{radius:g}" + ("/control" if control else "")
    benchmark_learner = "attention" if control else learner
    plain = RunSpec(
        benchmark_learner, VARIANTS[n_uavs], seed, args.episodes, args.eval_every, 20, FINAL_EPISODES, out, args.hparams
    )
    params = plain.hyperparams()
    overrides = {"env_kwargs": {**(params.get("env_kwargs") or {}), "observation_radius": radius}}
    if learner in POLICY_KWARGS:
        overrides["policy_kwargs"] = {**params.get("policy_kwargs", {}), **POLICY_KWARGS[learner]}
    return dataclasses.replace(plain, overrides=tuple(overrides.items()))


def journal_entry(out: Path, key: tuple[int, float, str, int]) -> Path:
    """The journal file of one run of the study, ``journal/n<N>_r<radius>_<learner>_s<seed>.json`` under ``out``."""
    n_uavs, radius, learner, seed = key
    return out / "journal" / f"n{n_uavs}_r{radius:g}_{learner}_s{seed}.json"


def finished(spec: RunSpec, entry: Path) -> dict | None:
    """A finished run's summary (with ``seen`` for GAXNet): its journal entry, or else its folder's, which it records
    in the journal; None if neither holds the run's identity."""
    if check_done(spec, entry):
        return json.loads(entry.read_text())
    if not check_done(spec):
        return None
    summary = json.loads((spec.path / "summary.json").read_text())
    if spec.learner == "gaxnet":
        summary["seen"] = what_is_seen(spec)
    write_json(entry, summary)
    return summary


def cells(args: argparse.Namespace):
    for n_uavs in args.n_uavs:
        for radius in RADII:
            yield n_uavs, radius


def learners_of(radius: float) -> list[str]:
    """The learners of a cell: :data:`LEARNERS`, and the control where the radius is the smallest."""
    return [*LEARNERS, *(CONTROL if radius == min(RADII) else ())]


@functools.cache
def ceiling(n_uavs: int) -> float:
    """The mean exact upper bound on the final evaluation's episodes: each UAV's best plan alone, which no radius changes."""
    config = get_task(env_id_of(VARIANTS[n_uavs])).make_config({})
    return float(upper_bounds(config, range(FINAL_SEED, FINAL_SEED + FINAL_EPISODES)).mean())


def references(n_uavs: int, radius: float) -> dict[str, tuple[float, float]]:
    """The greedy chase's and the ceiling's mean return (and collisions per episode) on the final evaluation's episodes."""
    task = get_task(env_id_of(VARIANTS[n_uavs]))
    config = task.make_config({"observation_radius": radius})
    greedy = task.evaluate(GreedyChasePolicy(config), FINAL_EPISODES, FINAL_SEED, config)
    return {
        "greedy chase": (float(greedy.returns.mean()), float(greedy.collisions.sum(axis=1).mean())),
        "ceiling": (ceiling(n_uavs), 0.0),
    }


def what_is_seen(spec: RunSpec) -> tuple[float, float, float]:
    """A finished GAXNet run's greedy policy on the final evaluation's episodes: the fraction of (UAV, other UAV) pairs
    in view; the share of the exchanged representations' mass (sum of |wbar|) on pairs out of view, where a message is
    all a UAV has of the other; and how much a representation differs between episodes (its standard deviation over
    the episodes, at each slot and pair, averaged): near 0, the messages carry nothing about the episode."""
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.evaluation import evaluate

    model = GAXNetQMIX.load(spec.path / "model.zip", device="cpu")
    result = evaluate(model, FINAL_EPISODES, FINAL_SEED, config=spec.config())
    in_view, mass = result.observable[:, :-1], np.abs(result.sr)  # the view each step's action was chosen from
    return float(in_view.mean()), float((mass * (1.0 - in_view)).sum() / mass.sum()), float(result.sr.std(axis=0).mean())


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--runs", default="exchange_runs", help="folder of the runs")
    parser.add_argument("--out", type=Path, default=Path("exchange_out"), help="folder of the tables and the figure")
    parser.add_argument("--hparams", default="tuned", choices=("tuned", "fast"), help="the recommended entry used")
    parser.add_argument("--episodes", type=int, default=5000, help="training episodes per run")
    parser.add_argument("--eval-every", type=int, default=500, help="episodes between greedy evaluations")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0 .. n-1")
    parser.add_argument("--n-uavs", type=int, nargs="+", default=[4, 6], choices=sorted(VARIANTS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--control", action="store_true", help="add the control (see above) at the smallest radius")
    parser.add_argument("--aggregate-only", action="store_true", help="only tabulate the finished runs")
    args = parser.parse_args()

    specs = {
        (n, radius, learner, seed): spec_of(args, n, radius, learner, seed)
        for n, radius in cells(args)
        for learner in learners_of(radius)
        for seed in range(args.seeds)
    }
    if not args.aggregate_only:
        # cell after cell, so that a partial study has whole cells: those already begun, then the smallest radius
        # first, six UAVs before four (where the greedy chase is furthest from the ceiling); seed after seed in a cell
        trained = {key: spec for key, spec in specs.items() if args.control or key[2] not in CONTROL}
        done = {key for key, spec in trained.items() if check_done(spec) or check_done(spec, journal_entry(args.out, key))}
        begun = {key[:2] for key in done}
        order = sorted(trained, key=lambda k: (k[:2] not in begun, k[1], -k[0], k[3], list(LABELS).index(k[2])))
        todo = [specs[key] for key in order if key not in done]
        print(f"{len(todo)} of {len(trained)} runs to train", flush=True)
        run_all(todo, args.workers, run_one)

    rows, gains, controls, seen = [], [], [], []
    for n, radius in cells(args):
        finals: dict[str, dict[int, tuple[float, float]]] = {}
        views = []
        for learner in learners_of(radius):
            for seed in range(args.seeds):
                key = (n, radius, learner, seed)
                summary = finished(specs[key], journal_entry(args.out, key))
                if summary is not None:
                    finals.setdefault(learner, {})[seed] = (summary["return_mean"], summary["collisions_per_episode"])
                    if learner == "gaxnet":
                        views.append(summary["seen"])
            done = finals.get(learner, {})
            if done:
                returns = [value for value, _ in done.values()]
                _, low, high = bootstrap_ci(returns)
                collisions = float(np.mean([value for _, value in done.values()]))
                rows.append([n, radius, LABELS[learner], len(done), iqm(returns), low, high, collisions])
        for label, (value, collisions) in references(n, radius).items():
            rows.append([n, radius, label, "-", value, value, value, collisions])
        if views:
            seen.append([n, radius, len(views), *np.mean(views, axis=0)])
        for table, other in ((gains, "attention"), (controls, "attention_all")):
            paired = sorted(set(finals.get("gaxnet", {})) & set(finals.get(other, {})))
            if paired:
                differences = [finals["gaxnet"][seed][0] - finals[other][seed][0] for seed in paired]
                table.append([n, radius, len(paired), *bootstrap_ci(differences, np.mean)])

    args.out.mkdir(parents=True, exist_ok=True)
    header = ["n_uavs", "observation_radius", "learner", "seeds", "return", "return_low", "return_high", "collisions"]
    write_csv(args.out / "results.csv", header, rows)
    gain_header = ["n_uavs", "observation_radius", "seeds", "gain", "gain_low", "gain_high"]
    write_csv(args.out / "gains.csv", gain_header, gains)
    if controls:
        write_csv(args.out / "control.csv", gain_header, controls)
    write_csv(
        args.out / "seen.csv",
        ["n_uavs", "observation_radius", "seeds", "pairs_in_view", "sr_mass_out_of_view", "sr_std_across_episodes"],
        seen,
    )
    plot(rows, args.out / "exchange.png", args)
    print("| N | radius (m) | learner | seeds | return [95 % CI] | collisions |\n| --- | --- | --- | --- | --- | --- |")
    for n, radius, label, seeds, value, low, high, collisions in rows:
        print(f"| {n} | {radius:g} | {label} | {seeds} | {value:.2f} [{low:.2f}, {high:.2f}] | {collisions:.2f} |")
    print_differences("gain of exchange", gains)
    if controls:
        print_differences("GAXNet minus the control", controls)
    print("\n| N | radius (m) | GAXNet seeds | pairs in view | SR mass out of view | SR std across episodes |")
    print("| --- | --- | --- | --- | --- | --- |")
    for n, radius, seeds, in_view, out_of_view, spread in seen:
        print(f"| {n} | {radius:g} | {seeds} | {in_view:.3f} | {out_of_view:.3f} | {spread:.3f} |")
    print(f"wrote {args.out}")


def print_differences(title: str, table: list[list]) -> None:
    """A table of paired differences (the rows of ``gains.csv`` or ``control.csv``) as Markdown."""
    print(f"\n| N | radius (m) | seeds | {title} [95 % CI] |\n| --- | --- | --- | --- |")
    for n, radius, seeds, difference, low, high in table:
        print(f"| {n} | {radius:g} | {seeds} | {difference:+.2f} [{low:+.2f}, {high:+.2f}] |")


def write_csv(path: Path, header: list[str], rows: list[list]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def plot(rows: list[list], path: Path, args: argparse.Namespace) -> None:
    """Return and collisions against the observation radius, one column per N, intervals as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, axes = plt.subplots(2, len(args.n_uavs), figsize=(5 * len(args.n_uavs), 7), squeeze=False, sharex=True)
    for column, n in enumerate(args.n_uavs):
        for index, label in enumerate([*LEARNERS.values(), "greedy chase", "ceiling", *CONTROL.values()]):
            points = sorted((r[1], r[4], r[5], r[6], r[7]) for r in rows if r[0] == n and r[2] == label)
            if not points:
                continue
            radius, value, low, high, collisions = map(np.array, zip(*points))
            style = "--" if label in ("greedy chase", "ceiling") else "-o"
            color = f"C{index}"  # a learner keeps its colour in every panel, whichever cells it has
            axes[0, column].errorbar(
                radius, value, yerr=[value - low, high - value], fmt=style, capsize=3, label=label, color=color
            )
            if label != "ceiling":
                axes[1, column].plot(radius, collisions, style, label=label, color=color)
        axes[0, column].set_title(f"{n} UAVs")
        axes[0, column].set_ylabel("final return (IQM over seeds, 95 % CI)")
        axes[1, column].set_ylabel("collisions per episode")
        axes[1, column].set_xlabel("observation radius (m)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
