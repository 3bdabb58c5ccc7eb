"""The runs of ``python -m sb3_gaxnet.reproduce``: one learner x variant x seed, trained and evaluated.

Learners: GAXNet (``GAXNetPolicy``), attention without exchange (``AttentionPolicy``), QMIX
(``RNNPolicy``), parameter-sharing PPO (SuperSuit + SB3 PPO) and its MAPPO-style variant with a
state critic (:class:`sb3_gaxnet.ps_ppo.MAPPO`); references: the greedy chase and uniformly random
play. Hyperparameters come from the packaged Zoo files (``zoo_configs/``, keyed by env id).

A run writes to ``<out>/<variant>/<hparams>/<learner>/seed_<k>/``: ``config.json`` (its
:meth:`RunSpec.identity` and the hyperparameters), ``command.txt``, ``monitor.csv``,
``evaluations.npz`` (greedy evaluations during training), ``model.zip`` (checkpointed at every
evaluation, atomically), ``final.npz`` and ``summary.json`` (the final evaluation, with the identity).

**Provenance.** A run is identified by everything that determines it (:meth:`RunSpec.identity`:
learner, variant, seed, budget, evaluation settings, the resolved hyperparameters, the env's
config and the package version). A finished run counts as done only if its stored identity equals
the one asked for; :func:`check_done` says what differs otherwise.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from sb3_gaxnet.common.save_util import atomic_save
from uav_urllc import GreedyChasePolicy, UAVURLLCConfig, UAVURLLCVecEnv

#: Task variants and their env ids (registered by ``uav_urllc``).
VARIANTS = {
    "paper": "UAVURLLC-v0",
    "random_init": "UAVURLLCRandomInit-v0",
    "uav6": "UAVURLLC6-v0",
    "uav8": "UAVURLLC8-v0",
}
#: Learners: (Zoo file, policy override); the PPO learners and the references are handled apart.
TRAINED = {
    "gaxnet": ("gaxnet_qmix", "GAXNetPolicy"),
    "attention": ("gaxnet_qmix", "AttentionPolicy"),
    "qmix": ("qmix", "RNNPolicy"),
    "ps_ppo": ("ppo", None),
    "mappo": ("mappo", None),
}
#: Learners trained by SB3's PPO on the per-agent VecEnv of :func:`sb3_gaxnet.ps_ppo.make_ps_ppo_env`.
PPO_LEARNERS = ("ps_ppo", "mappo")
REFERENCES = ("greedy", "random")
LEARNERS = (*TRAINED, *REFERENCES)
LABELS = {
    "gaxnet": "GAXNet",
    "attention": "Attention (no exchange)",
    "qmix": "QMIX",
    "ps_ppo": "PS-PPO",
    "mappo": "MAPPO-style PPO",
    "greedy": "greedy chase",
    "random": "random",
}
#: ``--smoke``: batches small enough to train within a 20-episode budget.
SMOKE_OVERRIDES = {
    "gaxnet": (("batch_size", 4), ("buffer_size", 50)),
    "attention": (("batch_size", 4), ("buffer_size", 50)),
    "qmix": (("batch_size", 4), ("buffer_size", 50)),
    "ps_ppo": (("n_steps", 20), ("batch_size", 64)),
    "mappo": (("n_steps", 20), ("batch_size", 64)),
}
#: ``--hparams`` -> suffix of the Zoo file: ``paper`` (Table I), ``fast`` (tuned by hand on seed 0),
#: ``tuned`` (the recommended configurations, tuned by ``python -m sb3_gaxnet.tune`` on seeds 0 to 2).
HPARAMS = {"paper": "", "fast": "_fast", "tuned": "_tuned"}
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
    hparams: str = "paper"  # which Zoo files: see HPARAMS
    overrides: tuple[tuple[str, Any], ...] = ()  # hyperparameters replacing the Zoo file's (``--smoke``)

    @property
    def env_id(self) -> str:
        return VARIANTS[self.variant]

    @property
    def path(self) -> Path:
        return Path(self.out) / self.variant / self.hparams / self.learner / f"seed_{self.seed}"

    def hyperparams(self) -> dict[str, Any]:
        """The resolved hyperparameters of a trained learner: its Zoo file's, with the overrides ({} for a reference)."""
        from sb3_gaxnet.zoo import load_hyperparams

        if self.learner in REFERENCES:
            return {}
        zoo_file, policy = TRAINED[self.learner]
        zoo_file += HPARAMS[self.hparams]
        params = {**load_hyperparams(zoo_file, self.env_id), **dict(self.overrides)}
        params.pop("n_timesteps", None)
        if policy is not None:
            params["policy"] = policy
        return params

    def config(self) -> UAVURLLCConfig:
        """The task of the run: the variant's, with the env options of its hyperparameters (``env_kwargs``)."""
        options = self.hyperparams().get("env_kwargs") or {}
        return UAVURLLCConfig(**{**env_kwargs(self.variant), **options})

    def identity(self) -> dict[str, Any]:
        """Everything that determines the run's result, as JSON values (the output folder is not part of it).

        A reference is not trained: its identity leaves out the training budget and hyperparameters.
        """
        import sb3_gaxnet

        identity: dict[str, Any] = {
            "learner": self.learner,
            "variant": self.variant,
            "seed": self.seed,
            "final_episodes": self.final_episodes,
            "env_kwargs": env_kwargs(self.variant),
            "version": sb3_gaxnet.__version__,
        }
        if self.learner not in REFERENCES:
            identity.update(
                episodes=self.episodes,
                eval_every=self.eval_every,
                eval_episodes=self.eval_episodes,
                hparams=self.hparams,
                hyperparams=self.hyperparams(),
            )
        return json.loads(json.dumps(identity, default=str))  # tuples as lists, as read back from JSON


