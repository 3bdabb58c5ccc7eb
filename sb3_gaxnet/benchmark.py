"""``python -m sb3_gaxnet.benchmark``: the paper's evaluation, every learner x seeds, then tables and figures.

Learners: GAXNet (``GAXNetPolicy``), attention without exchange (``AttentionPolicy``), QMIX
(``RNNPolicy``), parameter-sharing PPO (SuperSuit + SB3 PPO); references: the greedy chase and
uniformly random play. Hyperparameters come from ``zoo_configs/`` (the Zoo files, keyed by env id).

The budget counts training iterations of one episode each (the paper: 5 000). Runs go to
``<out>/<variant>/<hparams>/<learner>/seed_<k>/`` with ``config.json``, ``command.txt``, ``monitor.csv``,
``evaluations.npz`` (greedy evaluations during training), ``model.zip`` (checkpointed at every
evaluation, atomically), ``final.npz`` and ``summary.json`` (the final evaluation). A run with a
``summary.json`` is done and is not redone; an unfinished one is restarted from scratch (its
checkpoint stays until then). Runs execute in parallel worker processes, one torch thread each.

Then ``<out>/<variant>/<hparams>/results.md`` and ``results.csv`` (interquartile mean and 95% bootstrap
interval over seeds) and ``figures/*.png`` are written.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from uav_urllc import GreedyChasePolicy, UAVURLLCConfig

#: Task variants: env id and its config overrides (registered by ``uav_urllc``).
VARIANTS = {
    "paper": "UAVURLLC-v0",
    "random_init": "UAVURLLCRandomInit-v0",
    "uav6": "UAVURLLC6-v0",
    "uav8": "UAVURLLC8-v0",
}
#: Learners: (Zoo file, policy override); PS-PPO and the references are handled apart.
TRAINED = {
    "gaxnet": ("gaxnet_qmix", "GAXNetPolicy"),
    "attention": ("gaxnet_qmix", "AttentionPolicy"),
    "qmix": ("qmix", "RNNPolicy"),
    "ps_ppo": ("ppo", None),
}
REFERENCES = ("greedy", "random")
LEARNERS = (*TRAINED, *REFERENCES)
LABELS = {
    "gaxnet": "GAXNet",
    "attention": "Attention (no exchange)",
    "qmix": "QMIX",
    "ps_ppo": "PS-PPO",
    "greedy": "greedy chase",
    "random": "random",
}
#: ``--smoke``: batches small enough to train within a 20-episode budget.
SMOKE_OVERRIDES = {
    "gaxnet": (("batch_size", 4), ("buffer_size", 50)),
    "attention": (("batch_size", 4), ("buffer_size", 50)),
    "qmix": (("batch_size", 4), ("buffer_size", 50)),
    "ps_ppo": (("n_steps", 20), ("batch_size", 64)),
}
EVAL_SEED = 10_000  # evaluation episodes are seeded apart from every training seed
FINAL_SEED = 20_000


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of the benchmark."""

    learner: str
    variant: str
    seed: int
    episodes: int
    eval_every: int
    eval_episodes: int
    final_episodes: int
    out: str
    hparams: str = "paper"  # which Zoo files: ``<algo>.yml`` (paper) or ``<algo>_fast.yml`` (tuned)
    overrides: tuple[tuple[str, Any], ...] = ()  # hyperparameters replacing the Zoo file's (``--smoke``)

    @property
    def env_id(self) -> str:
        return VARIANTS[self.variant]

    @property
    def path(self) -> Path:
        return Path(self.out) / self.variant / self.hparams / self.learner / f"seed_{self.seed}"


def env_kwargs(variant: str) -> dict[str, Any]:
    """The config overrides of a variant's env id."""
    import gymnasium as gym

    return dict(gym.spec(VARIANTS[variant]).kwargs)


def load_hyperparams(zoo_file: str, env_id: str) -> dict[str, Any]:
    """The Zoo hyperparameters of ``env_id`` in ``zoo_configs/<zoo_file>.yml`` (falling back to ``UAVURLLC-v0``)."""
    from sb3_gaxnet.zoo import config_path

    with open(config_path(zoo_file)) as f:
        table = yaml.safe_load(f)
    params = dict(table.get(env_id) or table["UAVURLLC-v0"])
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = eval(params["policy_kwargs"])  # the Zoo's convention: a Python expression
    if isinstance(params.get("train_freq"), list):
        params["train_freq"] = tuple(params["train_freq"])
    return params


