"""GAXNetQMIX: episode Q-learning of recurrent multi-agent utilities with a monotonic mixer."""

from __future__ import annotations

import io
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_gaxnet.common.buffers import EpisodeReplayBuffer
from sb3_gaxnet.common.callbacks import declared_attribute
from sb3_gaxnet.common.reward_transforms import RewardTransform, make_reward_transforms
from sb3_gaxnet.common.save_util import atomic_save
from sb3_gaxnet.common.spaces import JointSpaces
from sb3_gaxnet.common.value_cache import EpisodeValueCache
from sb3_gaxnet.gaxnet_qmix.arguments import (
    DEFAULT_LEARNING_RATE,
    check_arguments,
    check_saved_algorithm,
    default_gradient_steps,
    replay_buffer_class_of,
    split_policy_and_env,
)
from sb3_gaxnet.gaxnet_qmix.policies import AttentionPolicy, GAXNetPolicy, MultiAgentQPolicy, RNNPolicy
from sb3_gaxnet.gaxnet_qmix.rollouts import RolloutCollection
from sb3_gaxnet.gaxnet_qmix.targets import LearningRule
from sb3_gaxnet.gaxnet_qmix.training_state import TrainingState
from sb3_gaxnet.gaxnet_qmix.update import UpdateProtocol

SelfGAXNetQMIX = TypeVar("SelfGAXNetQMIX", bound="GAXNetQMIX")


