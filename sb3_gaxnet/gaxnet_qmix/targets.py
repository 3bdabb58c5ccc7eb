"""The learning rule of :class:`~sb3_gaxnet.GAXNetQMIX` as pure functions of (batch, networks, coefficients).

Everything here is tensor operations only, so that :class:`sb3_gaxnet.Population` can map :func:`td_loss`
over a replica axis with ``torch.func.vmap``; the algorithm's ``train()`` and the population call the same
functions, and so do the tests. The equations are in ``docs/algorithm.rst``, section Learning rule.

A coefficient is a Python float (one model) or, for a population whose replicas differ in it, that
replica's value as a 0-d tensor under ``vmap``: a tensor always takes its term's branch (:func:`active`),
and a replica whose value is 0 then gets exactly what the branch's absence gives (0 times a finite term;
TD(0) through the TD(lambda) recursion).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np
import torch as th

from sb3_gaxnet.common.buffers import EpisodeBatch
from sb3_gaxnet.common.reward_transforms import RewardTransform

Coefficient = float | th.Tensor
#: The coefficients that are not a reward transform's (those come under the transform's name).
RULE_COEFFICIENTS = ("gamma", "td_lambda", "advantage_coef")


class Networks(NamedTuple):
    """What the loss calls: the online unroll and the online and target mixers (the model's own, or functional
    stand-ins with other parameters). The target network's Q-values come in precomputed."""

    unroll: Callable[[dict[str, th.Tensor], th.Tensor], th.Tensor]
    mixer: Callable[[th.Tensor, th.Tensor], th.Tensor]
    target_mixer: Callable[[th.Tensor, th.Tensor], th.Tensor]


class LearningRule(NamedTuple):
    """The structure of the loss: what decides which terms exist (the replicas of a population share it).

    :param double_q: pick the next action with the online network
    :param agent_td_coef: beta of the per-agent TD loss (0: none)
    :param transforms: the reward transforms, bound to their terms
    :param huber_delta: the TD loss is the squared error (None), or the Huber loss with this delta
    """

    double_q: bool = True
    agent_td_coef: float = 0.0
    transforms: tuple[RewardTransform, ...] = ()
    huber_delta: float | None = None


class LossParts(NamedTuple):
    """The loss and what its statistics and the new priorities are computed from."""

    loss: th.Tensor
    td_error: th.Tensor  #: masked, ``(B, T, 1)`` (or ``(B, T, N)`` without a mixer)
    q_tot: th.Tensor  #: the mixed value of the actions taken
    targets: th.Tensor


def active(coefficient: Coefficient) -> bool:
    """Whether a term of the loss is computed: its coefficient is > 0, or differs between replicas (a tensor)."""
    return th.is_tensor(coefficient) or coefficient > 0.0


def td_lambda_targets(
    rewards: th.Tensor,
    terminated: th.Tensor,
    mask: th.Tensor,
    next_value: th.Tensor,
    gamma: Coefficient,
    td_lambda: Coefficient,
) -> th.Tensor:
    """y_t = r_t + gamma (1 - terminated_t) [(1 - lambda) V'(t+1) + lambda y_{t+1}], with y_T = V'(T).

    ``next_value[:, t]`` is the target value of the observation after step t (``(B, T, K)``, with ``rewards``
    of the same shape); with lambda = 0 these are one-step targets. A time-limit end is not terminal: it
    bootstraps. At the last real step of an episode (the next step is padding, ``mask`` 0) the blend is V'(t+1).
    """
    not_done = 1.0 - terminated
    if not active(td_lambda):
        return rewards + gamma * not_done * next_value
    steps = next_value.shape[1]
    targets = th.zeros_like(next_value)
    running = next_value[:, -1]
    for t in reversed(range(steps)):
        continues = mask[:, t + 1] if t + 1 < steps else th.zeros_like(mask[:, t])
        blend = next_value[:, t] + td_lambda * continues * (running - next_value[:, t])
        running = rewards[:, t] + gamma * not_done[:, t] * blend
        targets[:, t] = running
    return targets


def next_q_values(q: th.Tensor, target_q: th.Tensor, available: th.Tensor | None, double_q: bool) -> th.Tensor:
    """Each agent's target Q-value of its next greedy action, ``(B, T, N)``, from the online (``double_q``) or
    target Q-values ``(B, T, N, A)`` of the next observations; unavailable actions are never picked."""
    chooser = q if double_q else target_q
    if available is not None:
        chooser = chooser.masked_fill(~available, -th.inf)
    return target_q.gather(-1, chooser.argmax(dim=-1, keepdim=True)).squeeze(-1)


def action_gap(
    target_q: th.Tensor, actions: th.Tensor, state: th.Tensor, available: th.Tensor | None, target_mixer: Callable
) -> th.Tensor:
    """V'(s) - Q'(s, a) of advantage learning (Bellemare et al. 2016): the target mixer's value of every agent's
    best available action minus that of the actions taken, ``(B, T, 1)`` (or per agent without a mixer); >= 0,
    the mixer being monotonic. Rows without an available action (padding) count the action taken as best."""
    taken = target_q.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    if available is not None:
        target_q = target_q.masked_fill(~available, -th.inf)
    best = target_q.max(dim=-1).values
    best = th.where(th.isinf(best), taken, best)
    return target_mixer(best, state) - target_mixer(taken, state)