def _write_json(path: Path, data: Any) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(json.dumps(data, indent=2, default=str))
    os.replace(partial, path)


def _save_result(path: Path, result, extra: dict[str, Any]) -> dict[str, Any]:
    arrays = {
        field.name: getattr(result, field.name)
        for field in dataclasses.fields(result)
        if field.name != "config" and getattr(result, field.name) is not None
    }
    np.savez_compressed(path / "final.npz", **arrays)
    summary = {**result.summary(), **extra}
    _write_json(path / "summary.json", summary)
    return summary


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Train (unless a reference) and evaluate one learner x seed; returns its summary."""
    import torch

    from sb3_gaxnet.evaluation import RandomPolicy, evaluate

    torch.set_num_threads(1)
    path = spec.path
    path.mkdir(parents=True, exist_ok=True)
    config = UAVURLLCConfig(**env_kwargs(spec.variant))
    start = time.time()
    command = "python -m sb3_gaxnet.benchmark " + " ".join(
        shlex.quote(a)
        for a in [
            "--learners",
            spec.learner,
            "--variants",
            spec.variant,
            "--hparams",
            spec.hparams,
            "--seeds",
            str(spec.seed + 1),
            "--episodes",
            str(spec.episodes),
            "--out",
            spec.out,
        ]
    )
    (path / "command.txt").write_text(command + "\n")
    if spec.learner in REFERENCES:
        policy = GreedyChasePolicy(config) if spec.learner == "greedy" else RandomPolicy(spec.seed)
        _write_json(path / "config.json", {"learner": spec.learner, "variant": spec.variant, "seed": spec.seed})
        result = evaluate(policy, spec.final_episodes, seed=FINAL_SEED, config=config)
        return _save_result(path, result, {"wall_time_s": time.time() - start, "learner": spec.learner, "seed": spec.seed})

    model, actor, hyperparams = _build(spec, config)
    _write_json(
        path / "config.json", {**dataclasses.asdict(spec), "hyperparams": hyperparams, "env_kwargs": env_kwargs(spec.variant)}
    )
    agents_per_entry = config.n_uavs if spec.learner == "ps_ppo" else 1  # PS-PPO: one VecEnv entry per UAV
    callback = _EvaluationCallback(spec, config, actor, agents_per_entry)
    model.learn(spec.episodes * config.episode_length * agents_per_entry, callback=callback)
    result = evaluate(actor(model), spec.final_episodes, seed=FINAL_SEED, config=config)
    return _save_result(path, result, {"wall_time_s": time.time() - start, "learner": spec.learner, "seed": spec.seed})


class _EvaluationCallback(BaseCallback):
    """Greedy evaluation (and an atomic checkpoint) every ``eval_every`` completed training iterations."""

    def __init__(self, spec: RunSpec, config: UAVURLLCConfig, actor, agents_per_entry: int) -> None:
        super().__init__()
        self.spec, self.config, self.actor, self.agents_per_entry = spec, config, actor, agents_per_entry
        self.episodes, self.iterations, self.curve = 0, [], []

    def _evaluate(self) -> None:
        from sb3_gaxnet.evaluation import evaluate

        result = evaluate(self.actor(self.model), self.spec.eval_episodes, seed=EVAL_SEED, config=self.config)
        self.iterations.append(self.episodes)
        self.curve.append(result.returns)
        path = self.spec.path
        np.savez(path / "evaluations.npz", iterations=np.array(self.iterations), returns=np.array(self.curve))
        self.model.save(path / "model.zip")
        _write_json(path / "progress.json", {"iteration": self.episodes, "return": float(result.returns.mean())})

    def _on_training_start(self) -> None:
        self._evaluate()

    def _on_step(self) -> bool:
        finished = int(np.sum(self.locals["dones"]))
        if finished:
            before = self.episodes // self.spec.eval_every
            self.episodes += finished // self.agents_per_entry
            due = self.episodes // self.spec.eval_every > before or self.episodes >= self.spec.episodes
            if due and self.iterations[-1] != self.episodes:
                self._evaluate()
        return True


def _build(spec: RunSpec, config: UAVURLLCConfig):
    """The model, a function making its joint-env actor, and the hyperparameters used."""
    from stable_baselines3.common.vec_env import VecMonitor

    zoo_file, policy = TRAINED[spec.learner]
    if spec.hparams == "fast" and spec.learner != "ps_ppo":
        zoo_file += "_fast"
    params = {**load_hyperparams(zoo_file, spec.env_id), **dict(spec.overrides)}
    params.pop("n_timesteps", None)
    n_envs = params.pop("n_envs", 1)
    monitor = str(spec.path / "monitor.csv")
    if spec.learner == "ps_ppo":
        from stable_baselines3 import PPO

        from sb3_gaxnet.ps_ppo import SharedPolicyActor, make_ps_ppo_env

        env = make_ps_ppo_env(n_envs, seed=spec.seed, **env_kwargs(spec.variant))
        env = VecMonitor(env.venv, filename=monitor)  # replace the plain VecMonitor by one that writes the file
        model = PPO(params.pop("policy"), env, seed=spec.seed, device="cpu", **params)
        return model, SharedPolicyActor, {**params, "n_envs": n_envs}
    from sb3_gaxnet import GAXNetQMIX
    from uav_urllc import UAVURLLCVecEnv

    venv = UAVURLLCVecEnv(n_envs, config=config)
    venv.seed(spec.seed)
    params["policy"] = policy
    model = GAXNetQMIX(env=VecMonitor(venv, filename=monitor), seed=spec.seed, device="cpu", **params)
    return model, lambda m: m, {**params, "n_envs": n_envs}


# ---------------------------------------------------------------------------------------------- aggregation
def aggregate(out: str, variant: str, hparams: str, learners: list[str]) -> str:
    """Write ``results.md``, ``results.csv`` and the figures of a variant and setting from its finished runs."""
    from sb3_gaxnet import plotting
    from sb3_gaxnet.evaluation import EvaluationResult

    root = Path(out) / variant / hparams
    config = UAVURLLCConfig(**env_kwargs(variant))
    figures = root / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    rows, curves, finals = [], {}, {}
    references = {}
    for learner in learners:
        runs = sorted((root / learner).glob("seed_*/summary.json"))
        if not runs:
            continue
        summaries = [json.loads(p.read_text()) for p in runs]
        label = LABELS[learner]
        row = {"learner": label, "seeds": len(summaries)}
        for key, name in (
            ("return_mean", "return"),
            ("collisions_per_episode", "collisions"),
            ("time_in_range_frac", "in_range"),
            ("latency_mean_capped_us", "latency_us"),
            ("latency_mean_capped_us_after_arrival", "latency_after_arrival_us"),
            ("reliability_ok_frac", "reliability"),
            ("sr_asymmetry_mse", "sr_asymmetry_mse"),
            ("attention_asymmetry_mse", "attention_asymmetry_mse"),
            ("wall_time_s", "wall_time_s"),
        ):
            row[name] = plotting.bootstrap_ci([s.get(key, float("nan")) for s in summaries])
        rows.append(row)
        if learner in REFERENCES:
            references[label] = row["return"][0]
        evaluations = [run.parent / "evaluations.npz" for run in runs]  # finished runs only
        loaded = [np.load(p) for p in evaluations if p.exists()]
        if loaded:
            k = min(len(d["iterations"]) for d in loaded)
            curves[label] = (loaded[0]["iterations"][:k], np.array([d["returns"][:k].mean(axis=1) for d in loaded]))
        with np.load(runs[0].parent / "final.npz") as data:
            finals[label] = EvaluationResult(config=config, **{key: data[key] for key in data.files})
    columns = [
        ("learner", "learner", "{}"),
        ("seeds", "seeds", "{}"),
        ("return", "final return", "{:.1f}"),
        ("collisions", "collisions / episode", "{:.2f}"),
        ("in_range", "slots in range", "{:.2f}"),
        ("latency_us", "mean latency [us]", "{:.0f}"),
        ("latency_after_arrival_us", "latency after arrival [us]", "{:.1f}"),
        ("reliability", "slots at 1e-7", "{:.2f}"),
        ("wall_time_s", "wall time [s]", "{:.0f}"),
    ]
    table = plotting.results_table(rows, columns)
    (root / "results.md").write_text(table + "\n")
    plotting.write_csv(rows, root / "results.csv")
    if curves:
        plotting.plot_learning_curves(curves, references, figures / "learning_curves.png")
    trained = {label: result for label, result in finals.items() if label not in references}
    if finals:
        plotting.plot_trajectories(finals, figures / "trajectories.png")
        plotting.plot_urllc_per_slot(finals, figures / "urllc_per_slot.png")
    if any(result.attention is not None for result in trained.values()):
        plotting.plot_attention(trained, figures / "attention.png")
    comparison = paper_comparison({row["learner"]: row for row in rows}, curves)
    if comparison:
        (root / "paper_comparison.md").write_text(comparison + "\n")
        table += "\n\n" + comparison
    return table


def paper_comparison(rows: dict[str, dict[str, Any]], curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """The paper's claims (Sec. IV) next to what the runs measured (Markdown); empty without GAXNet and QMIX."""
    from sb3_gaxnet import plotting

    gax, qmix = rows.get(LABELS["gaxnet"]), rows.get(LABELS["qmix"])
    if gax is None or qmix is None:
        return ""

    def fmt(interval: tuple[float, float, float], spec: str = "{:.1f}") -> str:
        return plotting.results_table([{"v": interval}], [("v", "v", spec)]).splitlines()[-1].strip("| ")

    lines = ["| the paper | measured here (IQM over seeds [95% bootstrap CI]) |", "| --- | --- |"]
    lines.append(f"| GAXNet converges near 26 | final return {fmt(gax['return'])} |")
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
            common, gi, qi = np.intersect1d(x, qx, return_indices=True)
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
            f"{fmt(attention['attention_asymmetry_mse'], '{:.3f}')} without exchange (w of AttentionPolicy), "
            f"{fmt(gax['sr_asymmetry_mse'], '{:.3f}')} with (wbar of GAXNetPolicy) |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------- command line
