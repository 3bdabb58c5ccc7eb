"""Reward transforms: changes of the reward a value learner trains on, as parts of the learning rule.

A transform turns the rewards of a batch of stored episodes into the rewards the targets use; the
evaluated return, the logs and the results always see the env's reward. Each has a coefficient (0 turns
it off), a term (a function of a batch of joint observations), and the name of the env attribute that
declares that term, so the same constructor call is right for every env: where the env declares no such
term and none is given, a transform with a coefficient > 0 is refused with a clear error, unless it was asked for
only where declared (``where_declared=True``; then it is off there). ``"declared"``, the constructors' default,
is each transform at its :attr:`~RewardTransform.declared_coef` where the env declares its term: potential
shaping at 1 and the collision cost at 1 on the UAV task, and on every env the reward scale at 0.2 (it needs no term).

.. code-block:: python

    GAXNetQMIX("UAVURLLC-v0")  # reward_transforms="declared": the UAV task's shaping and cost, the scale at 0.2
    GAXNetQMIX("UAVURLLC-v0", reward_transforms={"potential_shaping": 1.0})  # by name, as a Zoo file does
    GAXNetQMIX("UAVURLLC-v0", reward_transforms=[PotentialShaping(1.0), TrainingCost(0.5, term=my_cost)])
    GAXNetQMIX("MPESimpleSpread-v4", reward_transforms={"reward_scale": 1.0})  # rewards of standard deviation 1

A transform's coefficient is a loss coefficient under its :attr:`~RewardTransform.name`: the replicas of a
:class:`sb3_gaxnet.Population` may differ in it. A new transform is a subclass with a ``name``, a
``declared`` attribute and :meth:`~RewardTransform.apply`, added to :data:`REWARD_TRANSFORMS`
(``docs/architecture.rst``, "How to add a learning-rule option").
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.running_mean_std import RunningMeanStd

from sb3_gaxnet.common.buffers import EpisodeBatch
from sb3_gaxnet.common.callbacks import declared_attribute

Term = Callable[[dict[str, th.Tensor]], th.Tensor]


class RewardTransform:
    """A change of the training reward with coefficient ``coef`` (>= 0, finite) and term ``term``.

    :param coef: how much of the term enters the training reward (0: none)
    :param term: a function of a batch of joint observations (torch tensors ``(..., *shape)`` per key) to
        ``(...)``, with a ``per_agent`` method to ``(..., N)`` for the per-agent TD loss; default: the one
        the env declares (its :attr:`declared` attribute)
    :param where_declared: on an env that declares no term (and none given), be off instead of refused
    """

    #: The transform's key in a ``reward_transforms`` mapping and among the loss coefficients.
    name: ClassVar[str]
    #: The env attribute that declares the term.
    declared: ClassVar[str]
    #: The :class:`~sb3_gaxnet.common.buffers.EpisodeBatch` fields :meth:`apply` reads (besides the rewards).
    fields: ClassVar[tuple[str, ...]] = ("observations",)
    #: Its coefficient in ``reward_transforms="declared"`` (0: not part of it).
    declared_coef: ClassVar[float] = 0.0

    def __init__(self, coef: float, term: Term | None = None, *, where_declared: bool = False) -> None:
        if not isinstance(coef, (int, float)) or not math.isfinite(coef) or coef < 0:
            raise ValueError(f"the {self.name} coefficient must be a finite number >= 0, got {coef!r}")
        self.coef, self.term, self.where_declared = float(coef), term, bool(where_declared)

    def __repr__(self) -> str:
        term = "" if self.term is None else f", term={self.term!r}"
        where = ", where_declared=True" if self.where_declared else ""
        return f"{type(self).__name__}({self.coef}{term}{where})"

    def bind(self, env: Any) -> RewardTransform:
        """This transform with its term: the one given, else the one ``env`` (a ``VecEnv`` or None) declares. Without
        an env (a model loaded to act) the term stays unknown until the model gets one (``set_env``).

        :raises ValueError: the coefficient is > 0 and there is no term: none given, and ``env`` declares none
            (a transform ``where_declared`` is off instead)
        """
        if self.term is None and env is None:
            return self
        term = self.term if self.term is not None else declared_attribute(env, self.declared)
        if term is None and self.coef > 0:
            if self.where_declared:
                return type(self)(0.0, where_declared=True)
            raise ValueError(
                f"{self!r} needs a {self.declared}: pass term=..., or use an env that declares one (a {self.declared} "
                "attribute)"
            )
        return type(self)(self.coef, term, where_declared=self.where_declared)

    def observe(self, rewards: np.ndarray) -> None:
        """Called with the env's rewards of every step collected, ``(n_envs,)`` (the default ignores them)."""

    def state(self) -> dict[str, float]:
        """What the transform has learnt from the rewards observed, as numbers (the default: nothing), for a
        checkpoint that is data (:mod:`sb3_gaxnet.common.checkpoints`); :meth:`load_state` puts it back."""
        return {}

    def load_state(self, state: dict[str, float]) -> None:
        """Take back a :meth:`state`.

        :raises ValueError: ``state`` holds other entries than :meth:`state` gives
        """
        if set(state) != set(self.state()):
            raise ValueError(f"{self!r} keeps {sorted(self.state())}, the saved state holds {sorted(state)}")

    def loss_coef(self) -> float:
        """The transform's coefficient as the loss takes it (:meth:`apply`'s ``coef``; by default :attr:`coef`)."""
        return self.coef

    def on_target_update(self) -> None:
        """Called after each update of the target networks (the default does nothing)."""

    def target_factor(self) -> float:
        """What the target networks' values are multiplied by in the targets, to be in the units of the training reward
        now (by default 1: a transform that changes no unit)."""
        return 1.0

    def values(self, observations: dict[str, th.Tensor], per_agent: bool) -> th.Tensor:
        """The term of every observation row: ``(B, T+1, N)`` per agent, else ``(B, T+1, 1)``."""
        if not per_agent:
            return self.term(observations).unsqueeze(-1)
        if not callable(getattr(self.term, "per_agent", None)):
            raise ValueError(
                f"agent_td_coef > 0 needs per-agent terms of the training reward: {self.term!r} has no "
                "per_agent(observations) method giving each agent's term, (..., N)"
            )
        return self.term.per_agent(observations)

    def apply(
        self, rewards: th.Tensor, batch: EpisodeBatch, coef: float | th.Tensor, gamma: float | th.Tensor, per_agent: bool
    ) -> th.Tensor:
        """The training rewards after this transform, given the rewards before it (``(B, T, 1)``, or ``(B, T, N)``
        ``per_agent``) and the coefficients (floats, or 0-d tensors under ``vmap``)."""
        raise NotImplementedError


