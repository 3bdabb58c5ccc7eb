"""Population training: several independent runs of a :class:`~sb3_gaxnet.GAXNetQMIX` in lockstep in one
process, every gradient step of all of them one batched computation.

.. code-block:: python

    from sb3_gaxnet import GAXNetQMIX, Population

    population = Population(GAXNetQMIX, "UAVURLLC-v0", seeds=[0, 1, 2, 3, 4], policy="GAXNetPolicy")
    population.learn(100_000)
    population.models[2].save("gaxnet_seed_2")  # a normal GAXNetQMIX model

Each replica is a normal model with its own seed, environments, episode replay, sampling stream, ε schedule,
target updates, gradient clipping, optimiser state and logs; replica k computes what a model made with seed k
alone computes (tested, to float tolerance). What is shared is the update: the parameters of all replicas are
stacked on a replica axis, the loss (the online unroll, both mixers, the targets) is mapped over it with
``torch.func.vmap``, so each operation runs once for all replicas, and autograd differentiates the sum of the
replicas' losses (each replica's parameters only reach its own loss). The target network's Q-values come from
each replica's own store of them (kept between target updates, so that only a fifth or so of a batch needs its
target unroll) and enter the mapped loss as a tensor. Acting stays per replica.

Whether that saves time depends on the device. On a CPU core it does not: the update is already
compute-bound at batch 64, and 5 replicas take about 5.4 times one model (``make bench``), a little more than
running them one after the other. It is built for a GPU, where one update of these small networks leaves the
device mostly idle (``scripts/gpu_population.py``; not run yet).
"""

from __future__ import annotations

import json
import random
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_gaxnet.common.buffers import EpisodeBatch
from sb3_gaxnet.common.save_util import atomic_save
from sb3_gaxnet.gaxnet_qmix.gaxnet_qmix import GAXNetQMIX
from sb3_gaxnet.gaxnet_qmix.targets import LossParts, Networks, td_loss


class _Unroll(nn.Module):
    """``forward`` = the agent network's ``unroll``, so that ``torch.func.functional_call`` can run it."""

    def __init__(self, network: nn.Module) -> None:
        super().__init__()
        self.network = network

    def forward(self, observations: dict[str, th.Tensor], actions: th.Tensor) -> th.Tensor:
        return self.network.unroll(observations, actions)


def _capture_rng() -> tuple[Any, ...]:
    cuda = th.cuda.get_rng_state_all() if th.cuda.is_available() else None
    return random.getstate(), np.random.get_state(), th.get_rng_state(), cuda


def _restore_rng(state: tuple[Any, ...]) -> None:
    random.setstate(state[0])
    np.random.set_state(state[1])
    th.set_rng_state(state[2])
    if state[3] is not None:
        th.cuda.set_rng_state_all(state[3])


