"""The update protocol of :class:`~sb3_gaxnet.GAXNetQMIX`: the public steps of a training phase.

``train()`` is :meth:`UpdateProtocol.begin_update`, then per gradient step :meth:`~UpdateProtocol.sample_batch`,
:meth:`~UpdateProtocol.compute_loss`, the backward pass and :meth:`~UpdateProtocol.apply_gradients`, then
:meth:`~UpdateProtocol.end_update`. :class:`sb3_gaxnet.Population` runs the same steps for each replica, with
the loss of all replicas one batched computation (:func:`~sb3_gaxnet.gaxnet_qmix.targets.td_loss` mapped over
them); what it must keep equal across replicas is :meth:`~UpdateProtocol.lockstep_settings`, what may differ
:meth:`~UpdateProtocol.loss_coefficients`.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.utils import polyak_update

from sb3_gaxnet.common.buffers import EpisodeBatch
from sb3_gaxnet.gaxnet_qmix.targets import RULE_COEFFICIENTS, LossParts, Networks, loss_statistics, td_loss


class UpdateProtocol:
    """The training half of :class:`~sb3_gaxnet.GAXNetQMIX` (a mixin of its ``OffPolicyAlgorithm``)."""

    def train(self, gradient_steps: int, batch_size: int) -> None:
        """``gradient_steps`` updates, each through the update protocol that :class:`sb3_gaxnet.Population` uses too:
        :meth:`begin_update`, then per step :meth:`sample_batch`, :meth:`compute_loss`, the backward pass and
        :meth:`apply_gradients`, then :meth:`end_update`."""
        if self.replay_buffer.n_episodes < batch_size:
            return
        self.begin_update()
        stats: dict[str, list[float]] = defaultdict(list)
        for _ in range(gradient_steps):
            batch = self.sample_batch(batch_size)
            parts = self.compute_loss(batch)
            self.policy.optimizer.zero_grad()
            parts.loss.backward()
            self.apply_gradients(batch, parts, stats)
        self.end_update(gradient_steps, stats)

    @property
    def n_updates(self) -> int:
        """Gradient steps taken so far (logged as ``train/n_updates``)."""
        return self._n_updates

    def begin_update(self) -> None:
        """Before the gradient steps of a training phase: training mode and the learning rate of the schedule."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

    def sample_batch(self, batch_size: int) -> EpisodeBatch:
        """A batch of ``batch_size`` stored episodes (a prioritised replay anneals its importance sampling over the run)."""
        return self.replay_buffer.sample(batch_size, progress=1.0 - self._current_progress_remaining)

    def target_q_values(self, batch: EpisodeBatch) -> th.Tensor:
        """The target network's Q-values of the batch's episodes, ``(B, T+1, N, A)``. The target network changes
        only at target updates, so each episode's are computed once in between and kept (:attr:`target_value_cache`)."""
        with th.no_grad():
            return self.target_value_cache.unroll(self.q_net_target, self.replay_buffer, batch)

    def networks(self) -> Networks:
        """The model's own networks, as :func:`~sb3_gaxnet.gaxnet_qmix.targets.td_loss` calls them."""
        return Networks(self.q_net.unroll, self.mixer_net, self.mixer_net_target)

    def loss_coefficients(self) -> dict[str, float]:
        """The coefficients of the loss: gamma, td_lambda, advantage_coef, each reward transform's (under its name, as
        the loss takes it: :meth:`~sb3_gaxnet.common.reward_transforms.RewardTransform.loss_coef`) and ``target_scale``,
        the product of the transforms' :meth:`~sb3_gaxnet.common.reward_transforms.RewardTransform.target_factor`. Only
        these may differ between the replicas of a :class:`sb3_gaxnet.Population`."""
        transforms = {transform.name: transform.loss_coef() for transform in self.learning_rule.transforms}
        target_scale = float(np.prod([transform.target_factor() for transform in self.learning_rule.transforms]))
        return {**{name: getattr(self, name) for name in RULE_COEFFICIENTS}, **transforms, "target_scale": target_scale}

    def lockstep_settings(self) -> dict[str, Any]:
        """What shapes the batched update besides the loss coefficients: the networks, the batches and the
        structure of the loss. The replicas of a :class:`sb3_gaxnet.Population` must agree on all of it."""
        rule = self.learning_rule
        return {
            "policy_class": self.policy_class,
            "policy_kwargs": self.policy_kwargs,
            "mixer": self.mixer,
            "batch_size": self.batch_size,
            "gradient_steps": self.gradient_steps,
            "train_freq": self.train_freq,
            "n_envs": self.n_envs,
            "replay_buffer_class": self.replay_buffer_class,
            "device": self.device,
            **rule._replace(transforms=tuple((t.name, t.term) for t in rule.transforms))._asdict(),
        }

    def compute_loss(self, batch: EpisodeBatch, target_q: th.Tensor | None = None) -> LossParts:
        """The loss of a batch (``docs/algorithm.rst``, section Learning rule) with the model's networks, rule and
        coefficients; ``target_q`` defaults to :meth:`target_q_values`."""
        target_q = self.target_q_values(batch) if target_q is None else target_q
        return td_loss(batch, target_q, self.networks(), self.learning_rule, self.loss_coefficients())

    def trained_parameters(self) -> list[th.nn.Parameter]:
        """What the optimiser trains: the agent network's parameters, then the mixer's."""
        return [*self.q_net.parameters(), *self.mixer_net.parameters()]

    def apply_gradients(self, batch: EpisodeBatch, parts: LossParts, stats: dict[str, list[float]]) -> None:
        """The rest of a gradient step once the gradients are in place: the batch's new priorities, clipping,
        the optimiser's step, and the step's statistics appended to ``stats``."""
        step_stats, priorities = loss_statistics(batch, parts)
        self.replay_buffer.update_priorities(batch.indices, priorities)
        grad_norm = th.nn.utils.clip_grad_norm_(self.trained_parameters(), self.max_grad_norm)
        self.policy.optimizer.step()
        for key, value in {**step_stats, "loss": parts.loss.item(), "grad_norm": grad_norm.item()}.items():
            stats[key].append(value)

    def end_update(self, gradient_steps: int, stats: dict[str, list[float]]) -> None:
        """After a training phase: count its steps, update the targets when due, log the statistics' means."""
        self._n_updates += gradient_steps
        self._maybe_update_target()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for key, values in stats.items():
            self.logger.record(f"train/{key}", float(np.mean(values)))

    def _maybe_update_target(self) -> None:
        """Every ``target_update_interval`` episodes: copy (tau = 1) or average (tau < 1) into the targets."""
        # Checked once per train() call, i.e. after a rollout, and counted in finished episodes (not
        # gradient steps as in SB3's DQN): with n_envs envs, one rollout finishes n_envs episodes, so
        # the interval is met at the first rollout end at or after it.
        if self._episode_num - self._last_target_update >= self.target_update_interval:
            polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
            polyak_update(self.mixer_net.parameters(), self.mixer_net_target.parameters(), self.tau)
            self._last_target_update = self._episode_num
            for transform in self.learning_rule.transforms:
                transform.on_target_update()