def env_kwargs(variant: str) -> dict[str, Any]:
    """The config overrides of a variant's env id."""
    import gymnasium as gym

    return dict(gym.spec(VARIANTS[variant]).kwargs)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON, atomically."""
    atomic_save(path, lambda target: Path(target).write_text(json.dumps(data, indent=2, default=str)), "json")


def check_done(spec: RunSpec) -> bool:
    """Whether ``spec`` has finished: its ``summary.json`` exists and holds the same identity (any spec
    with a ``path`` and an ``identity()``, e.g. :class:`~sb3_gaxnet.reproduce.cooperative.CooperativeRunSpec`).

    :raises ValueError: a finished run at the same path has another identity (the message names the differences)
    """
    path = spec.path / "summary.json"
    if not path.exists():
        return False
    stored = json.loads(path.read_text()).get("identity")
    expected = spec.identity()
    if stored == expected:
        return True
    if stored is None:
        differences = ["it has no identity (written by an older version)"]
    else:
        keys = sorted(set(stored) | set(expected))
        differences = [
            f"{key}: stored {stored.get(key)!r}, asked {expected.get(key)!r}"
            for key in keys
            if stored.get(key) != expected.get(key)
        ]
    raise ValueError(f"{spec.path} holds a finished run that differs from the one asked for ({'; '.join(differences)})")


def _save_result(path: Path, result, extra: dict[str, Any]) -> dict[str, Any]:
    arrays = {
        field.name: getattr(result, field.name)
        for field in dataclasses.fields(result)
        if field.name != "config" and getattr(result, field.name) is not None
    }
    np.savez_compressed(path / "final.npz", **arrays)
    summary = {**result.summary(), **extra}
    write_json(path / "summary.json", summary)
    return summary


def _command(spec: RunSpec) -> str:
    """The command that (re)runs ``spec`` alone (with the other seeds below it)."""
    arguments = ["--learners", spec.learner, "--variants", spec.variant, "--hparams", spec.hparams]
    arguments += ["--first-seed", str(spec.seed), "--seeds", "1", "--episodes", str(spec.episodes)]
    arguments += ["--eval-every", str(spec.eval_every)]
    arguments += ["--eval-episodes", str(spec.eval_episodes), "--final-episodes", str(spec.final_episodes)]
    arguments += ["--out", spec.out]
    return "python -m sb3_gaxnet.reproduce " + " ".join(shlex.quote(a) for a in arguments)


def _start_run(spec: RunSpec) -> dict[str, Any]:
    """Prepare a run's folder (a rerun is unfinished until it ends) and write its command and config; its identity."""
    path = spec.path
    (path / "summary.json").unlink(missing_ok=True)
    path.mkdir(parents=True, exist_ok=True)
    identity = spec.identity()
    (path / "command.txt").write_text(_command(spec) + "\n")
    write_json(path / "config.json", {**identity, "out": spec.out})
    return identity


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Train (unless a reference) and evaluate one learner x seed from scratch; returns its summary."""
    import torch

    from sb3_gaxnet.evaluation import RandomPolicy, evaluate

    torch.set_num_threads(1)
    start = time.time()
    identity = _start_run(spec)
    config = spec.config()
    if spec.learner in REFERENCES:
        policy = GreedyChasePolicy(config) if spec.learner == "greedy" else RandomPolicy(spec.seed)
        result = evaluate(policy, spec.final_episodes, seed=FINAL_SEED, config=config)
    else:
        model, actor = build_learner(spec.learner, spec.hyperparams(), spec.seed, config, str(spec.path / "monitor.csv"))
        agents_per_entry = config.n_uavs if spec.learner in PPO_LEARNERS else 1  # PPO: one VecEnv entry per UAV
        callback = _EvaluationCallback(spec, config, actor, agents_per_entry)
        model.learn(spec.episodes * config.episode_length * agents_per_entry, callback=callback)
        result = evaluate(actor(model), spec.final_episodes, seed=FINAL_SEED, config=config)
    extra = {"wall_time_s": time.time() - start, "learner": spec.learner, "seed": spec.seed, "identity": identity}
    return _save_result(spec.path, result, extra)


def run_population(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The runs ``specs`` of one value learner that differ only in their seeds, trained as one
    :class:`~sb3_gaxnet.Population`; each run's files are those :func:`run_one` writes (replica k is the run
    of its seed alone), with the population's wall time divided among them. Returns their summaries."""
    import torch

    from sb3_gaxnet.evaluation import evaluate

    different = {(spec.learner, spec.variant, spec.hparams, spec.overrides, spec.episodes) for spec in specs}
    if len(different) != 1 or specs[0].learner in (*REFERENCES, *PPO_LEARNERS):
        raise ValueError(f"a population trains one value learner's runs that differ only in seed, got {sorted(different)}")
    torch.set_num_threads(1)
    start = time.time()
    identities = [_start_run(spec) for spec in specs]
    config = specs[0].config()
    monitor_files = {spec.seed: str(spec.path / "monitor.csv") for spec in specs}
    population = build_population(specs[0].hyperparams(), list(monitor_files), config, monitor_files)
    callbacks = [_EvaluationCallback(spec, config, value_actor, 1) for spec in specs]
    population.learn(specs[0].episodes * config.episode_length, callback=callbacks)
    wall_time = (time.time() - start) / len(specs)
    summaries = []
    for spec, model, identity in zip(specs, population.models, identities):
        result = evaluate(model, spec.final_episodes, seed=FINAL_SEED, config=config)
        extra = {"wall_time_s": wall_time, "population": len(specs), "learner": spec.learner, "seed": spec.seed}
        summaries.append(_save_result(spec.path, result, {**extra, "identity": identity}))
    return summaries


