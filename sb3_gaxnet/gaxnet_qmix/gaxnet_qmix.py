"""GAXNetQMIX: episode Q-learning of recurrent multi-agent utilities with a monotonic mixer."""

from __future__ import annotations

import io
import json
import os
import pathlib
import zipfile
from collections import defaultdict
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, RolloutReturn, Schedule, TrainFreq
from stable_baselines3.common.utils import LinearSchedule, polyak_update, should_collect_more_steps
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_gaxnet.common.buffers import (
    EpisodeBatch,
    EpisodeReplayBuffer,
    EpisodeValueCache,
    PrioritizedEpisodeReplayBuffer,
)
from sb3_gaxnet.common.callbacks import declared_attribute, declared_callbacks
from sb3_gaxnet.common.mixers import MIXERS
from sb3_gaxnet.common.save_util import atomic_save
from sb3_gaxnet.common.spaces import JointSpaces
from sb3_gaxnet.gaxnet_qmix.policies import AttentionPolicy, GAXNetPolicy, MultiAgentQPolicy, RNNPolicy

SelfGAXNetQMIX = TypeVar("SelfGAXNetQMIX", bound="GAXNetQMIX")


class Networks(NamedTuple):
    """What the loss calls: the online unroll and the online and target mixers (the model's own, or functional
    stand-ins with other parameters). The target network's unroll comes in precomputed (:meth:`GAXNetQMIX._target_q`)."""

    unroll: Callable[[dict[str, th.Tensor], th.Tensor], th.Tensor]
    mixer: Callable[[th.Tensor, th.Tensor], th.Tensor]
    target_mixer: Callable[[th.Tensor, th.Tensor], th.Tensor]


class LossCoefficients(NamedTuple):
    """The hyperparameters that enter only the targets: Python floats (the model's own), or, for a
    :class:`sb3_gaxnet.Population` whose replicas differ in one, that replica's value as a 0-d tensor
    under ``vmap``. A tensor always takes its term's branch; a replica whose value is 0 then gets exactly
    what the branch's absence gives (0 times a finite term; TD(0) through the TD(lambda) recursion)."""

    gamma: float | th.Tensor
    td_lambda: float | th.Tensor
    shaping_coef: float | th.Tensor
    cost_coef: float | th.Tensor
    advantage_coef: float | th.Tensor


def _active(coefficient: float | th.Tensor) -> bool:
    """Whether a term of the loss is computed: its coefficient is > 0, or differs between replicas."""
    return th.is_tensor(coefficient) or coefficient > 0.0


def _check_hyperparameters(gamma, initial_eps, final_eps, fraction, gradient_steps) -> None:
    """Reject values outside the ranges the learning rule is defined for (each error names the value)."""
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma}")
    for name, value in (("exploration_initial_eps", initial_eps), ("exploration_final_eps", final_eps)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"exploration_fraction must be in [0, 1], got {fraction}")
    if gradient_steps == 0 or gradient_steps < -1:
        raise ValueError(f"gradient_steps must be >= 1, or -1 for as many as environment steps, got {gradient_steps}")