class GAXNetQMIX(RolloutCollection, UpdateProtocol, TrainingState, OffPolicyAlgorithm):
    """GAXNet-QMIX: recurrent agents that attend to their neighbours and exchange attention weights (semantic
    representations), trained with a monotonic QMIX mixer for centralised training and decentralised execution.

    Paper: "Attention-based Reinforcement Learning for Real-Time UAV Semantic Communication",
    Yun et al. (2021), https://arxiv.org/abs/2105.10716; the mixer and the learning rule are
    PyMARL's QMIX (Rashid et al. 2018, https://arxiv.org/abs/1803.11485). The reading implemented
    here is documented in ``docs/algorithm.rst``; the loss is :mod:`sb3_gaxnet.gaxnet_qmix.targets`.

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
    :param learning_rate: Adam learning rate, or a schedule of the remaining progress (default: 2e-3 falling linearly
        to 0 over the run; paper: 8e-4 constant)
    :param buffer_size: replay capacity in episodes
    :param learning_starts: environment steps of uniformly random actions before the policy acts
    :param batch_size: episodes per gradient step (paper: 64)
    :param tau: target update coefficient: 1 for a hard copy, < 1 for Polyak averaging
    :param gamma: discount factor
    :param train_freq: collect this many steps or episodes between trainings, e.g. ``(1, "episode")``
    :param gradient_steps: gradient steps after each rollout (-1: as many as environment steps); None (default): two
        per episode collected, so 2 n after a rollout of one episode in each of n envs, whatever n (paper: 1)
    :param replay_buffer_class: the episode replay (:data:`~sb3_gaxnet.common.buffers.REPLAY_BUFFERS`, by class
        or name): ``PrioritizedEpisodeReplayBuffer`` (the default: episodes replayed by their mean absolute TD error,
        with importance-sampling weights) or uniform ``EpisodeReplayBuffer`` (None; the paper's)
    :param replay_buffer_kwargs: its arguments, e.g. ``{"alpha": 0.6, "beta": 0.4}`` (the prioritised one's defaults)
    :param target_update_interval: update the target networks every this many episodes (paper: 200)
    :param exploration_fraction: fraction of the run over which epsilon falls from initial to final (paper: 0.2)
    :param exploration_steps: environment steps over which epsilon falls instead, whatever the run's length
        (EPyMARL's ``epsilon_anneal_time``); None (default): ``exploration_fraction`` of the run
    :param exploration_initial_eps: initial epsilon of the per-agent epsilon-greedy exploration (paper: 0.3)
    :param exploration_final_eps: final epsilon
    :param max_grad_norm: gradient-norm clipping (> 0)
    :param mixer: ``"qmix"`` (monotonic mixing), ``"vdn"`` (sum) or ``None`` (independent learners)
    :param mixer_kwargs: ``embed_dim`` (32) and ``hypernet_dim`` (64) of the QMIX mixer
    :param td_lambda: lambda of TD(lambda) targets; 0 gives one-step targets (the paper's)
    :param double_q: pick the next action with the online network (double Q-learning)
    :param huber_delta: the TD loss: the squared error (None, the default and PyMARL's), or the Huber loss with this
        delta (quadratic within delta of the target, linear beyond; SB3's DQN uses 1)
    :param reward_transforms: changes of the *training* reward (:mod:`sb3_gaxnet.common.reward_transforms`): a
        mapping of names to coefficients (``{"potential_shaping": 1.0, "training_cost": 0.5}``,
        ``{"reward_scale": 1.0}``) or a list of transforms, each with the term its env declares unless given one;
        ``"declared"`` (default): shaping and a training cost at 1 where the env declares them (the UAV task), the
        reward scale at 0.2 on every env; None (the paper's): none. Logs, evaluations and results see the env's reward
    :param advantage_coef: alpha of advantage learning (Bellemare et al. 2016, "Increasing the Action Gap"): the
        targets are lowered by alpha (V'(s) - Q'(s, a)), the target mixer's value of the greedy joint action minus
        that of the action taken; 0 (default, the paper's) leaves the targets alone
    :param agent_td_coef: beta of an auxiliary per-agent TD loss (beyond the paper; default 1): each agent's utility
        Q_n is also fitted to its own part of the reward, r^n + gamma Q'_n(s', a'_n), with weight beta per agent
        (TD(lambda) and the reward transforms as for the team, with their terms' ``per_agent`` parts). Needs step
        infos with ``"agent_rewards"`` (N,) summing to the reward (the UAV task, ``PettingZooJointEnv``); 0: none (paper)
    :param stats_window_size: episodes averaged in the ``rollout/`` logs
    :param tensorboard_log: TensorBoard log folder (None: no TensorBoard)
    :param policy_kwargs: policy arguments (``hidden_dim``, ``attention_dim``, ``sr_mode``, ``share_parameters``
        (default True), ``last_action``, ``dueling`` (default True; paper: False), ``optimizer_kwargs``)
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
        learning_rate: float | Schedule = DEFAULT_LEARNING_RATE,
        buffer_size: int = 5000,
        learning_starts: int = 0,
        batch_size: int = 64,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = (1, "episode"),
        gradient_steps: int | None = None,
        replay_buffer_class: str | type[EpisodeReplayBuffer] | None = "PrioritizedEpisodeReplayBuffer",
        replay_buffer_kwargs: dict[str, Any] | None = None,
        target_update_interval: int = 100,
        exploration_fraction: float = 0.05,
        exploration_steps: int | None = None,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10.0,
        mixer: str | None = "qmix",
        mixer_kwargs: dict[str, Any] | None = None,
        td_lambda: float = 0.5,
        double_q: bool = True,
        huber_delta: float | None = None,
        reward_transforms: str | Mapping[str, float] | Sequence[RewardTransform] | None = "declared",
        advantage_coef: float = 0.0,
        agent_td_coef: float = 1.0,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        policy, env = split_policy_and_env(policy, env, self.policy_aliases, self.default_policy)
        if policy_kwargs and {"mixer", "mixer_kwargs"} & set(policy_kwargs):
            raise ValueError("pass mixer and mixer_kwargs to the algorithm, not in policy_kwargs")
        if env is None and _init_setup_model:
            raise ValueError(
                f"{type(self).__name__} needs an env to build its networks: pass one (an id such as 'UAVURLLC-v0', "
                "a Gymnasium env or a VecEnv), or load a saved model with load()"
            )
        check_arguments(**{name: value for name, value in locals().items() if name not in ("self", "__class__")})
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
            replay_buffer_class=replay_buffer_class_of(replay_buffer_class),  # type: ignore[arg-type]
            replay_buffer_kwargs=replay_buffer_kwargs,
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
        self.exploration_steps = exploration_steps
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.max_grad_norm = max_grad_norm
        self.mixer = mixer
        self.mixer_kwargs = mixer_kwargs or {}
        self.td_lambda = td_lambda
        self.double_q = double_q
        self.huber_delta = huber_delta
        self.reward_transforms = make_reward_transforms(reward_transforms)
        self.advantage_coef = advantage_coef
        self.agent_td_coef = agent_td_coef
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
    def _check_env(self, env: VecEnv) -> None:
        JointSpaces.from_spaces(env.observation_space, env.action_space, type(self).__name__)
        if isinstance(env, VecNormalize):
            raise ValueError(f"{type(self).__name__} does not support VecNormalize; normalise inside the env instead")

    @staticmethod
    def _infer_max_episode_steps(env: VecEnv) -> int:
        spec = declared_attribute(env, "spec")
        for value in (declared_attribute(env, "max_episode_steps"), getattr(spec, "max_episode_steps", None)):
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
        self._bind_env()
        if self.replay_buffer is None and self.max_episode_steps is not None:
            self.replay_buffer = self._make_replay_buffer()
        self._convert_train_freq()
        if self.gradient_steps is None:
            self.gradient_steps = default_gradient_steps(self.train_freq, self.n_envs, self.max_episode_steps)
        self._create_aliases()
        self.target_value_cache = EpisodeValueCache()  #: the target network's kept Q-values (``max_bytes``: its limit)
        fraction = self.exploration_fraction if self.exploration_steps is None else 1.0
        self.exploration_schedule = LinearSchedule(self.exploration_initial_eps, self.exploration_final_eps, fraction)

    def _bind_env(self) -> None:
        """What the model reads from its env: the episode length, the views of ``own``, the reward transforms' terms."""
        if self.env is not None:
            self.max_episode_steps = self._infer_max_episode_steps(self.env)
            self.own_views = tuple(declared_attribute(self.env, "own_views") or ())
        transforms = tuple(transform.bind(self.env) for transform in self.reward_transforms)
        #: the structure of the loss (:mod:`sb3_gaxnet.gaxnet_qmix.targets`), its transforms bound to the env's terms
        self.learning_rule = LearningRule(self.double_q, self.agent_td_coef, transforms, self.huber_delta)

    def _make_replay_buffer(self) -> EpisodeReplayBuffer:
        return self.replay_buffer_class(  # type: ignore[call-arg]
            self.buffer_size,
            self.observation_space,
            self.action_space,
            max_episode_steps=self.max_episode_steps,
            n_envs=self.n_envs,
            device=self.device,
            own_views=self.own_views,
            agent_rewards=self.agent_td_coef > 0.0,
            **self.replay_buffer_kwargs,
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
        self._bind_env()
        buffer = self.replay_buffer
        agent_rewards = self.agent_td_coef > 0.0
        if (
            buffer is None
            or buffer.mismatch(*self._spaces(), self.own_views, agent_rewards)
            or (buffer.max_episode_steps != self.max_episode_steps)
        ):
            self.replay_buffer = self._make_replay_buffer()
        elif buffer.n_envs != self.n_envs:
            buffer.set_n_envs(self.n_envs)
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

    # ------------------------------------------------------------------ saving
    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "q_net",
            "q_net_target",
            "mixer_net",
            "mixer_net_target",
            "learning_rule",
            "target_value_cache",
            "_rnn_state",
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
        """Load an episode replay buffer saved with :meth:`save_replay_buffer` (episodes in progress are dropped; a
        buffer saved with another number of envs takes this model's).

        The file is unpickled: load only files you trust.

        :raises ValueError: the buffer is of another class than ``replay_buffer_class`` (another learning rule), holds
            episodes of another env, or lacks the agent rewards ``agent_td_coef`` trains on
        """
        buffer = load_from_pkl(path, self.verbose)
        if not isinstance(buffer, EpisodeReplayBuffer):
            raise TypeError(f"expected an EpisodeReplayBuffer in {path}, got {type(buffer).__name__}")
        if type(buffer) is not self.replay_buffer_class:
            raise ValueError(
                f"the replay buffer in {path} is a {type(buffer).__name__}, this model replays with a "
                f"{self.replay_buffer_class.__name__} (replay_buffer_class): loading it would change the learning rule"
            )
        mismatch = buffer.mismatch(*self._spaces(), agent_rewards=self.agent_td_coef > 0.0)
        if mismatch is not None:
            raise ValueError(
                f"the replay buffer in {path} does not fit this model (agent_td_coef={self.agent_td_coef}): {mismatch}"
            )
        buffer.device = self.device
        buffer.set_n_envs(self.n_envs)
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
        check_saved_algorithm(path, cls.__name__)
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
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfGAXNetQMIX:
        """SB3's ``learn``; ``tb_log_name`` defaults to the class name (``QMIX_1``, ``GAXNetQMIX_1``, ...)."""
        tb_log_name = type(self).__name__ if tb_log_name is None else tb_log_name
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)


class QMIX(GAXNetQMIX):
    """QMIX (Rashid et al. 2018, https://arxiv.org/abs/1803.11485): :class:`GAXNetQMIX` with PyMARL's
    recurrent agent (``RNNPolicy``) as the default policy; the paper's baseline."""

    default_policy: ClassVar[str] = "RNNPolicy"


class VDN(QMIX):
    """VDN (Sunehag et al. 2018, https://arxiv.org/abs/1706.05296): :class:`QMIX` whose mixer is the sum of the
    agents' utilities (``mixer="vdn"`` by default)."""

    def __init__(self, *args, mixer: str | None = "vdn", **kwargs) -> None:
        super().__init__(*args, mixer=mixer, **kwargs)