class PeriodicEvaluation(BaseCallback):
    """Calls ``evaluation(episodes)`` after every ``every`` completed training episodes and at the end of
    the ``budget`` (in episodes), and once at the start if ``at_start``. An episode is counted when it
    ends in a VecEnv entry, divided by ``agents_per_entry`` (PPO's VecEnv has one entry per agent)."""

    def __init__(self, every: int, budget: int, agents_per_entry: int, evaluation, at_start: bool = False) -> None:
        super().__init__()
        self.every, self.budget, self.agents_per_entry = every, budget, agents_per_entry
        self.evaluation, self.at_start = evaluation, at_start
        self.episodes, self.evaluated = 0, -1

    def _evaluate(self) -> None:
        self.evaluated = self.episodes
        self.evaluation(self.episodes)

    def _on_training_start(self) -> None:
        if self.at_start:
            self._evaluate()

    def _on_step(self) -> bool:
        finished = int(np.sum(self.locals["dones"]))
        if finished:
            before = self.episodes // self.every
            self.episodes += finished // self.agents_per_entry
            due = self.episodes // self.every > before or self.episodes >= self.budget
            if due and self.evaluated != self.episodes:
                self._evaluate()
        return True


class _EvaluationCallback(PeriodicEvaluation):
    """Greedy evaluation (and an atomic checkpoint) at the start and every ``eval_every`` completed training iterations."""

    def __init__(self, spec: RunSpec, config: UAVURLLCConfig, actor, agents_per_entry: int) -> None:
        super().__init__(spec.eval_every, spec.episodes, agents_per_entry, self._save_evaluation, at_start=True)
        self.spec, self.config, self.actor = spec, config, actor
        self.iterations, self.curve = [], []

    def _save_evaluation(self, episodes: int) -> None:
        from sb3_gaxnet.evaluation import evaluate

        result = evaluate(self.actor(self.model), self.spec.eval_episodes, seed=EVAL_SEED, config=self.config)
        self.iterations.append(episodes)
        self.curve.append(result.returns)
        path = self.spec.path
        np.savez(path / "evaluations.npz", iterations=np.array(self.iterations), returns=np.array(self.curve))
        self.model.save(path / "model.zip")
        write_json(path / "progress.json", {"iteration": episodes, "return": float(result.returns.mean())})