class GAXNetQMIX(OffPolicyAlgorithm):
    """GAXNet-QMIX: recurrent agents that attend to their neighbours and exchange attention weights
    (semantic representations), trained with a monotonic QMIX mixer for centralised training and
    decentralised execution.

    Paper: "Attention-based Reinforcement Learning for Real-Time UAV Semantic Communication",
    Yun et al. (2021), https://arxiv.org/abs/2105.10716; the mixer and the learning rule are
    PyMARL's QMIX (Rashid et al. 2018, https://arxiv.org/abs/1803.11485). The reading implemented
    here is documented in ``docs/algorithm.rst``.

    Works on any env with the joint observation contract (:mod:`sb3_gaxnet.common.spaces`): the
    UAV task ``UAVURLLC-v0``, or a PettingZoo parallel env wrapped by ``PettingZooJointEnv``.
    The env may be the only positional argument (``GAXNetQMIX("UAVURLLC-v0")``, default policy)
    or follow SB3's order (``GAXNetQMIX("RNNPolicy", env)``): a first argument that is not a
    policy alias or class is taken as the env when ``env`` is not given.

    **Units.** ``buffer_size`` and ``batch_size`` count *episodes*; ``target_update_interval``
    counts episodes too; ``learning_starts`` and ``total_timesteps`` count environment steps
    (one step of all agents). Training starts once the buffer holds ``batch_size`` episodes.
    With ``train_freq=(1, "episode")`` one rollout is one episode per environment (the paper's
    "iteration"), followed by ``gradient_steps`` updates on batches of whole episodes.

    :param policy: ``"GAXNetPolicy"`` (default), ``"AttentionPolicy"``, ``"RNNPolicy"`` or a policy class
    :param env: the environment: an id, a Gymnasium env, or a ``VecEnv`` (the batched
        ``uav_urllc.make_uav_vec_env(n_envs)`` is the fast path)
    :param learning_rate: Adam learning rate, or a schedule of the remaining progress (paper: 8e-4 for GAXNet)
    :param buffer_size: replay capacity in episodes
    :param learning_starts: environment steps of uniformly random actions before the policy acts
    :param batch_size: episodes per gradient step (paper: 64)
    :param tau: target update coefficient: 1 for a hard copy, < 1 for Polyak averaging
    :param gamma: discount factor
    :param train_freq: collect this many steps or episodes between trainings, e.g. ``(1, "episode")``
    :param gradient_steps: gradient steps after each rollout (-1: as many as environment steps)
    :param target_update_interval: update the target networks every this many episodes
    :param exploration_fraction: fraction of the run over which epsilon falls from initial to final
    :param exploration_initial_eps: initial epsilon of the per-agent epsilon-greedy exploration
    :param exploration_final_eps: final epsilon
    :param max_grad_norm: gradient-norm clipping
    :param mixer: ``"qmix"`` (monotonic mixing), ``"vdn"`` (sum) or ``None`` (independent learners)
    :param mixer_kwargs: ``embed_dim`` (32) and ``hypernet_dim`` (64) of the QMIX mixer
    :param td_lambda: lambda of TD(lambda) targets; 0 gives one-step targets
    :param double_q: pick the next action with the online network (double Q-learning)
    :param shaping_coef: c of potential-based shaping of the *training* reward (Ng, Harada and Russell
        1999): the targets use r + c (gamma Phi(s') - Phi(s)), with Phi(s') = 0 after a termination;
        0 (default, the paper's) leaves the reward alone. Logs, evaluations and results always see
        the env's reward
    :param shaping_potential: Phi, a function of a batch of joint observations (torch tensors
        ``(..., *shape)`` per key) to ``(...)``; default: the env's ``shaping_potential`` attribute
        (the UAV task declares ``-sum_n max(d_n - d_c, 0) / L``)
    :param advantage_coef: alpha of advantage learning (Bellemare et al. 2016, "Increasing the Action
        Gap"): the targets are lowered by alpha (V'(s) - Q'(s, a)), the target mixer's value of the
        greedy joint action minus that of the action taken, so that a worse action's value falls
        below the best one's; 0 (default, the paper's) leaves the targets alone
    :param cost_coef: k of a training cost (beyond the paper): the targets use r - k C(s'), where C is the
        env's ``training_cost`` (the UAV task's collisions, priced as its reward prices them, so that a
        collision counts 1 + k times in training); unlike shaping this changes what is optimal, toward
        fewer of what C counts. 0 (default, the paper's) leaves the reward alone; logs, evaluations and
        results always see the env's reward
    :param training_cost: C, a function of a batch of joint observations to ``(...)`` (with a ``per_agent``
        method to ``(..., N)`` for ``agent_td_coef``); default: the env's ``training_cost`` attribute
    :param agent_td_coef: beta of an auxiliary per-agent TD loss (beyond the paper): each agent's utility Q_n
        is also fitted to its own part of the reward, r^n + gamma Q'_n(s', a'_n), with weight beta per agent
        (TD(lambda) and shaping as for the team, shaping with the potential's ``per_agent`` terms), which
        gives every agent its own credit where the reward is a sum of per-agent parts. Needs an env whose
        step infos carry ``"agent_rewards"`` (N,) that sum to the reward (the UAV task, PettingZoo envs
        through ``PettingZooJointEnv``); 0 (default, the paper's) trains on the team TD error only
    :param prioritized_replay: replay episodes by priority (their mean absolute TD error), with
        importance-sampling weights (:class:`~sb3_gaxnet.common.buffers.PrioritizedEpisodeReplayBuffer`)
    :param priority_alpha: alpha of the prioritised replay (0: uniform)
    :param priority_beta: initial importance-sampling exponent, raised linearly to 1 over the run
    :param stats_window_size: episodes averaged in the ``rollout/`` logs
    :param tensorboard_log: TensorBoard log folder (None: no TensorBoard)
    :param policy_kwargs: policy arguments (``hidden_dim``, ``attention_dim``, ``sr_mode``,
        ``share_parameters``, ``last_action``, ``optimizer_kwargs``)
    :param verbose: 0 silent, 1 info, 2 debug
    :param seed: seed of the random generators
    :param device: ``"auto"``, ``"cpu"`` or ``"cuda"``
    :param _init_setup_model: build the networks at construction
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "GAXNetPolicy": GAXNetPolicy,
        "AttentionPolicy": AttentionPolicy,
        "RNNPolicy": RNNPolicy,
    }
    default_policy: ClassVar[str] = "GAXNetPolicy"
    policy: MultiAgentQPolicy
    replay_buffer: EpisodeReplayBuffer  # type: ignore[assignment]
    exploration_schedule: Schedule

    def __init__(
        self,
        policy: str | type[MultiAgentQPolicy] | GymEnv | None = None,
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = 8e-4,
        buffer_size: int = 5000,
        learning_starts: int = 0,
        batch_size: int = 64,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = (1, "episode"),
        gradient_steps: int = 1,
        target_update_interval: int = 200,
        exploration_fraction: float = 0.2,
        exploration_initial_eps: float = 0.3,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10.0,
        mixer: str | None = "qmix",
        mixer_kwargs: dict[str, Any] | None = None,
        td_lambda: float = 0.0,
        double_q: bool = True,
        shaping_coef: float = 0.0,
        shaping_potential: Callable[[dict[str, th.Tensor]], th.Tensor] | None = None,
        advantage_coef: float = 0.0,
        cost_coef: float = 0.0,
        training_cost: Callable[[dict[str, th.Tensor]], th.Tensor] | None = None,
        agent_td_coef: float = 0.0,
        prioritized_replay: bool = False,
        priority_alpha: float = 0.6,
        priority_beta: float = 0.4,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        policy, env = self._split_policy_and_env(policy, env)
        if policy_kwargs and {"mixer", "mixer_kwargs"} & set(policy_kwargs):
            raise ValueError("pass mixer and mixer_kwargs to the algorithm, not in policy_kwargs")
        if mixer not in MIXERS:
            raise ValueError(f"mixer must be one of {MIXERS}, got {mixer!r}")
        if env is None and _init_setup_model:
            raise ValueError(
                f"{type(self).__name__} needs an env to build its networks: pass one (an id such as 'UAVURLLC-v0', "
                "a Gymnasium env or a VecEnv), or load a saved model with load()"
            )
        _check_hyperparameters(gamma, exploration_initial_eps, exploration_final_eps, exploration_fraction, gradient_steps)
        if shaping_coef < 0:
            raise ValueError(f"shaping_coef must be >= 0, got {shaping_coef}")
        if not 0.0 <= advantage_coef < 1.0:
            raise ValueError(f"advantage_coef must be in [0, 1), got {advantage_coef}")
        if cost_coef < 0:
            raise ValueError(f"cost_coef must be >= 0, got {cost_coef}")
        if agent_td_coef < 0:
            raise ValueError(f"agent_td_coef must be >= 0, got {agent_td_coef}")
        if not 0.0 <= priority_beta <= 1.0:
            raise ValueError(f"priority_beta must be in [0, 1], got {priority_beta}")
        if not 0.0 <= td_lambda <= 1.0:
            raise ValueError(f"td_lambda must be in [0, 1], got {td_lambda}")
        if not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {tau}")
        if target_update_interval < 1:
            raise ValueError(f"target_update_interval must be >= 1 episode, got {target_update_interval}")
        if batch_size < 1 or buffer_size < batch_size:
            raise ValueError(f"need 1 <= batch_size <= buffer_size (in episodes), got {batch_size} and {buffer_size}")
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=None,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
        )
        self.target_update_interval = target_update_interval
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.max_grad_norm = max_grad_norm
        self.mixer = mixer
        self.mixer_kwargs = mixer_kwargs or {}
        self.td_lambda = td_lambda
        self.double_q = double_q
        self.shaping_coef = shaping_coef
        self.shaping_potential = shaping_potential
        self.advantage_coef = advantage_coef
        self.cost_coef = cost_coef
        self.training_cost = training_cost
        self.agent_td_coef = agent_td_coef
        self.prioritized_replay = prioritized_replay
        self.priority_alpha = priority_alpha
        self.priority_beta = priority_beta
        self.exploration_rate = exploration_initial_eps
        self.max_episode_steps: int | None = None
        self.own_views: tuple[str, ...] = ()  # observation keys the env builds from "own" (not stored in the replay)
        self._last_target_update = 0
        self._rnn_state: tuple[np.ndarray, ...] | None = None
        if self.env is not None:
            self._check_env(self.env)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ construction
    @classmethod
    def _split_policy_and_env(cls, policy, env):
        """Allow the env as the only positional argument (see the class docstring)."""
        if policy is None:
            return cls.default_policy, env
        is_policy = (isinstance(policy, str) and policy in cls.policy_aliases) or (
            isinstance(policy, type) and issubclass(policy, BasePolicy)
        )
        if is_policy:
            return policy, env
        if env is None:
            if isinstance(policy, str) and policy.endswith("Policy"):
                raise ValueError(f"unknown policy {policy!r}; choose one of {sorted(cls.policy_aliases)} or a policy class")
            return cls.default_policy, policy
        raise ValueError(f"policy must be one of {sorted(cls.policy_aliases)} or a policy class, got {policy!r}")

    def _check_env(self, env: VecEnv) -> None:
        JointSpaces.from_spaces(env.observation_space, env.action_space, type(self).__name__)
        if isinstance(env, VecNormalize):
            raise ValueError(f"{type(self).__name__} does not support VecNormalize; normalise inside the env instead")

    @staticmethod
    def _infer_max_episode_steps(env: VecEnv) -> int:
        for getter in (
            lambda: env.get_attr("max_episode_steps")[0],
            lambda: env.get_attr("spec")[0].max_episode_steps,
        ):
            try:
                value = getter()
            except AttributeError:
                continue
            if isinstance(value, int) and value > 0:
                return value
        raise ValueError(
            "cannot find the episode length of the env: give it a time limit (gym.make(..., max_episode_steps=T)) "
            "or a max_episode_steps attribute"
        )

    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.policy_kwargs = {**self.policy_kwargs, "mixer": self.mixer, "mixer_kwargs": self.mixer_kwargs}
        self.policy = self.policy_class(self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs)
        self.policy = self.policy.to(self.device)
        if self.env is not None:
            self.max_episode_steps = self._infer_max_episode_steps(self.env)
            self.own_views = tuple(declared_attribute(self.env, "own_views") or ())
        if self.replay_buffer is None and self.max_episode_steps is not None:
            self.replay_buffer = self._make_replay_buffer()
        self._convert_train_freq()
        self._create_aliases()
        self._target_cache = EpisodeValueCache()
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )

    def _make_replay_buffer(self) -> EpisodeReplayBuffer:
        prioritized = self.prioritized_replay
        buffer_class = PrioritizedEpisodeReplayBuffer if prioritized else EpisodeReplayBuffer
        extra = {"alpha": self.priority_alpha} if prioritized else {}
        return buffer_class(
            self.buffer_size,
            self.observation_space,  # type: ignore[arg-type]
            self.action_space,  # type: ignore[arg-type]
            max_episode_steps=self.max_episode_steps,  # type: ignore[arg-type]
            n_envs=self.n_envs,
            device=self.device,
            own_views=self.own_views,
            agent_rewards=self.agent_td_coef > 0.0,
            **extra,
        )

    def _create_aliases(self) -> None:
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        self.mixer_net = self.policy.mixer
        self.mixer_net_target = self.policy.mixer_target

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``. An env with another number of agents is accepted when the policy's weights
        do not depend on it (:attr:`MultiAgentQPolicy.any_n`): the agent networks are kept and the
        mixer, whose size depends on N and the state, starts afresh (it is needed only for training)."""
        env = self._wrap_env(maybe_make_env(env, self.verbose), self.verbose)
        self._check_env(env)
        self._adapt_to_agents(env)
        super().set_env(env, force_reset)
        self.max_episode_steps = self._infer_max_episode_steps(self.env)  # type: ignore[arg-type]
        self.own_views = tuple(declared_attribute(self.env, "own_views") or ())  # type: ignore[arg-type]
        buffer = self.replay_buffer
        fits = buffer is not None and buffer.fits(*self._spaces(), self.own_views, self.agent_td_coef > 0.0)
        if not fits or buffer.max_episode_steps != self.max_episode_steps:
            self.replay_buffer = self._make_replay_buffer()
        self._rnn_state = None

    def _spaces(self) -> tuple[spaces.Dict, spaces.MultiDiscrete]:
        return self.observation_space, self.action_space  # type: ignore[return-value]

    def _adapt_to_agents(self, env: VecEnv) -> None:
        """Rebuild the policy for ``env``'s number of agents, or say why it cannot run there."""
        trained = JointSpaces.from_spaces(self.observation_space, self.action_space)
        given = JointSpaces.from_spaces(env.observation_space, env.action_space)
        if given == trained:
            return
        per_agent = ("n_actions", "own_dim", "pair_dim", "has_action_mask")
        differences = [
            f"{key} {getattr(trained, key)} vs {getattr(given, key)}"
            for key in per_agent
            if getattr(trained, key) != getattr(given, key)
        ]
        if differences:
            raise ValueError(f"the model's agents do not fit the env's (trained vs env: {', '.join(differences)})")
        if given.n_agents != trained.n_agents and not self.policy.any_n:
            raise ValueError(
                f"the model was trained for {trained.n_agents} agents, the env has {given.n_agents}; only a policy whose "
                "weights do not depend on N runs with another N (attention policies with share_parameters=True, "
                "agent_id=False and sr_mode='pairwise' or no exchange)"
            )
        agents = self.policy.q_net.state_dict()
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.policy = self.policy_class(self.observation_space, self.action_space, self.lr_schedule, **self.policy_kwargs)
        self.policy = self.policy.to(self.device)
        self.policy.q_net.load_state_dict(agents)
        self.policy.q_net_target.load_state_dict(agents)
        self._create_aliases()
        self.replay_buffer = None

    # ------------------------------------------------------------------ acting
    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Actions and the next recurrent state; epsilon-greedy per agent unless ``deterministic``.

        :param observation: the joint observation (batched over environments or not)
        :param state: the recurrent state returned by the previous call (None: episode start)
        :param episode_start: ``(n_envs,)`` booleans; where true the state is reset first
        :param deterministic: greedy actions
        """
        return self.policy.act(observation, state, episode_start, 0.0 if deterministic else self.exploration_rate)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        resets_env = reset_num_timesteps or self._last_obs is None
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if resets_env:
            self.replay_buffer.discard_in_progress()
            self._rnn_state = None
            self._last_target_update = self._episode_num
        return total_timesteps, callback

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        """SB3's callback setup, with the callbacks the env declares (its task metrics) run first."""
        declared = declared_callbacks(self.env)
        if declared:
            given = callback if isinstance(callback, list) else [] if callback is None else [callback]
            callback = [*declared, *given]
        return super()._init_callback(callback, progress_bar)

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: ReplayBuffer,
        action_noise: ActionNoise | None = None,
        learning_starts: int = 0,
        log_interval: int | None = None,
    ) -> RolloutReturn:
        """Step all environments with the recurrent policy and store whole episodes."""
        buffer: EpisodeReplayBuffer = replay_buffer  # type: ignore[assignment]
        self.policy.set_training_mode(False)
        n_steps, n_episodes = 0, 0
        callback.on_rollout_start()
        while should_collect_more_steps(train_freq, n_steps, n_episodes):
            epsilon = 1.0 if self.num_timesteps < learning_starts else self.exploration_rate
            actions, self._rnn_state = self.policy.act(self._last_obs, self._rnn_state, self._last_episode_starts, epsilon)
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs
            n_steps += 1

            callback.update_locals(locals())
            if not callback.on_step():
                return RolloutReturn(n_steps * env.num_envs, n_episodes, continue_training=False)

            self._update_info_buffer(infos, dones)
            # A VecEnv auto-resets finished envs: new_obs[i] is already the first observation of the
            # next episode, and the last one of the finished episode is in infos[i]. Store that one,
            # on a copy, so that the targets of the final step bootstrap from the right observation.
            next_obs = {key: np.array(value, copy=True) for key, value in new_obs.items()}
            for i in np.flatnonzero(dones):
                for key, value in infos[i]["terminal_observation"].items():
                    next_obs[key][i] = value
            # An episode cut by the time limit is done but not terminated: its last target bootstraps.
            truncated = np.array([info.get("TimeLimit.truncated", False) for info in infos])
            agent_rewards = _agent_rewards(infos) if buffer.agent_rewards is not None else None
            buffer.add(self._last_obs, next_obs, actions, rewards, dones & ~truncated, dones, agent_rewards)  # type: ignore[arg-type]
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones

            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self._on_step()
            for _ in np.flatnonzero(dones):
                n_episodes += 1
                self._episode_num += 1
                if log_interval is not None and self._episode_num % log_interval == 0:
                    self.dump_logs()
        callback.on_rollout_end()
        return RolloutReturn(n_steps * env.num_envs, n_episodes, continue_training=True)

    def _on_step(self) -> None:
        self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    # ------------------------------------------------------------------ training
    def train(self, gradient_steps: int, batch_size: int) -> None:
        if self.replay_buffer.n_episodes < batch_size:
            return
        self._start_training()
        stats: dict[str, list[float]] = defaultdict(list)
        for _ in range(gradient_steps):
            batch = self._sample(batch_size)
            loss, step_stats, priorities = self._loss(batch)
            self.policy.optimizer.zero_grad()
            loss.backward()
            self._finish_step(batch, priorities, {**step_stats, "loss": loss.item()}, stats)
        self._finish_training(gradient_steps, stats)

    def _start_training(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

    def _finish_step(self, batch: EpisodeBatch, priorities: np.ndarray, step_stats: dict[str, float], stats) -> None:
        """The rest of a gradient step once the gradients are in place: priorities, clipping, the optimiser."""
        if isinstance(self.replay_buffer, PrioritizedEpisodeReplayBuffer):
            self.replay_buffer.update_priorities(batch.indices, priorities)
        grad_norm = th.nn.utils.clip_grad_norm_(self._trained_parameters(), self.max_grad_norm)
        self.policy.optimizer.step()
        for key, value in {**step_stats, "grad_norm": grad_norm.item()}.items():
            stats[key].append(value)

    def _trained_parameters(self) -> list[th.nn.Parameter]:
        """What the optimiser trains: the agent network's parameters, then the mixer's."""
        return [*self.q_net.parameters(), *self.mixer_net.parameters()]

    def _finish_training(self, gradient_steps: int, stats: dict[str, list[float]]) -> None:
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

    def _sample(self, batch_size: int) -> EpisodeBatch:
        if isinstance(self.replay_buffer, PrioritizedEpisodeReplayBuffer):
            # beta rises linearly from priority_beta to 1 over the run
            beta = self.priority_beta + (1.0 - self.priority_beta) * (1.0 - self._current_progress_remaining)
            return self.replay_buffer.sample(batch_size, beta)
        return self.replay_buffer.sample(batch_size)

    def _loss(self, batch: EpisodeBatch) -> tuple[th.Tensor, dict[str, float], np.ndarray]:
        """Masked mean squared TD error of the mixed value over a batch of episodes, weighted per episode
        with prioritised replay (``docs/algorithm.rst``, section Learning rule).

        :return: the loss, its statistics, and each episode's mean absolute TD error (its new priority)
        """
        loss, td_error, q_tot, targets = self._td_loss(batch, self._target_q(batch))
        return loss, *self._loss_statistics(batch, td_error, q_tot, targets)

    def _target_q(self, batch: EpisodeBatch) -> th.Tensor:
        """The target network's Q-values of the batch's episodes, ``(B, T+1, N, A)``. The target network changes
        only at target updates, so each episode's are computed once in between and kept (``EpisodeValueCache``)."""
        with th.no_grad():
            return self._target_cache.unroll(self.q_net_target, self.replay_buffer, batch)

    def _loss_coefficients(self) -> LossCoefficients:
        return LossCoefficients(self.gamma, self.td_lambda, self.shaping_coef, self.cost_coef, self.advantage_coef)

    def _td_loss(
        self,
        batch: EpisodeBatch,
        all_target_q: th.Tensor,
        networks: Networks | None = None,
        coefficients: LossCoefficients | None = None,
    ) -> tuple[th.Tensor, ...]:
        """The loss and its parts (masked TD error, mixed value, targets) given the target network's Q-values of
        the batch (``(B, T+1, N, A)``, :meth:`_target_q`), tensor operations only, so that
        :class:`sb3_gaxnet.Population` can map it over replicas; ``networks`` and ``coefficients`` default to
        the model's own."""
        c = coefficients or self._loss_coefficients()
        unroll, mixer, target_mixer = networks or Networks(self.q_net.unroll, self.mixer_net, self.mixer_net_target)
        obs, actions = batch.observations, batch.actions
        q = unroll(obs, actions)  # (B, T+1, N, A)
        q_taken = q[:, :-1].gather(-1, actions.unsqueeze(-1)).squeeze(-1)  # (B, T, N)
        with th.no_grad():
            available = obs["action_mask"] > 0 if "action_mask" in obs else None
            target_q = all_target_q[:, 1:]
            chooser = q.detach()[:, 1:] if self.double_q else target_q
            if available is not None:
                chooser = chooser.masked_fill(~available[:, 1:], -th.inf)
            next_q = target_q.gather(-1, chooser.argmax(dim=-1, keepdim=True)).squeeze(-1)  # (B, T, N)
            next_value = target_mixer(next_q, obs["state"][:, 1:])  # (B, T, 1) or (B, T, N)
            targets = self._td_targets(batch, next_value, self._training_rewards(batch, coefficients=c), c)
            if _active(c.advantage_coef):
                gap = self._action_gap(all_target_q[:, :-1], actions, obs["state"][:, :-1], available, target_mixer)
                targets = targets - c.advantage_coef * gap
            if self.agent_td_coef > 0.0:
                agent_rewards = self._training_rewards(batch, per_agent=True, coefficients=c)
                agent_targets = self._td_targets(batch, next_q, agent_rewards, c)
        q_tot = mixer(q_taken, obs["state"][:, :-1])
        loss, td_error = self._squared_td_error(batch, q_tot, targets)
        if self.agent_td_coef > 0.0:
            # summed over the agents, as VDN's team error sums theirs (without a mixer the team loss is per agent too)
            agent_loss, _ = self._squared_td_error(batch, q_taken, agent_targets)
            loss = loss + self.agent_td_coef * agent_loss * q_taken.shape[-1] / q_tot.shape[-1]
        return loss, td_error, q_tot, targets

    @staticmethod
    def _squared_td_error(batch: EpisodeBatch, values: th.Tensor, targets: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The masked mean squared TD error (importance-weighted with prioritised replay) and the masked errors."""
        mask = batch.mask.expand_as(values)
        td_error = (values - targets) * mask
        squared = td_error**2 if batch.weights is None else batch.weights * td_error**2
        return squared.sum() / mask.sum(), td_error

    @staticmethod
    def _loss_statistics(batch: EpisodeBatch, td_error, q_tot, targets) -> tuple[dict[str, float], np.ndarray]:
        """The logged statistics of a loss and each episode's new priority (its mean absolute TD error)."""
        mask = batch.mask.expand_as(q_tot)
        priorities = (td_error.abs().sum(dim=(1, 2)) / mask.sum(dim=(1, 2)).clamp(min=1)).detach().cpu().numpy()
        n_real = mask.sum().item()
        stats = {
            "q_taken_mean": float((q_tot * mask).sum().item() / n_real),
            "target_mean": float((targets * mask).sum().item() / n_real),
            "td_error_abs": float(td_error.abs().sum().item() / n_real),
        }
        return stats, priorities

    def _action_gap(
        self, target_q: th.Tensor, actions: th.Tensor, state: th.Tensor, available: th.Tensor | None, target_mixer=None
    ) -> th.Tensor:
        """V'(s) - Q'(s, a) of advantage learning: the target mixer's value of every agent's best available
        action minus that of the actions taken, ``(B, T, 1)`` (or per agent without a mixer); >= 0, the
        mixer being monotonic. Rows without an available action (padding) count the action taken as best."""
        taken = target_q.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
        if available is not None:
            target_q = target_q.masked_fill(~available[:, :-1], -th.inf)
        best = target_q.max(dim=-1).values
        best = th.where(th.isinf(best), taken, best)
        target_mixer = self.mixer_net_target if target_mixer is None else target_mixer
        return target_mixer(best, state) - target_mixer(taken, state)

    def _training_rewards(
        self, batch: EpisodeBatch, per_agent: bool = False, coefficients: LossCoefficients | None = None
    ) -> th.Tensor:
        """The rewards the targets use: the env's, minus k C(s') with a training cost, plus c (gamma Phi(s') - Phi(s))
        with shaping (Phi(s') = 0 after a termination; padding steps are masked out of the loss). ``per_agent``:
        each agent's part of the reward, ``(B, T, N)``, with the per-agent terms C_n and Phi_n."""
        c = coefficients or self._loss_coefficients()
        rewards = batch.agent_rewards if per_agent else batch.rewards
        if _active(c.cost_coef):
            cost = self._per_step(self._declared("training_cost", "cost_coef"), batch.observations, per_agent)
            rewards = rewards - c.cost_coef * cost[:, 1:]
        if _active(c.shaping_coef):
            phi = self._per_step(self._declared("shaping_potential", "shaping_coef"), batch.observations, per_agent)
            rewards = rewards + c.shaping_coef * (c.gamma * (1.0 - batch.terminated) * phi[:, 1:] - phi[:, :-1])
        return rewards

    @staticmethod
    def _per_step(term: Callable, observations: dict[str, th.Tensor], per_agent: bool) -> th.Tensor:
        """A training-reward term of every observation: ``(B, T+1, N)`` per agent, else ``(B, T+1, 1)``."""
        if not per_agent:
            return term(observations).unsqueeze(-1)
        if not callable(getattr(term, "per_agent", None)):
            raise ValueError(
                f"agent_td_coef > 0 needs per-agent terms of the training reward: {term!r} has no per_agent(observations) "
                "method giving each agent's term, (..., N)"
            )
        return term.per_agent(observations)

    def _term(self, name: str) -> Callable[[dict[str, th.Tensor]], th.Tensor] | None:
        """The ``shaping_potential`` or ``training_cost`` given to the model, else the one its env declares
        (None if neither)."""
        given = getattr(self, name)
        if given is not None or self.env is None:
            return given
        return declared_attribute(self.env, name)

    def _declared(self, name: str, coef: str) -> Callable[[dict[str, th.Tensor]], th.Tensor]:
        """:meth:`_term`, which ``coef`` > 0 needs."""
        declared = self._term(name)
        if declared is None:
            raise ValueError(
                f"{coef} > 0 needs a {name}: pass {name}=..., or use an env that declares one (a {name} attribute)"
            )
        return declared

    def _td_targets(
        self,
        batch: EpisodeBatch,
        next_value: th.Tensor,
        rewards: th.Tensor | None = None,
        coefficients: LossCoefficients | None = None,
    ) -> th.Tensor:
        """y_t = r_t + gamma (1 - terminated_t) [(1 - lambda) V'(t+1) + lambda y_{t+1}], with y_T = V'(T).

        ``next_value[:, t]`` is the target mixer's value of the observation after step t; with
        lambda = 0 these are one-step targets. A time-limit end is not terminal: it bootstraps.
        ``rewards`` default to the batch's, ``coefficients`` (gamma, lambda) to the model's.
        """
        c = coefficients or self._loss_coefficients()
        rewards = batch.rewards if rewards is None else rewards
        not_done = 1.0 - batch.terminated
        if not _active(c.td_lambda):
            return rewards + c.gamma * not_done * next_value
        steps = next_value.shape[1]
        targets = th.zeros_like(next_value)
        running = next_value[:, -1]
        for t in reversed(range(steps)):
            # at the last real step of an episode (the next step is padding) the blend is V'(t+1)
            continues = batch.mask[:, t + 1] if t + 1 < steps else th.zeros_like(batch.mask[:, t])
            blend = next_value[:, t] + c.td_lambda * continues * (running - next_value[:, t])
            running = rewards[:, t] + c.gamma * not_done[:, t] * blend
            targets[:, t] = running
        return targets

    # ------------------------------------------------------------------ saving
    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "q_net",
            "q_net_target",
            "mixer_net",
            "mixer_net_target",
            "_rnn_state",
            "_target_cache",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []

    def save(self, path: str | pathlib.Path | io.BufferedIOBase, exclude=None, include=None) -> None:
        """SB3's ``save``, atomically: a failed save leaves the previous file at ``path`` intact."""
        parent_save = super().save
        atomic_save(path, lambda target: parent_save(target, exclude, include), "zip")

    def save_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """Pickle the episode replay buffer (atomically, as :meth:`save`)."""
        atomic_save(path, super().save_replay_buffer, "pkl")

    def load_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase, truncate_last_traj: bool = True) -> None:
        """Load an episode replay buffer saved with :meth:`save_replay_buffer` (episodes in progress are dropped).

        The file is unpickled: load only files you trust.
        """
        buffer = load_from_pkl(path, self.verbose)
        if not isinstance(buffer, EpisodeReplayBuffer):
            raise TypeError(f"expected an EpisodeReplayBuffer in {path}, got {type(buffer).__name__}")
        observation_space, action_space = self._spaces()
        if not buffer.fits(observation_space, action_space):
            shapes = {key: space.shape for key, space in observation_space.spaces.items()}
            raise ValueError(
                f"the replay buffer in {path} holds episodes of {buffer.n_agents} agents with observation shapes "
                f"{buffer.obs_shapes}; this model has {len(action_space.nvec)} agents and {shapes}"
            )
        if self.agent_td_coef > 0.0 and buffer.agent_rewards is None:
            raise ValueError(
                f"the replay buffer in {path} holds no agent rewards, which agent_td_coef={self.agent_td_coef} trains on"
            )
        buffer.device = self.device
        buffer.discard_in_progress()
        self.replay_buffer = buffer

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfGAXNetQMIX],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs,
    ) -> SelfGAXNetQMIX:
        """SB3's ``load``, with :meth:`set_env` for ``env`` (so another number of agents works where the
        policy allows it). The file is unpickled, as in SB3: load only files you trust."""
        _check_saved_algorithm(path, cls.__name__)
        if env is not None:
            env = cls._wrap_env(maybe_make_env(env, 0), 0)
            kwargs = {"n_envs": env.num_envs, **kwargs}
        model = super().load(path, None, device, custom_objects, print_system_info, force_reset, **kwargs)
        if env is not None:
            model.set_env(env, force_reset)
        return model

    def learn(
        self: SelfGAXNetQMIX,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "GAXNetQMIX",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfGAXNetQMIX:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)