class PotentialShaping(RewardTransform):
    """Potential-based shaping (Ng, Harada and Russell 1999): r + c (gamma Phi(s') - Phi(s)), with Phi(s') = 0
    after a termination; it leaves the optimal policies unchanged. The UAV task declares
    ``-sum_n max(d_n - d_c, 0) / L`` (and a separation term with ``shaping_separation``)."""

    name = "potential_shaping"
    declared = "shaping_potential"
    fields = ("observations", "terminated")
    declared_coef = 1.0

    def apply(self, rewards, batch, coef, gamma, per_agent):
        phi = self.values(batch.observations, per_agent)
        return rewards + coef * (gamma * (1.0 - batch.terminated) * phi[:, 1:] - phi[:, :-1])


class TrainingCost(RewardTransform):
    """A training cost (beyond the paper): r - k C(s'). Unlike shaping this changes what is optimal, toward
    less of what C counts; the UAV task declares its collisions, priced as its reward prices them, so that
    a collision counts 1 + k times in training."""

    name = "training_cost"
    declared = "training_cost"
    declared_coef = 1.0

    def apply(self, rewards, batch, coef, gamma, per_agent):
        return rewards - coef * self.values(batch.observations, per_agent)[:, 1:]


class RewardScale(RewardTransform):
    """Scale-free training rewards: r c / sigma, with sigma the running standard deviation of the env's reward per
    step over everything collected so far (SB3's ``RunningMeanStd``; 1 before any step). It is EPyMARL's
    ``standardise_rewards`` without the mean: a positive factor leaves the optimal policies unchanged, a shifted
    reward does not where episodes end early. After shaping (transforms apply in order) it scales the shaped reward.
    The loss reads ``c / sigma`` as the coefficient (:meth:`loss_coef`), so that the replicas of a population each
    scale by their own statistics; they are saved with the model (its ``reward_transforms``).

    As sigma moves, the values the target networks learnt are in the units of an older sigma: the targets multiply
    them by ``(c / sigma_now) / (c / sigma_copy)`` (:meth:`target_factor`), sigma_copy being sigma at the last
    target update (1 before it), so that a target adds rewards and values of one unit (a soft update, ``tau`` < 1,
    makes this approximate). Without it a falling factor leaves the bootstrap too large: on the UAV task, whose
    per-step reward spread grows twenty-fold as the policy learns, GAXNet with the scale and epsilon over a fifth of
    the run ended at 19.6 without this and 26.4 with it (27.3 without the scale; one tuning seed,
    ``docs/results/diagnosis/``).

    :param coef: the standard deviation the training reward is scaled to (0: off)
    """

    name = "reward_scale"
    declared = ""
    fields = ()
    declared_coef = 0.2
    #: The loss coefficient at the last target update (None before it; also for a model saved before it was kept).
    target_coef: float | None = None

    def __init__(self, coef: float, term: Term | None = None, *, where_declared: bool = False) -> None:
        if term is not None:
            raise ValueError(f"{type(self).__name__} scales the reward itself and takes no term, got {term!r}")
        super().__init__(coef, where_declared=where_declared)
        self.statistics = RunningMeanStd(shape=())

    def bind(self, env: Any) -> RewardScale:
        return self  # no term to bind; the statistics stay the model's

    def observe(self, rewards: np.ndarray) -> None:
        self.statistics.update(np.asarray(rewards, dtype=np.float64).reshape(-1))

    def state(self) -> dict[str, float]:
        statistics, target_coef = self.statistics, math.nan if self.target_coef is None else self.target_coef
        return {
            "mean": float(statistics.mean),
            "var": float(statistics.var),
            "count": float(statistics.count),
            "target_coef": target_coef,
        }

    def load_state(self, state: dict[str, float]) -> None:
        super().load_state(state)
        self.statistics.mean, self.statistics.var = np.array(float(state["mean"])), np.array(float(state["var"]))
        self.statistics.count = float(state["count"])
        self.target_coef = None if math.isnan(state["target_coef"]) else float(state["target_coef"])

    @property
    def sigma(self) -> float:
        """The running standard deviation of the env's reward per step."""
        return math.sqrt(float(self.statistics.var) + 1e-8)

    def loss_coef(self) -> float:
        return self.coef / self.sigma

    def on_target_update(self) -> None:
        self.target_coef = self.loss_coef()

    def target_factor(self) -> float:
        return 1.0 if self.target_coef is None else self.loss_coef() / self.target_coef

    def apply(self, rewards, batch, coef, gamma, per_agent):
        return rewards * coef