def training_rewards(
    batch: EpisodeBatch,
    transforms: tuple[RewardTransform, ...],
    coefficients: Mapping[str, Coefficient],
    per_agent: bool = False,
) -> th.Tensor:
    """The rewards the targets use: the batch's (each agent's part, ``(B, T, N)``, ``per_agent``), through each
    active transform in order."""
    rewards = batch.agent_rewards if per_agent else batch.rewards
    for transform in transforms:
        coef = coefficients[transform.name]
        if active(coef):
            rewards = transform.apply(rewards, batch, coef, coefficients["gamma"], per_agent)
    return rewards


def masked_td_error(
    batch: EpisodeBatch, values: th.Tensor, targets: th.Tensor, huber_delta: float | None = None
) -> tuple[th.Tensor, th.Tensor]:
    """The masked mean of the squared TD errors (or their Huber loss with ``huber_delta``: ``e^2`` within delta,
    ``2 delta |e| - delta^2`` beyond, so that both agree where the error is small), importance-weighted with
    prioritised replay, and the masked errors."""
    mask = batch.mask.expand_as(values)
    td_error = (values - targets) * mask
    if huber_delta is None:
        losses = td_error**2
    else:
        size = td_error.abs()
        losses = th.where(size <= huber_delta, td_error**2, 2.0 * huber_delta * size - huber_delta**2)
    losses = losses if batch.weights is None else batch.weights * losses
    return losses.sum() / mask.sum(), td_error


def td_loss(
    batch: EpisodeBatch,
    target_q: th.Tensor,
    networks: Networks,
    rule: LearningRule,
    coefficients: Mapping[str, Coefficient],
) -> LossParts:
    """The loss of a batch of episodes: the masked mean squared TD error of the mixed value (plus beta times the
    per-agent one), given the target network's Q-values of the batch, ``(B, T+1, N, A)``.

    :param coefficients: gamma, td_lambda, advantage_coef, each transform's coefficient under its name, and optionally
        ``target_scale`` (default 1), the factor of the target networks' values (a reward scale that has moved since
        the last target update)
    """
    c = coefficients
    obs, actions = batch.observations, batch.actions
    q = networks.unroll(obs, actions)  # (B, T+1, N, A)
    q_taken = q[:, :-1].gather(-1, actions.unsqueeze(-1)).squeeze(-1)  # (B, T, N)
    with th.no_grad():
        available = obs["action_mask"] > 0 if "action_mask" in obs else None
        next_q = next_q_values(
            q.detach()[:, 1:], target_q[:, 1:], None if available is None else available[:, 1:], rule.double_q
        )
        scale = c.get("target_scale", 1.0)  # the target networks' values in the units of the training reward now
        next_value = scale * networks.target_mixer(next_q, obs["state"][:, 1:])  # (B, T, 1) or (B, T, N)
        rewards = training_rewards(batch, rule.transforms, c)
        targets = td_lambda_targets(rewards, batch.terminated, batch.mask, next_value, c["gamma"], c["td_lambda"])
        if active(c["advantage_coef"]):
            step_available = None if available is None else available[:, :-1]
            gap = action_gap(target_q[:, :-1], actions, obs["state"][:, :-1], step_available, networks.target_mixer)
            targets = targets - c["advantage_coef"] * scale * gap
        if rule.agent_td_coef > 0.0:
            agent_rewards = training_rewards(batch, rule.transforms, c, per_agent=True)
            agent_targets = td_lambda_targets(
                agent_rewards, batch.terminated, batch.mask, scale * next_q, c["gamma"], c["td_lambda"]
            )
    q_tot = networks.mixer(q_taken, obs["state"][:, :-1])
    loss, td_error = masked_td_error(batch, q_tot, targets, rule.huber_delta)
    if rule.agent_td_coef > 0.0:
        # summed over the agents, as VDN's team error sums theirs (without a mixer the team loss is per agent too)
        agent_loss, _ = masked_td_error(batch, q_taken, agent_targets, rule.huber_delta)
        loss = loss + rule.agent_td_coef * agent_loss * q_taken.shape[-1] / q_tot.shape[-1]
    return LossParts(loss, td_error, q_tot, targets)


def loss_statistics(batch: EpisodeBatch, parts: LossParts) -> tuple[dict[str, float], np.ndarray]:
    """The logged statistics of a loss (``q_taken_mean``, ``target_mean``, ``td_error_abs``) and each episode's
    new priority (its mean absolute TD error)."""
    td_error, q_tot, targets = parts.td_error.detach(), parts.q_tot.detach(), parts.targets
    mask = batch.mask.expand_as(q_tot)
    priorities = (td_error.abs().sum(dim=(1, 2)) / mask.sum(dim=(1, 2)).clamp(min=1)).cpu().numpy()
    n_real = mask.sum().item()
    stats = {
        "q_taken_mean": float((q_tot * mask).sum().item() / n_real),
        "target_mean": float((targets * mask).sum().item() / n_real),
        "td_error_abs": float(td_error.abs().sum().item() / n_real),
    }
    return stats, priorities
