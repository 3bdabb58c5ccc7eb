"""``python -m sb3_gaxnet.reproduce.cooperative``: the value learners on a standard cooperative benchmark.

QMIX, VDN and GAXNet (and the uniformly random policy) x seeds on any joint env id with entries in
the Zoo files, by default MPE's cooperative navigation (``MPESimpleSpread-v4``, the ``mpe`` extra).
The budget counts joint env steps (MPE's 200 000 steps are 8 000 episodes of 25 steps). VDN is
QMIX's Zoo entry with ``mixer: vdn``, so the two differ in the mixer alone.

The **return** of an episode is the sum over its steps of the joint env's reward; for the MPE
tasks of :mod:`sb3_gaxnet.mpe` that is the sum over agents of their rewards (MPE's usual return).
Each run greedily evaluates ``--eval-episodes`` episodes (seeds 10 000 and up, the same for every
learner and evaluation) every ``--eval-every`` steps and ``--final-episodes`` episodes (seeds
20 000 and up) at the end, writing to ``<out>/<env id>/<learner>/seed_<k>/``: ``config.json``,
``monitor.csv``, ``evaluations.npz``, ``model.zip`` (checkpointed at every evaluation),
``final.npz`` and ``summary.json``. Finished runs with the same identity are kept, as in
:mod:`sb3_gaxnet.reproduce.cli`. The tables (IQM over seeds with 95 % bootstrap intervals),
``seeds.csv`` and the learning curves go to ``<out>/<env id>/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_gaxnet.reproduce.reports import TABLE_COLUMNS
from sb3_gaxnet.reproduce.runs import EVAL_SEED, FINAL_SEED, write_json

#: Learners: (Zoo file, hyperparameter overrides); ``random`` is the reference.
LEARNERS: dict[str, tuple[str, dict[str, Any]] | None] = {
    "qmix": ("qmix", {}),
    "vdn": ("qmix", {"mixer": "vdn"}),
    "gaxnet": ("gaxnet_qmix", {}),
    "random": None,
}
LABELS = {"qmix": "QMIX", "vdn": "VDN", "gaxnet": "GAXNet", "random": "random"}
DEFAULT_ENV = "MPESimpleSpread-v4"
DEFAULT_OUT = "benchmark_runs_cooperative"
#: Columns of ``results.md``: the UAV tables' columns that are not about the UAV task.
COLUMNS = [
    column for column in TABLE_COLUMNS if column[0] in ("learner", "seeds", "return", "best_eval", "last5_eval", "wall_time_s")
]


@dataclasses.dataclass(frozen=True)
class CooperativeRunSpec:
    """One learner x seed on a joint env id (budgets in joint env steps)."""

    learner: str
    env_id: str
    seed: int
    steps: int
    eval_every: int
    eval_episodes: int
    final_episodes: int
    out: str
    overrides: tuple[tuple[str, Any], ...] = ()  # hyperparameters replacing the Zoo entry's (``--smoke``)

    @property
    def path(self) -> Path:
        return Path(self.out) / self.env_id / self.learner / f"seed_{self.seed}"

    def hyperparams(self) -> dict[str, Any]:
        """The Zoo entry of the learner for the env id, with the learner's and the spec's overrides ({} for random)."""
        from sb3_gaxnet.zoo import load_hyperparams

        if LEARNERS[self.learner] is None:
            return {}
        zoo_file, overrides = LEARNERS[self.learner]
        params = {**load_hyperparams(zoo_file, self.env_id, fallback=None), **overrides, **dict(self.overrides)}
        params.pop("n_timesteps", None)
        return params

    def identity(self) -> dict[str, Any]:
        """Everything that determines the result (as :meth:`sb3_gaxnet.reproduce.runs.RunSpec.identity`)."""
        import sb3_gaxnet

        identity: dict[str, Any] = {
            "learner": self.learner,
            "env_id": self.env_id,
            "seed": self.seed,
            "final_episodes": self.final_episodes,
            "version": sb3_gaxnet.__version__,
        }
        if LEARNERS[self.learner] is not None:
            identity.update(
                steps=self.steps, eval_every=self.eval_every, eval_episodes=self.eval_episodes, hyperparams=self.hyperparams()
            )
        return json.loads(json.dumps(identity, default=str))


def evaluate_returns(policy, env_id: str, episodes: int, seed: int, env_kwargs: dict | None = None) -> np.ndarray:
    """Greedy returns of ``episodes`` episodes of ``env_id``, episode i seeded ``seed + i`` (SB3's
    ``evaluate_policy``, one episode per environment of a ``DummyVecEnv``)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    env = make_vec_env(env_id, n_envs=episodes, seed=seed, env_kwargs=env_kwargs)
    try:
        returns, _ = evaluate_policy(policy, env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True)
    finally:
        env.close()
    return np.asarray(returns, dtype=np.float64)