def build_learner(learner: str, params: dict[str, Any], seed: int, config: UAVURLLCConfig, monitor_file: str | None = None):
    """A trained learner's model on the task ``config`` with the Zoo-style hyperparameters ``params``
    (their ``env_kwargs`` are expected in ``config``), and a function making its joint-env actor."""
    from sb3_gaxnet.zoo import constructor_arguments

    arguments, n_envs, _ = constructor_arguments(params)
    if learner in PPO_LEARNERS:
        from stable_baselines3 import PPO

        from sb3_gaxnet.ps_ppo import MAPPO, SharedPolicyActor, make_ps_ppo_env

        normalize = arguments.pop("normalize", False)
        with_state = learner == "mappo"
        env = make_ps_ppo_env(
            n_envs, seed=seed, with_state=with_state, normalize=normalize, monitor_file=monitor_file, config=config
        )
        algorithm = MAPPO if with_state else PPO
        return algorithm(arguments.pop("policy"), env, seed=seed, device="cpu", **arguments), SharedPolicyActor
    from sb3_gaxnet import GAXNetQMIX

    model = GAXNetQMIX(env=_uav_vec_env(n_envs, config, seed, monitor_file), seed=seed, device="cpu", **arguments)
    return model, value_actor


def value_actor(model):
    """A value learner's joint-env actor: the model itself (its ``predict`` takes the joint observations)."""
    return model


def build_population(
    params: dict[str, Any], seeds: list[int], config: UAVURLLCConfig, monitor_files: dict[int, str] | None = None
):
    """A value learner's :class:`~sb3_gaxnet.Population`, one replica per seed, each replica the model
    :func:`build_learner` makes for its seed (``monitor_files``: a monitor file per seed)."""
    from sb3_gaxnet import GAXNetQMIX, Population
    from sb3_gaxnet.zoo import constructor_arguments

    arguments, n_envs, _ = constructor_arguments(params)

    def env_of(seed: int) -> VecEnv:
        return _uav_vec_env(n_envs, config, seed, None if monitor_files is None else monitor_files[seed])

    return Population(GAXNetQMIX, env_of, seeds=seeds, device="cpu", **arguments)


def _uav_vec_env(n_envs: int, config: UAVURLLCConfig, seed: int, monitor_file: str | None) -> VecEnv:
    """The value learners' training env: the batched task, seeded, with a monitor file."""
    venv = UAVURLLCVecEnv(n_envs, config=config)
    venv.seed(seed)
    return VecMonitor(venv, filename=monitor_file)