#: The transforms by name (``reward_transforms`` may map these names to coefficients).
REWARD_TRANSFORMS: dict[str, type[RewardTransform]] = {cls.name: cls for cls in (PotentialShaping, TrainingCost, RewardScale)}


def make_reward_transforms(
    spec: str | Mapping[str, float] | Sequence[RewardTransform] | None,
) -> tuple[RewardTransform, ...]:
    """The transforms ``spec`` describes: None (none), ``"declared"`` (each of :data:`REWARD_TRANSFORMS` with a
    :attr:`~RewardTransform.declared_coef`, at it, ``where_declared``), a mapping of names to coefficients
    (``{"potential_shaping": 1.0}``), or a sequence of :class:`RewardTransform`. Applied in order.

    :raises ValueError: an unknown name, something that is not a transform, or two transforms of one name
    """
    if spec is None:
        return ()
    if spec == "declared":
        return tuple(cls(cls.declared_coef, where_declared=True) for cls in REWARD_TRANSFORMS.values() if cls.declared_coef)
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - set(REWARD_TRANSFORMS))
        if unknown:
            raise ValueError(f"unknown reward transforms {unknown}; the known ones are {sorted(REWARD_TRANSFORMS)}")
        transforms = tuple(REWARD_TRANSFORMS[name](coef) for name, coef in spec.items())
    elif isinstance(spec, Sequence) and not isinstance(spec, str):
        transforms = tuple(spec)
    else:
        raise ValueError(
            f"reward_transforms must be 'declared', a mapping of names to coefficients or a list of transforms, got {spec!r}"
        )
    for transform in transforms:
        if not isinstance(transform, RewardTransform):
            raise ValueError(f"reward_transforms must hold RewardTransform objects, got {transform!r}")
    names = [transform.name for transform in transforms]
    if len(set(names)) != len(names):
        raise ValueError(f"reward_transforms may hold each transform once, got {names}")
    return transforms