class _EvaluationCallback(BaseCallback):
    """Greedy evaluation (and an atomic checkpoint) at the start and every ``eval_every`` joint steps."""

    def __init__(self, spec: CooperativeRunSpec, env_kwargs: dict) -> None:
        super().__init__()
        self.spec, self.env_kwargs = spec, env_kwargs
        self.steps: list[int] = []
        self.curve: list[np.ndarray] = []

    def _evaluate(self) -> None:
        spec = self.spec
        returns = evaluate_returns(self.model, spec.env_id, spec.eval_episodes, EVAL_SEED, self.env_kwargs)
        self.steps.append(self.num_timesteps)
        self.curve.append(returns)
        np.savez(spec.path / "evaluations.npz", steps=np.array(self.steps), returns=np.array(self.curve))
        self.model.save(spec.path / "model.zip")
        write_json(spec.path / "progress.json", {"steps": self.num_timesteps, "return": float(returns.mean())})

    def _on_training_start(self) -> None:
        self._evaluate()

    def _on_step(self) -> bool:
        every, now = self.spec.eval_every, self.num_timesteps
        due = now // every > self.steps[-1] // every or now >= self.spec.steps
        if due and self.steps[-1] != now:
            self._evaluate()
        return True


def run_one(spec: CooperativeRunSpec) -> dict[str, Any]:
    """Train (unless random) and evaluate one learner x seed from scratch; returns its summary."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.evaluation import RandomPolicy
    from sb3_gaxnet.zoo import constructor_arguments

    torch.set_num_threads(1)
    path = spec.path
    (path / "summary.json").unlink(missing_ok=True)  # a rerun (--force) is unfinished until it ends
    path.mkdir(parents=True, exist_ok=True)
    start, identity = time.time(), spec.identity()
    write_json(path / "config.json", {**identity, "out": spec.out})
    if LEARNERS[spec.learner] is None:
        probe = gym.make(spec.env_id)
        policy = RandomPolicy(spec.seed, n_actions=int(probe.action_space.nvec[0]))
        probe.close()
        env_kwargs: dict = {}
    else:
        params, n_envs, env_kwargs = constructor_arguments(spec.hyperparams())
        env = DummyVecEnv([lambda: gym.make(spec.env_id, **env_kwargs)] * n_envs)
        env.seed(spec.seed)  # env i's first episode has seed + i
        env = VecMonitor(env, filename=str(path / "monitor.csv"))
        policy = GAXNetQMIX(env=env, seed=spec.seed, device="cpu", **params)
        policy.learn(spec.steps, callback=_EvaluationCallback(spec, env_kwargs))
    returns = evaluate_returns(policy, spec.env_id, spec.final_episodes, FINAL_SEED, env_kwargs)
    np.savez_compressed(path / "final.npz", returns=returns)
    summary = {
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "wall_time_s": time.time() - start,
        "learner": spec.learner,
        "seed": spec.seed,
        "identity": identity,
    }
    write_json(path / "summary.json", summary)
    return summary


def aggregate(specs: list[CooperativeRunSpec], root: Path) -> str:
    """Write ``results.md``, ``results.csv``, ``seeds.csv`` and ``figures/learning_curves.png`` under
    ``root`` from the finished runs among ``specs``; returns the Markdown table."""
    from sb3_gaxnet.reproduce.figures import plot_learning_curves
    from sb3_gaxnet.reproduce.reports import results_table, write_csv
    from sb3_gaxnet.reproduce.statistics import bootstrap_ci

    rows, seeds, curves, references = [], [], {}, {}
    for learner in dict.fromkeys(spec.learner for spec in specs):
        runs = [spec.path for spec in specs if spec.learner == learner and (spec.path / "summary.json").exists()]
        if not runs:
            continue
        summaries = [json.loads((run / "summary.json").read_text()) for run in runs]
        label = LABELS[learner]
        row: dict[str, Any] = {"learner": label, "seeds": len(runs)}
        row["return"] = bootstrap_ci([summary["return_mean"] for summary in summaries])
        row["wall_time_s"] = bootstrap_ci([summary["wall_time_s"] for summary in summaries])
        seeds += [{"learner": label, "seed": s["seed"], "return": s["return_mean"]} for s in summaries]
        evaluations = []
        for run in runs:
            if (run / "evaluations.npz").exists():
                with np.load(run / "evaluations.npz") as data:
                    evaluations.append((data["steps"], data["returns"].mean(axis=1)))
        if evaluations:
            row["best_eval"] = bootstrap_ci([curve.max() for _, curve in evaluations])
            row["last5_eval"] = bootstrap_ci([curve[-5:].mean() for _, curve in evaluations])
            k = min(len(steps) for steps, _ in evaluations)
            curves[label] = (evaluations[0][0][:k], np.array([curve[:k] for _, curve in evaluations]))
        else:
            references[label] = row["return"][0]
        rows.append(row)
    root.mkdir(parents=True, exist_ok=True)
    table = results_table(rows, COLUMNS)
    (root / "results.md").write_text(table + "\n")
    write_csv(rows, root / "results.csv")
    write_csv(seeds, root / "seeds.csv")
    if curves:
        plot_learning_curves(curves, references, root / "figures" / "learning_curves.png", xlabel="joint env steps")
    return table


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    from sb3_gaxnet.reproduce.cli import add_run_arguments, finish_run_arguments

    parser = argparse.ArgumentParser(prog="python -m sb3_gaxnet.reproduce.cooperative", description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default=DEFAULT_ENV, help="a joint env id with entries in the Zoo files")
    parser.add_argument("--learners", nargs="+", default=list(LEARNERS), choices=list(LEARNERS))
    parser.add_argument("--steps", type=int, default=200_000, help="training budget in joint env steps")
    parser.add_argument("--eval-every", type=int, default=10_000, help="joint env steps between greedy evaluations")
    add_run_arguments(parser, DEFAULT_OUT, eval_episodes=32)
    smoke = {"seeds": 2, "steps": 400, "eval_every": 200, "eval_episodes": 2, "final_episodes": 2}
    return finish_run_arguments(parser, parser.parse_args(argv), DEFAULT_OUT, smoke)


#: ``--smoke``: batches small enough to train within a 400-step budget.
SMOKE_OVERRIDES = (("batch_size", 4), ("buffer_size", 50), ("n_envs", 2))


def main(argv: list[str] | None = None) -> None:
    from sb3_gaxnet.reproduce.cli import run_all, todo_of

    args = parse_args(argv)
    specs = [
        CooperativeRunSpec(
            learner,
            args.env,
            seed,
            args.steps,
            args.eval_every,
            args.eval_episodes,
            args.final_episodes,
            args.out,
            SMOKE_OVERRIDES if args.smoke and LEARNERS[learner] is not None else (),
        )
        for seed in range(args.first_seed, args.first_seed + args.seeds)
        for learner in args.learners
    ]
    if not args.aggregate_only:
        todo = todo_of(specs, args.force)
        print(f"{len(specs)} runs, {len(specs) - len(todo)} already done, {len(todo)} to do on {args.workers} workers")
        run_all(todo, args.workers, run_one)
    root = Path(args.out) / args.env
    print(f"\n## {args.env}\n\n{aggregate(specs, root)}\nTables and figures in {root}")


if __name__ == "__main__":
    main(sys.argv[1:])
