"""The runs of the benchmark: one learner x task x seed, trained and evaluated, on any task of :mod:`sb3_gaxnet.tasks`.

The learners are those of :mod:`sb3_gaxnet.reproduce.learners`; hyperparameters come from the packaged
Zoo files (``zoo_configs/``, keyed by env id). A run writes to ``<out>/<variant>/<hparams>/<learner>/seed_<k>/``:
``config.json`` (its :meth:`RunSpec.identity` and the hyperparameters), ``command.txt``, ``monitor.csv``,
``evaluations.npz``, ``model.zip`` (checkpointed at every evaluation, atomically), ``final.npz`` and
``summary.json`` (the final evaluation, with the identity). ``evaluations.npz`` holds, for each greedy
evaluation during training, ``iterations`` (training episodes completed), ``timesteps`` (joint env steps),
``seconds`` (training seconds so far, the evaluations' time left out) and ``returns`` (one row of episode
returns per evaluation); files written before ``timesteps`` and ``seconds`` were recorded lack them.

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
import torch

from sb3_gaxnet.common.checkpoints import load_checkpoint, restore_checkpoint, save_checkpoint
from sb3_gaxnet.common.save_util import atomic_save
from sb3_gaxnet.reproduce.learners import (
    DERIVED,
    PPO_LEARNERS,
    TRAINED,
    build_learner,
    build_population,
    check_learner,
    constructor_defaults,
    entries_per_copy,
    is_trained,
    value_actor,
)
from sb3_gaxnet.reproduce.periodic import PeriodicEvaluation, TrainingClock
from sb3_gaxnet.tasks import Task, get_task
from sb3_gaxnet.zoo import load_hyperparams

#: The UAV task's variants and their env ids; a run's variant is one of them or any registered env id.
VARIANTS = {
    "paper": "UAVURLLC-v0",
    "random_init": "UAVURLLCRandomInit-v0",
    "uav6": "UAVURLLC6-v0",
    "uav8": "UAVURLLC8-v0",
}
#: ``--hparams`` -> suffix of the Zoo file ``zoo_configs/<algo><suffix>.yml``: ``paper`` (Table I), ``fast`` (tuned by
#: hand on seed 0), ``tuned`` (the recommended configurations, tuned by ``python -m sb3_gaxnet.tune`` on seeds 0 to 2);
#: None for no file: ``defaults``, the constructors' defaults (``GAXNetQMIX(env)``, ``PPO(policy, env)``) with only the
#: learner's policy given.
HPARAMS = {"paper": "", "fast": "_fast", "tuned": "_tuned", "defaults": None}
#: A trained run's training checkpoint (:mod:`sb3_gaxnet.common.checkpoints`), to continue from if it is stopped.
CHECKPOINT = "checkpoint.pt"
#: Wall seconds between a run's checkpoints (taken at evaluations; writing one costs about a second per 100 MB of replay).
CHECKPOINT_SECONDS = 600.0
EVAL_SEED = 10_000  # evaluation episodes are seeded apart from every training seed
FINAL_SEED = 20_000


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of the benchmark.

    :param learner: a trained learner (:data:`~sb3_gaxnet.reproduce.learners.TRAINED`,
        :data:`~sb3_gaxnet.reproduce.learners.DERIVED`) or a reference of the task
    :param variant: the task: a name of :data:`VARIANTS` or a registered env id (:mod:`sb3_gaxnet.tasks`)
    :param seed: the training seed
    :param budget: training episodes or joint env steps, as the task counts (:attr:`~sb3_gaxnet.tasks.Task.unit`)
    :param eval_every: training episodes or joint env steps between greedy evaluations
    :param eval_episodes: episodes of each greedy evaluation during training
    :param final_episodes: episodes of the final evaluation
    :param out: the output folder
    :param hparams: which Zoo files: see :data:`HPARAMS`
    :param overrides: hyperparameters replacing the Zoo file's (``--smoke``)
    :raises ValueError: the learner cannot run on the task (:func:`~sb3_gaxnet.reproduce.learners.check_learner`)
    """

    learner: str
    variant: str
    seed: int
    budget: int
    eval_every: int
    eval_episodes: int
    final_episodes: int
    out: str
    hparams: str = "paper"
    overrides: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        check_learner(self.learner, self.task)

    @property
    def env_id(self) -> str:
        return env_id_of(self.variant)

    @property
    def task(self) -> Task:
        return get_task(self.env_id)

    @property
    def path(self) -> Path:
        return Path(self.out) / self.variant / self.hparams / self.learner / f"seed_{self.seed}"

    def hyperparams(self) -> dict[str, Any]:
        """The resolved hyperparameters of a trained learner: its Zoo file's (none with ``hparams="defaults"``), with the
        overrides and the learner's policy ({} for a reference).

        :raises KeyError: the Zoo file has no entry for the env id (nor the task's fallback)
        """
        if not is_trained(self.learner):
            return {}
        trained, fixed = DERIVED.get(self.learner, (self.learner, ()))
        zoo_file, policy = TRAINED[trained]
        suffix = HPARAMS[self.hparams]
        zoo_params = (
            {} if suffix is None else load_hyperparams(zoo_file + suffix, self.env_id, fallback=self.task.zoo_fallback)
        )
        params = {**zoo_params, **dict(fixed), **dict(self.overrides)}
        params.pop("n_timesteps", None)
        params["policy"] = policy
        return params

    def config(self) -> Any:
        """The task of the run (:meth:`~sb3_gaxnet.tasks.Task.make_config`), with the env options of its
        hyperparameters (``env_kwargs``)."""
        return self.task.make_config(self.hyperparams().get("env_kwargs") or {})

    def identity(self) -> dict[str, Any]:
        """Everything that determines the run's result, as JSON values (the output folder is not part of it).

        A reference is not trained: its identity leaves out the training budget and hyperparameters. A task with a
        config dataclass (the UAV task's) adds the whole config, its defaults included, so that a change of a default
        refuses the runs made before it; a run of the constructors' defaults (``hparams="defaults"``) adds their
        defaults for the same reason (:func:`~sb3_gaxnet.reproduce.learners.constructor_defaults`). A Zoo file's run
        does not: what it names is its identity (studies' journals made before this keep matching).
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
        config = self.config()
        if dataclasses.is_dataclass(config):
            identity["task_config"] = dataclasses.asdict(config)
        if is_trained(self.learner):
            identity.update(
                {self.task.unit: self.budget},
                eval_every=self.eval_every,
                eval_episodes=self.eval_episodes,
                hparams=self.hparams,
                hyperparams=self.hyperparams(),
            )
            if self.hparams == "defaults":
                identity["constructor_defaults"] = constructor_defaults(self.learner, identity["hyperparams"]["policy"])
        return json.loads(json.dumps(identity, default=str))  # tuples as lists, as read back from JSON


def env_id_of(variant: str) -> str:
    """The env id of a variant: its entry of :data:`VARIANTS`, else the variant itself."""
    return VARIANTS.get(variant, variant)


def env_kwargs(variant: str) -> dict[str, Any]:
    """The config overrides of a variant's env id."""
    import gymnasium as gym

    return dict(gym.spec(env_id_of(variant)).kwargs)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON, atomically."""
    atomic_save(path, lambda target: Path(target).write_text(json.dumps(data, indent=2, default=str)), "json")


def check_done(spec: RunSpec, summary: Path | None = None) -> bool:
    """Whether ``spec`` has finished: its ``summary.json`` exists and holds the same identity.

    :param summary: a copy of the run's ``summary.json`` kept elsewhere (a study's committed journal, which outlives
        the run folder); default: the run's own
    :raises ValueError: a finished run at the same path has another identity (the message names the differences)
    """
    path = spec.path / "summary.json" if summary is None else Path(summary)
    if not path.exists():
        return False
    stored = json.loads(path.read_text()).get("identity")
    expected = spec.identity()
    if stored == expected:
        return True
    differences = ["it has no identity (written by an older version)"] if stored is None else _differences(stored, expected)
    raise ValueError(f"{path} holds a finished run that differs from the one asked for ({'; '.join(differences)})")


def _differences(stored: dict[str, Any], asked: dict[str, Any], prefix: str = "") -> list[str]:
    """What differs between two identities, nested entries by their dotted path (a dict missing on one side by its size)."""

    def shown(value: Any) -> str:
        return f"{len(value)} entries" if isinstance(value, dict) else repr(value)

    differences = []
    for key in sorted(set(stored) | set(asked)):
        old, new = stored.get(key), asked.get(key)
        if isinstance(old, dict) and isinstance(new, dict):
            differences += _differences(old, new, f"{prefix}{key}.")
        elif old != new:
            differences.append(f"{prefix}{key}: stored {shown(old)}, asked {shown(new)}")
    return differences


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
    arguments += ["--first-seed", str(spec.seed), "--seeds", "1", f"--{spec.task.unit}", str(spec.budget)]
    arguments += ["--eval-every", str(spec.eval_every)]
    arguments += ["--eval-episodes", str(spec.eval_episodes), "--final-episodes", str(spec.final_episodes)]
    arguments += ["--out", spec.out]
    return "python -m sb3_gaxnet.reproduce " + " ".join(shlex.quote(a) for a in arguments)


def _start_run(spec: RunSpec, resuming: bool = False) -> dict[str, Any]:
    """Prepare a run's folder (a rerun is unfinished until it ends; a fresh start drops an old checkpoint and the
    monitor files of its continuations) and write its command and config; its identity."""
    path = spec.path
    (path / "summary.json").unlink(missing_ok=True)
    path.mkdir(parents=True, exist_ok=True)
    if not resuming:
        for stale in [path / CHECKPOINT, *path.glob("resumed_*.monitor.csv")]:
            stale.unlink(missing_ok=True)
    identity = spec.identity()
    (path / "command.txt").write_text(_command(spec) + "\n")
    write_json(path / "config.json", {**identity, "out": spec.out})
    return identity


def resumable_checkpoint(spec: RunSpec) -> dict[str, Any] | None:
    """The checkpoint an unfinished run ``spec`` continues from (:data:`CHECKPOINT` in its folder, read as data:
    :func:`~sb3_gaxnet.common.checkpoints.load_checkpoint`), or None: there is none, it cannot be read, or it is
    of a run with another identity (each said on stdout)."""
    path = spec.path / CHECKPOINT
    if not path.exists():
        return None
    try:
        state = load_checkpoint(path)
    except (ValueError, EOFError, RuntimeError) as error:
        print(f"{path}: cannot continue from it ({error}); starting afresh", flush=True)
        return None
    if state["extra"].get("identity") != spec.identity():
        print(f"{path} is of a run with other settings; starting afresh", flush=True)
        return None
    return state


def _checkpoint_steps(checkpoint: dict[str, Any]) -> int:
    """The joint env steps of the run at its checkpoint (those of the evaluation it was written at; SB3's
    ``num_timesteps`` counts one per agent on PPO's per-agent VecEnv)."""
    return int(checkpoint["extra"]["records"]["timesteps"][-1])


def run_one(spec: RunSpec, resume: bool = True, checkpoint_every: float = CHECKPOINT_SECONDS) -> dict[str, Any]:
    """Train (unless a reference) and evaluate one learner x seed; returns its summary.

    A trained run writes :data:`CHECKPOINT` at an evaluation once ``checkpoint_every`` wall seconds have passed
    since the last (its first after that long from the start), and removes it when it finishes. With ``resume`` an
    unfinished run continues from its checkpoint (:func:`resumable_checkpoint`): the networks, optimiser, replay,
    counters, evaluations so far and random generators as they were, its envs starting new episodes, seeded afresh,
    and its monitor log going on in ``resumed_<steps>.monitor.csv`` (SB3's ``load_results`` reads every
    ``*monitor.csv`` of the folder; the earlier ones keep the episodes played after the checkpoint, which the model
    did not learn from). Its summary then lists the steps it went on from (``resumed_at``), and its
    ``wall_time_s`` adds up every part. Without ``resume``, or without a checkpoint, it starts from scratch.
    """
    torch.set_num_threads(1)
    start = time.time()
    checkpoint = resumable_checkpoint(spec) if resume and is_trained(spec.learner) else None
    identity = _start_run(spec, resuming=checkpoint is not None)
    task, config = spec.task, spec.config()
    extra = {"learner": spec.learner, "seed": spec.seed, "identity": identity}
    if is_trained(spec.learner):
        params = spec.hyperparams()
        monitor = "monitor.csv" if checkpoint is None else f"resumed_{_checkpoint_steps(checkpoint)}.monitor.csv"
        model, actor = build_learner(spec.learner, params, spec.seed, config, str(spec.path / monitor), spec.env_id)
        entries = entries_per_copy(model, params)
        callback = _EvaluationCallback(spec, config, actor, entries, checkpoint_every=checkpoint_every, started=start)
        if checkpoint is not None:
            callback.resume(model, checkpoint)
            extra["resumed_at"] = callback.resumed_at
        model.learn(
            task.joint_steps(spec.budget, config) * entries - model.num_timesteps,
            callback=callback,
            reset_num_timesteps=checkpoint is None,
        )
        policy = actor(model)
        start -= callback.wall_before
    else:
        episodes = range(FINAL_SEED, FINAL_SEED + spec.final_episodes)
        policy = task.references[spec.learner].make(config, spec.seed, episodes)
    result = task.evaluate(policy, spec.final_episodes, FINAL_SEED, config)
    summary = _save_result(spec.path, result, {"wall_time_s": time.time() - start, **extra})
    (spec.path / CHECKPOINT).unlink(missing_ok=True)
    return summary


def run_population(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The runs ``specs`` of one value learner that differ only in their seeds, trained as one
    :class:`~sb3_gaxnet.Population`; each run's files are those :func:`run_one` writes (replica k is the run
    of its seed alone), with the population's wall time and training seconds divided among them. Returns
    their summaries."""
    different = {(spec.learner, spec.variant, spec.hparams, spec.overrides, spec.budget) for spec in specs}
    if len(different) != 1 or not is_trained(specs[0].learner) or specs[0].learner in PPO_LEARNERS:
        raise ValueError(f"a population trains one value learner's runs that differ only in seed, got {sorted(different)}")
    torch.set_num_threads(1)
    start = time.time()
    identities = [_start_run(spec) for spec in specs]
    task, config = specs[0].task, specs[0].config()
    monitor_files = {spec.seed: str(spec.path / "monitor.csv") for spec in specs}
    population = build_population(specs[0].hyperparams(), list(monitor_files), config, monitor_files, specs[0].env_id)
    clock = TrainingClock(share=len(specs))
    callbacks = [_EvaluationCallback(spec, config, value_actor, 1, clock) for spec in specs]
    population.learn(task.joint_steps(specs[0].budget, config), callback=callbacks)
    wall_time = (time.time() - start) / len(specs)
    summaries = []
    for spec, model, identity in zip(specs, population.models, identities):
        result = task.evaluate(model, spec.final_episodes, FINAL_SEED, config)
        extra = {"wall_time_s": wall_time, "population": len(specs), "learner": spec.learner, "seed": spec.seed}
        summaries.append(_save_result(spec.path, result, {**extra, "identity": identity}))
    return summaries


class _EvaluationCallback(PeriodicEvaluation):
    """Greedy evaluation (and an atomic checkpoint of the model) at the start, every ``eval_every`` and at the end of the
    budget; a training checkpoint (:data:`CHECKPOINT`) at an evaluation before the end once ``checkpoint_every`` wall
    seconds have passed since the last one (or since ``started``, the run's start)."""

    def __init__(
        self,
        spec: RunSpec,
        config: Any,
        actor,
        agents_per_entry: int,
        clock: TrainingClock | None = None,
        checkpoint_every: float | None = None,
        started: float | None = None,
    ) -> None:
        every, budget, unit = spec.eval_every, spec.budget, spec.task.unit
        super().__init__(every, budget, agents_per_entry, self._save_evaluation, at_start=True, unit=unit, clock=clock)
        self.spec, self.config, self.actor, self.checkpoint_every = spec, config, actor, checkpoint_every
        self.records: dict[str, list] = {"iterations": [], "timesteps": [], "seconds": [], "returns": []}
        self.started = self.checkpointed = time.time() if started is None else started
        self.wall_before = 0.0  # wall seconds of the run's earlier parts (a resumed run's)
        self.resumed_at: list[int] = []

    def resume(self, model, checkpoint: dict[str, Any]) -> None:
        """Put a :func:`resumable_checkpoint` back into ``model`` (built for the run, not trained yet) and this
        callback: the run goes on from the evaluation it was written at, its envs seeded afresh."""
        steps = _checkpoint_steps(checkpoint)
        fresh_seed = int(np.random.SeedSequence([self.spec.seed, steps]).generate_state(1)[0] >> 1)  # the envs add their index
        model.set_random_seed(fresh_seed)
        saved = restore_checkpoint(model, checkpoint)
        records = saved["records"]
        self.records = {key: list(records[key]) for key in ("iterations", "timesteps", "seconds")}
        self.records["returns"] = list(records["returns"].numpy())
        self.episodes, self.at_start = saved["episodes"], False
        self.clock.resume_from(self.records["seconds"][-1])
        self.wall_before, self.resumed_at = saved["wall_time_s"], [*saved["resumed_at"], steps]
        self.evaluated = self.episodes if self.unit == "episodes" else steps  # (progress, before the model is bound)
        self._write_evaluations()

    def _write_evaluations(self) -> None:
        np.savez(self.spec.path / "evaluations.npz", **{key: np.array(values) for key, values in self.records.items()})

    def _save_evaluation(self, progress: int) -> None:
        seconds = self.clock.seconds
        result = self.spec.task.evaluate(self.actor(self.model), self.spec.eval_episodes, EVAL_SEED, self.config)
        for key, value in zip(self.records, (self.episodes, self.steps, seconds, result.returns)):
            self.records[key].append(value)
        path = self.spec.path
        self._write_evaluations()
        self.model.save(path / "model.zip")
        progress_file = {"iteration": self.episodes, "timesteps": self.steps, "return": float(result.returns.mean())}
        write_json(path / "progress.json", progress_file)
        now = time.time()
        if self.checkpoint_every is not None and now - self.checkpointed >= self.checkpoint_every and progress < self.budget:
            self.checkpointed = now
            records = {key: self.records[key] for key in ("iterations", "timesteps", "seconds")}
            records["returns"] = torch.as_tensor(np.array(self.records["returns"]))
            extra = {"identity": self.spec.identity(), "records": records, "episodes": self.episodes}
            extra.update(wall_time_s=self.wall_before + now - self.started, resumed_at=self.resumed_at)
            save_checkpoint(path / CHECKPOINT, self.model, extra)