class Population:
    """R replicas of ``algorithm`` trained in lockstep (see the module docstring).

    The replicas must agree on what shapes the batched update (``GAXNetQMIX.lockstep_settings``: the networks,
    the batches, the structure of the loss); they may differ in its coefficients (``GAXNetQMIX.loss_coefficients``:
    gamma, td_lambda, advantage_coef and each reward transform's), which ride along the replica axis.

    ``keep_target_values`` (a class attribute): whether each replica's target Q-values come from its own store
    of them (``GAXNetQMIX.target_q_values``: only the episodes no update drew since the last target update are
    unrolled, one replica after another), or from one target unroll of every replica's whole batch mapped over
    the replica axis. ``None`` (the default) keeps them on a CPU, where an update is compute-bound and the
    store saves most of the target unroll, and maps them elsewhere, where R small unrolls one after another
    would cost more than one batched unroll. Both give the same values.

    :param algorithm: :class:`~sb3_gaxnet.GAXNetQMIX` or a subclass (e.g. :class:`~sb3_gaxnet.QMIX`)
    :param env: an env id, or a function of a replica's seed that returns its ``VecEnv``
    :param seeds: one replica per seed
    :param replica_kwargs: per-replica constructor arguments over ``kwargs`` (one dict per seed), e.g. other
        exploration settings, learning rates, or the coefficients of the targets (gamma, td_lambda,
        advantage_coef, the reward transforms'), so that a population can be a small sweep
    :param kwargs: constructor arguments of every replica (``policy``, ``n_envs`` is the env's business, ...)
    """

    keep_target_values: bool | None = None

    def __init__(
        self,
        algorithm: type[GAXNetQMIX] = GAXNetQMIX,
        env: str | Callable[[int], VecEnv] = "UAVURLLC-v0",
        seeds: Sequence[int] = (0,),
        replica_kwargs: Sequence[dict[str, Any]] | None = None,
        **kwargs,
    ) -> None:
        seeds = [int(seed) for seed in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
        if replica_kwargs is not None and len(replica_kwargs) != len(seeds):
            raise ValueError(f"replica_kwargs must hold one dict per seed ({len(seeds)}), got {len(replica_kwargs)}")
        self.seeds = seeds
        self.models: list[GAXNetQMIX] = []
        self._rng_states: list[tuple[Any, ...]] = []
        for k, seed in enumerate(seeds):
            arguments = {**kwargs, **(replica_kwargs[k] if replica_kwargs else {})}
            self.models.append(algorithm(env=env(seed) if callable(env) else env, seed=seed, **arguments))
            self._rng_states.append(_capture_rng())  # what the model's own seeding left, as in a run alone
        self._check_lockstep()

    def __len__(self) -> int:
        return len(self.models)

    def _check_lockstep(self) -> None:
        first = self.models[0].lockstep_settings()
        for k, model in enumerate(self.models[1:], start=1):
            for name, mine in model.lockstep_settings().items():
                if not _same(mine, first[name]):
                    raise ValueError(
                        f"replica {k} (seed {self.seeds[k]}) has {name}={mine!r}, replica 0 has {first[name]!r}: the "
                        f"replicas of a population must agree on {', '.join(first)} (reward transforms: their envs "
                        "must declare the same terms, e.g. the same shaping_separation)"
                    )

    @contextmanager
    def _random_streams(self, k: int) -> Iterator[None]:
        """Run under replica k's own global random state (Python, numpy, torch), as if it were alone."""
        _restore_rng(self._rng_states[k])
        try:
            yield
        finally:
            self._rng_states[k] = _capture_rng()

    # ------------------------------------------------------------------ training
    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback | Sequence[MaybeCallback] = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Population:
        """Train every replica for ``total_timesteps`` environment steps (SB3's ``learn`` loop, in lockstep).

        :param callback: one callback for every replica, or a sequence with one per replica
        :param tb_log_name: replica k logs under ``<tb_log_name>_replica_<k>`` (default: the algorithm's name)
        :param reset_num_timesteps: start counting at 0 (False: a loaded population goes on where it stopped)
        """
        tb_log_name = type(self.models[0]).__name__ if tb_log_name is None else tb_log_name
        callbacks = list(callback) if isinstance(callback, Sequence) else [callback] * len(self)
        if len(callbacks) != len(self):
            raise ValueError(f"callback must be one callback or one per replica ({len(self)}), got {len(callbacks)}")
        totals, active = [], []
        for k, model in enumerate(self.models):
            with self._random_streams(k):
                total, callbacks[k] = model.prepare_learn(
                    total_timesteps, callbacks[k], reset_num_timesteps, f"{tb_log_name}_replica_{k}", progress_bar
                )
                callbacks[k].on_training_start(locals(), globals())
            totals.append(total)
            active.append(k)
        while active:
            to_train: dict[int, list[int]] = defaultdict(list)  # gradient steps -> replicas
            for k in list(active):
                model = self.models[k]
                with self._random_streams(k):
                    rollout = model.collect_rollouts(
                        model.env,
                        train_freq=model.train_freq,
                        action_noise=model.action_noise,
                        callback=callbacks[k],
                        learning_starts=model.learning_starts,
                        replay_buffer=model.replay_buffer,
                        log_interval=log_interval,
                    )
                if not rollout.continue_training:
                    active.remove(k)
                    continue
                if model.num_timesteps > 0 and model.num_timesteps > model.learning_starts:
                    steps = model.gradient_steps if model.gradient_steps >= 0 else rollout.episode_timesteps
                    if steps > 0:
                        to_train[steps].append(k)
            for steps, replicas in to_train.items():
                self.train(replicas, steps)
            active = [k for k in active if self.models[k].num_timesteps < totals[k]]
        for k in range(len(self)):
            callbacks[k].on_training_end()
        return self

    def train(self, replicas: Sequence[int], gradient_steps: int) -> None:
        """``gradient_steps`` updates of the given replicas, each step one batched computation for all of them
        (a replica whose replay holds fewer than ``batch_size`` episodes skips, as ``GAXNetQMIX.train`` does)."""
        replicas = [k for k in replicas if self.models[k].replay_buffer.n_episodes >= self.models[k].batch_size]
        if not replicas:
            return
        models = [self.models[k] for k in replicas]
        for model in models:
            model.begin_update()
        stats: list[dict[str, list[float]]] = [defaultdict(list) for _ in models]
        for _ in range(gradient_steps):
            batches = []
            for k, model in zip(replicas, models):
                with self._random_streams(k):
                    batches.append(model.sample_batch(model.batch_size))
            gradients, parts = self._gradients(models, batches)
            for i, model in enumerate(models):
                model.policy.optimizer.zero_grad()
                for parameter, gradient in zip(model.trained_parameters(), gradients):
                    # in the parameter's layout, as autograd leaves a gradient: the mapped gradients of the mixer's
                    # weights come transposed, and Adam's fused step reads a gradient as laid out like its parameter
                    parameter.grad = th.empty_like(parameter).copy_(gradient[i])
                model.apply_gradients(batches[i], LossParts(*(part[i] for part in parts)), stats[i])
        for model, model_stats in zip(models, stats):
            model.end_update(gradient_steps, model_stats)

    def _gradients(self, models: list[GAXNetQMIX], batches: list[EpisodeBatch]) -> tuple[list[th.Tensor], LossParts]:
        """The loss gradients of every replica on its own batch (the loss mapped over the replica axis, autograd
        through the sum of the losses): the gradients (one stacked tensor per trained parameter, in
        ``GAXNetQMIX.trained_parameters`` order) and the loss parts (detached), all with the replica axis first."""
        from torch.func import functional_call, vmap

        template = models[0]
        device = template.device
        keep = self.keep_target_values if self.keep_target_values is not None else device.type == "cpu"
        owners = {"q": "q_net", "mixer": "mixer_net", "target_mixer": "mixer_net_target"}
        if not keep:  # the target unroll mapped over the replicas needs their stacked target weights
            owners["target_q"] = "q_net_target"
        modules = {role: getattr(template, owner) for role, owner in owners.items()}
        modules.update({role: _Unroll(modules[role]) for role in ("q", "target_q") if role in modules})
        # parameters stacked over replicas, under the names functional_call expects (the wrapper's, which
        # list the same parameters in the same order); buffers (index tables, agent ids) are the same for
        # all replicas and stay unbatched
        stacked = {
            role: {
                name: th.stack([parameter.detach() for parameter in replica])
                for (name, _), replica in zip(
                    modules[role].named_parameters(), zip(*(getattr(model, owners[role]).parameters() for model in models))
                )
            }
            for role in modules
        }
        buffers = {role: dict(modules[role].named_buffers()) for role in modules}
        steps = max(batch.actions.shape[1] for batch in batches)
        batch_tensors = _stack_batches(batches, steps)
        if keep:
            target_q = th.stack([_pad(model.target_q_values(batch), steps + 1) for model, batch in zip(models, batches)])
        else:

            def target_unroll(params: dict[str, th.Tensor], obs: dict[str, th.Tensor], actions: th.Tensor) -> th.Tensor:
                return functional_call(modules["target_q"], {**params, **buffers["target_q"]}, (obs, actions))

            with th.no_grad():
                target_q = vmap(target_unroll)(stacked["target_q"], batch_tensors["observations"], batch_tensors["actions"])
        # a coefficient the replicas share stays a float (and gates its term as for one model); one they
        # differ in rides along the replica axis
        values = {name: [model.loss_coefficients()[name] for model in models] for name in template.loss_coefficients()}
        shared = {name: replicas[0] for name, replicas in values.items() if len(set(replicas)) == 1}
        varying = {
            name: th.tensor(replicas, dtype=th.float32, device=device)
            for name, replicas in values.items()
            if name not in shared
        }

        def loss(
            params: dict[str, dict[str, th.Tensor]],
            targets: dict[str, dict[str, th.Tensor]],
            tensors: dict[str, Any],
            all_target_q: th.Tensor,
            coefficients: dict[str, th.Tensor],
        ):
            def call(role, *args):
                return functional_call(modules[role], {**(params | targets)[role], **buffers[role]}, args)

            networks = Networks(
                lambda obs, actions: call("q", obs, actions),
                lambda qs, state: call("mixer", qs, state),
                lambda qs, state: call("target_mixer", qs, state),
            )
            rule, batch = template.learning_rule, EpisodeBatch(**tensors)
            parts = td_loss(batch, all_target_q, networks, rule, {**shared, **coefficients})
            return parts.loss, LossParts(*(part.detach() for part in parts))

        trained = {role: {n: p.requires_grad_(True) for n, p in stacked[role].items()} for role in ("q", "mixer")}
        frozen = {"target_mixer": stacked["target_mixer"]}  # (the target unroll is done: target_q)
        loss_values, parts = vmap(loss)(trained, frozen, batch_tensors, target_q, varying)
        leaves = [*trained["q"].values(), *trained["mixer"].values()]
        flat = th.autograd.grad(loss_values.sum(), leaves)
        return list(flat), parts

    # ------------------------------------------------------------------ saving
    def save(self, folder: str | Path) -> None:
        """Every replica as ``replica_<k>.zip`` (a normal model file) and ``population.json`` (the seeds and each
        replica's random streams, so that a loaded population draws what it would have drawn)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for k, model in enumerate(self.models):
            model.save(folder / f"replica_{k}.zip")
        meta = {"algorithm": type(self.models[0]).__name__, "seeds": self.seeds, "random_states": self._saved_rng()}
        atomic_save(folder / "population.json", lambda target: Path(target).write_text(json.dumps(meta) + "\n"), "json")

    @classmethod
    def load(
        cls, folder: str | Path, algorithm: type[GAXNetQMIX] = GAXNetQMIX, env: Callable[[int], VecEnv] | None = None, **kwargs
    ) -> Population:
        """A population saved by :meth:`save`; ``env(seed)`` gives replica k its env to go on training."""
        folder = Path(folder)
        meta_file = folder / "population.json"
        if not meta_file.exists():
            raise FileNotFoundError(f"{folder} holds no saved population (no population.json)")
        meta = json.loads(meta_file.read_text())
        population = cls.__new__(cls)
        population.seeds = list(meta["seeds"])
        population.models = [
            algorithm.load(folder / f"replica_{k}.zip", env=None if env is None else env(seed), **kwargs)
            for k, seed in enumerate(population.seeds)
        ]
        if "random_states" not in meta:
            raise ValueError(f"{meta_file} holds no random_states (saved by an older version): the replicas cannot go on")
        population._rng_states = [_rng_from_json(state) for state in meta["random_states"]]
        population._check_lockstep()
        return population

    def _saved_rng(self) -> list[dict[str, Any]]:
        """Each replica's random streams (Python, numpy, torch on the CPU) as JSON values."""
        return [
            {"python": python, "numpy": [numpy[0], numpy[1].tolist(), *numpy[2:]], "torch": torch.tolist()}
            for python, numpy, torch, _ in self._rng_states
        ]


def _same(mine: Any, theirs: Any) -> bool:
    """Equal settings: equal values, tuples of equal settings, or objects of one class with equal attributes (two
    ``DistancePotential`` of one config); functions and other objects without attributes only as the same object."""
    if isinstance(mine, tuple) and isinstance(theirs, tuple):
        return len(mine) == len(theirs) and all(_same(a, b) for a, b in zip(mine, theirs))
    if mine is theirs or mine == theirs:
        return True
    attributes = getattr(mine, "__dict__", None)
    return type(mine) is type(theirs) and bool(attributes) and attributes == getattr(theirs, "__dict__", None)


def _rng_from_json(state: dict[str, Any]) -> tuple[Any, ...]:
    """A replica's random streams as :meth:`Population._saved_rng` wrote them (on a GPU, the current CUDA state)."""
    version, internal, gauss = state["python"]
    python = (version, tuple(internal), gauss)
    kind, keys, *rest = state["numpy"]
    numpy = (kind, np.asarray(keys, dtype=np.uint32), *rest)
    cuda = th.cuda.get_rng_state_all() if th.cuda.is_available() else None
    return python, numpy, th.tensor(state["torch"], dtype=th.uint8), cuda


def _stack_batches(batches: list[EpisodeBatch], steps: int) -> dict[str, Any]:
    """The replicas' batches as one batch with a replica axis first, each padded to ``steps`` steps (padding
    is masked out of the loss and, the unroll being causal, changes no real step)."""

    observations = {key: th.stack([_pad(b.observations[key], steps + 1) for b in batches]) for key in batches[0].observations}
    tensors: dict[str, Any] = {"observations": observations}
    for field in ("actions", "rewards", "terminated", "mask", "agent_rewards"):  # per step (agent rewards optional)
        if getattr(batches[0], field) is not None:
            tensors[field] = th.stack([_pad(getattr(b, field), steps) for b in batches])
    if batches[0].weights is not None:
        tensors["weights"] = th.stack([b.weights for b in batches])
    return tensors


def _pad(tensor: th.Tensor, length: int) -> th.Tensor:
    """``(B, T, ...)`` padded with zeros to ``(B, length, ...)``."""
    missing = length - tensor.shape[1]
    if missing == 0:
        return tensor
    return th.cat([tensor, tensor.new_zeros((tensor.shape[0], missing, *tensor.shape[2:]))], dim=1)