def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m sb3_gaxnet.benchmark", description=__doc__.split("\n\n")[0])
    parser.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=LEARNERS)
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["paper"],
        choices=list(VARIANTS),
        help="task variants (paper: UAVURLLC-v0; the others are beyond the paper)",
    )
    parser.add_argument(
        "--hparams",
        nargs="+",
        default=["paper"],
        choices=["paper", "fast"],
        help="paper: zoo_configs/<algo>.yml (Table I); fast: <algo>_fast.yml (tuned, batched)",
    )
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0 .. n-1")
    parser.add_argument("--episodes", type=int, default=5000, help="training iterations of one episode (paper: 5000)")
    parser.add_argument("--eval-every", type=int, default=100, help="iterations between greedy evaluations")
    parser.add_argument("--eval-episodes", type=int, default=20, help="episodes per evaluation during training")
    parser.add_argument("--final-episodes", type=int, default=100, help="episodes of the final evaluation")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)), help="parallel processes")
    parser.add_argument("--out", default="benchmark_runs", help="output folder")
    parser.add_argument("--aggregate-only", action="store_true", help="only rebuild tables and figures")
    parser.add_argument("--smoke", action="store_true", help="a tiny budget to check the pipeline (2 seeds, 20 episodes)")
    args = parser.parse_args(argv)
    if args.smoke:
        args.seeds, args.episodes, args.eval_every, args.eval_episodes, args.final_episodes = 2, 20, 10, 4, 4
    for name in ("seeds", "episodes", "eval_every", "eval_episodes", "final_episodes", "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    specs = [
        RunSpec(
            learner,
            variant,
            seed,
            args.episodes,
            args.eval_every,
            args.eval_episodes,
            args.final_episodes,
            args.out,
            hparams,
            SMOKE_OVERRIDES.get(learner, ()) if args.smoke else (),
        )
        for variant in args.variants
        for hparams in args.hparams
        for seed in range(args.seeds)
        for learner in args.learners
    ]
    todo = [spec for spec in specs if not (spec.path / "summary.json").exists()]
    if not args.aggregate_only:
        print(
            f"{len(specs)} runs, {len(specs) - len(todo)} already done, {len(todo)} to do on {args.workers} workers",
            flush=True,
        )
        _run_all(todo, args.workers)
    for variant in args.variants:
        for hparams in args.hparams:
            print(f"\n## {variant} ({VARIANTS[variant]}), {hparams} hyperparameters\n")
            print(aggregate(args.out, variant, hparams, args.learners))
            print(f"\nTables and figures in {Path(args.out) / variant / hparams}")


def _run_all(todo: list[RunSpec], workers: int) -> None:
    from tqdm import tqdm

    if not todo:
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool, tqdm(total=len(todo), unit="run") as bar:
        futures = {pool.submit(run_one, spec): spec for spec in todo}
        for future in concurrent.futures.as_completed(futures):
            spec = futures[future]
            summary = future.result()
            bar.write(
                f"{spec.variant}/{spec.hparams}/{spec.learner}/seed_{spec.seed}: return {summary['return_mean']:.2f}, "
                f"collisions {summary['collisions_per_episode']:.2f}, {summary['wall_time_s']:.0f} s"
            )
            bar.update()


if __name__ == "__main__":
    main(sys.argv[1:])