def _agent_rewards(infos: list[dict[str, Any]]) -> np.ndarray:
    """The ``"agent_rewards"`` of every env's step info, ``(n_envs, N)``, or a clear error where they are missing."""
    missing = [i for i, info in enumerate(infos) if "agent_rewards" not in info]
    if missing:
        raise ValueError(
            f"agent_td_coef > 0 needs each agent's part of the reward in the step infos ('agent_rewards', (N,)); the infos "
            f"of envs {missing} have none (the UAV task and PettingZooJointEnv give them)"
        )
    return np.stack([np.asarray(info["agent_rewards"], dtype=np.float32) for info in infos])


def _check_saved_algorithm(path: Any, algorithm: str) -> None:
    """Raise a clear error when the zip at ``path`` holds a model of another algorithm (file-likes are not checked)."""
    if not isinstance(path, (str, os.PathLike)):
        return
    file = pathlib.Path(path)
    if not file.exists() and file.with_suffix(".zip").exists():
        file = file.with_suffix(".zip")
    try:
        with zipfile.ZipFile(file) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError):
        return  # SB3's loader reports missing or unreadable files
    if "mixer" not in data:
        source = data.get("policy_class", {}).get("__module__", "an unknown module")
        raise ValueError(f"{path} holds a model of another algorithm (its policy is from {source}), not a {algorithm} model")


class QMIX(GAXNetQMIX):
    """QMIX (Rashid et al. 2018, https://arxiv.org/abs/1803.11485): :class:`GAXNetQMIX` with PyMARL's
    recurrent agent (``RNNPolicy``) as the default policy; the paper's baseline."""

    default_policy: ClassVar[str] = "RNNPolicy"
