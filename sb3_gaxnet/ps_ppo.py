"""Parameter-sharing PPO (PS-PPO): the baseline of SuperSuit + SB3's PPO on ``uav_urllc_v0``.

The recipe of PettingZoo's SB3 tutorials (Gupta et al., 2017, "Cooperative Multi-Agent Control Using
Deep Reinforcement Learning", https://doi.org/10.1007/978-3-319-71682-4_5): every agent of the PettingZoo
parallel env becomes one environment of an SB3 ``VecEnv``, so a single PPO policy is trained on the
per-agent observations of all agents at once (parameter sharing, decentralised execution).

* :func:`make_ps_ppo_env` builds the ``VecEnv``: SuperSuit's ``pettingzoo_env_to_vec_env_v1`` turns the
  N agents of one parallel env into N environments, ``concat_vec_envs_v1`` stacks ``n_envs`` copies,
  :class:`SeededVecEnv` repairs seeding (and time-limit truncation), and ``VecMonitor`` records episodes.
  The ``VecEnv`` has ``n_envs * N`` entries, ordered copy by copy (entry ``j * N + n`` is agent n of copy
  j). Every agent receives the team reward, so the monitor's episode return is the team return, and
  SB3's ``num_timesteps`` counts agent-steps: N per slot of each copy.
* :class:`SharedPolicyActor` runs the trained policy on the joint ``Dict`` observation of
  ``gym.make("UAVURLLC-v0")`` or :class:`uav_urllc.UAVURLLCVecEnv`, so that the package's evaluation
  code treats PS-PPO like any other learner.

.. code-block:: python

    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    import uav_urllc
    from sb3_gaxnet.ps_ppo import SharedPolicyActor, make_ps_ppo_env

    model = PPO("MlpPolicy", make_ps_ppo_env(n_envs=8, seed=0), n_steps=80, batch_size=256, seed=0)
    model.learn(400_000)  # agent-steps: 4 UAVs x 100 000 slots
    mean, std = evaluate_policy(SharedPolicyActor(model), uav_urllc.make_uav_vec_env(8, seed=1000), n_eval_episodes=40)

**MAPPO-style variant** (beyond the paper; Yu et al. 2022, "The Surprising Effectiveness of PPO in
Cooperative Multi-Agent Games", https://arxiv.org/abs/2103.01955): ``make_ps_ppo_env(with_state=True)``
appends the global ``state()`` of the parallel env to every agent's observation
(:class:`StateAugmentedParallelEnv`), and :class:`StateCriticPolicy` (trained by :class:`MAPPO`, SB3's
PPO with that policy alias) gives the shared actor only the agent's own observation, the first
``actor_dim`` values, while the critic reads the agent's observation with the state. Execution is
decentralised: :class:`SharedPolicyActor` gives the actor zeros where the state goes.

.. code-block:: python

    from sb3_gaxnet.ps_ppo import MAPPO, make_ps_ppo_env

    model = MAPPO("StateCriticPolicy", make_ps_ppo_env(n_envs=8, seed=0, with_state=True), n_steps=80, seed=0)

SuperSuit is an optional dependency (``pip install -c constraints.txt -e ".[baselines]"`` from the checkout), imported only by
:func:`make_ps_ppo_env`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch as th
from pettingzoo.utils.wrappers import BaseParallelWrapper
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor, VecNormalize
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from uav_urllc import uav_urllc_v0
from uav_urllc.spaces import flatten_agent_observation

__all__ = [
    "MAPPO",
    "SeededVecEnv",
    "SharedPolicyActor",
    "StateAugmentedParallelEnv",
    "StateCriticPolicy",
    "flat_observations",
    "make_ps_ppo_env",
]

JOINT_KEYS = ("own", "others", "observable")


class SeededVecEnv(VecEnvWrapper):
    """Makes SuperSuit's SB3 ``VecEnv`` (``concat_vec_envs_v1(..., base_class="stable_baselines3")``) seedable.

    What is broken (supersuit 3.11.0, stable-baselines3 2.9.2, gymnasium 1.x): SuperSuit's
    ``SB3VecEnvWrapper`` does not define ``seed()``, so it inherits ``VecEnvWrapper.seed``, which calls
    ``seed()`` on the wrapped ``ConcatVecEnv``, a Gymnasium ``VectorEnv`` that has no such method since
    Gymnasium 1.0: ``AttributeError: 'ConcatVecEnv' object has no attribute 'seed'``. Its
    ``reset(seed=...)`` calls the same ``self.seed`` and fails likewise, and SB3 calls neither with a
    seed anyway: ``PPO(..., seed=s)`` calls ``env.seed(s)`` (and fails there), then a plain ``reset()``.

    The fix follows SB3's convention: :meth:`seed` only stores the seeds, and the next :meth:`reset`
    passes them to ``ConcatVecEnv.reset(seed=s)``, which resets copy j of the parallel env with
    ``seed=s + j``. Copy j thus replays ``uav_urllc_v0.parallel_env().reset(seed=s + j)`` and environment j
    of ``UAVURLLCVecEnv`` seeded with ``s``; later episodes continue each copy's random stream.

    Second repair: ``SB3VecEnvWrapper.step_wait`` merges terminations and truncations into ``dones``
    without the ``TimeLimit.truncated`` info SB3 reads, so PPO would treat the 20-slot time limit as a
    terminal state. :meth:`step_wait` takes both from ``ConcatVecEnv`` and sets
    ``infos[i]["TimeLimit.truncated"]``, so PPO bootstraps at the time limit (``docs/task.rst``, section Episodes),
    as the package's learners do on the joint env. It also answers ``get_attr("render_mode")``, which
    SuperSuit's wrapper cannot (so ``VecMonitor`` no longer warns).

    :param venv: the ``VecEnv`` returned by SuperSuit's ``concat_vec_envs_v1(..., base_class="stable_baselines3")``
    """

    def __init__(self, venv: VecEnv) -> None:
        inner = getattr(venv, "venv", None)
        if not (isinstance(inner, gym.vector.VectorEnv) and hasattr(inner, "vec_envs")):
            raise TypeError(
                "SeededVecEnv wraps the VecEnv of SuperSuit's concat_vec_envs_v1(..., base_class='stable_baselines3') "
                f"(whose .venv is a ConcatVecEnv), got {type(venv).__name__} wrapping {type(inner).__name__}"
            )
        self.n_copies = len(inner.vec_envs)
        super().__init__(venv)
        self.n_agents = self.num_envs // self.n_copies

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Store the seeds of the next :meth:`reset`: copy j of the parallel env gets ``seed + j``.

        :param seed: the base seed (a non-negative integer); ``None`` draws one, as SB3 does
        :return: the seed of every entry (the seed of the copy it belongs to)
        """
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._seeds = [seed + k // self.n_agents for k in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        if seed is None:
            obs = self.venv.reset()
        else:
            obs, self.venv.reset_infos = self.venv.venv.reset(seed=seed)  # SB3VecEnvWrapper.reset(seed=...) is broken
        self.reset_infos = self.venv.reset_infos
        self._reset_seeds()
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminations, truncations, infos = self.venv.venv.step_wait()
        terminations, truncations = np.asarray(terminations, dtype=bool), np.asarray(truncations, dtype=bool)
        dones = terminations | truncations
        for i in np.flatnonzero(dones):
            infos[i]["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return obs, rewards, dones, infos

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.venv.render_mode] * len(list(self._get_indices(indices)))
        return self.venv.get_attr(attr_name, indices)


class StateAugmentedParallelEnv(BaseParallelWrapper):
    """A PettingZoo parallel env whose agents observe their own observation followed by the global
    ``state()`` (the input of a MAPPO critic; the actor of :class:`StateCriticPolicy` reads only the
    first ``actor_dim`` values).

    :param env: a parallel env with ``Box`` observations and a ``Box`` ``state_space``
    """

    def __init__(self, env) -> None:
        super().__init__(env)
        own = env.observation_space(env.possible_agents[0])
        state = env.state_space
        self.actor_dim = int(own.shape[0])
        self._space = gym.spaces.Box(
            np.concatenate([own.low, state.low]).astype(np.float32),
            np.concatenate([own.high, state.high]).astype(np.float32),
            dtype=np.float32,
        )

    def observation_space(self, agent) -> gym.spaces.Box:
        return self._space

    def _with_state(self, observations: dict) -> dict:
        state = np.asarray(self.env.state(), dtype=np.float32)
        return {agent: np.concatenate([obs, state]) for agent, obs in observations.items()}

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._with_state(observations), infos

    def step(self, actions):
        observations, *rest = self.env.step(actions)
        return (self._with_state(observations), *rest)


def make_ps_ppo_env(
    n_envs: int = 1,
    seed: int | None = None,
    *,
    with_state: bool = False,
    normalize: bool = False,
    monitor_file: str | None = None,
    **config_kwargs,
) -> VecEnv:
    """The SB3 ``VecEnv`` of PS-PPO: ``n_envs`` copies of ``uav_urllc_v0``, one entry per agent.

    The result has ``n_envs * N`` entries (N = ``n_uavs``, 4 by default), entry ``j * N + n`` being agent
    n of copy j, each with the flat ``Box(D)`` observation (D = 23 for N = 4), ``Discrete(8)`` actions and
    the team reward. It is wrapped in :class:`SeededVecEnv` and ``VecMonitor``.

    :param n_envs: number of copies of the parallel env (stepped in this process)
    :param seed: if given, copy j is reset with ``seed + j`` at the first ``reset()``
    :param with_state: append the global state to each observation (:class:`StateAugmentedParallelEnv`,
        for :class:`StateCriticPolicy`); the env's ``actor_dim`` attribute is then D
    :param normalize: normalise the observations with running statistics (SB3's ``VecNormalize``,
        observations only; :class:`SharedPolicyActor` applies the same statistics)
    :param monitor_file: where ``VecMonitor`` writes the episodes (None: nowhere)
    :param config_kwargs: keywords of ``uav_urllc_v0.parallel_env``: ``max_cycles`` (the episode
        length), ``config`` or fields of :class:`uav_urllc.UAVURLLCConfig` (``n_uavs``, ``init``, ...)
    :return: the ``VecEnv``, ready for ``PPO("MlpPolicy", env)`` (or ``MAPPO("StateCriticPolicy", env)``)
    """
    try:
        import supersuit as ss
    except ImportError as error:
        raise ImportError(
            "make_ps_ppo_env needs SuperSuit, which is not installed: "
            "pip install -c constraints.txt -e '.[baselines]' (from the checkout)"
        ) from error
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    parallel = uav_urllc_v0.parallel_env(**config_kwargs)
    if with_state:
        parallel = StateAugmentedParallelEnv(parallel)
    agents_env = ss.pettingzoo_env_to_vec_env_v1(parallel)
    venv = SeededVecEnv(ss.concat_vec_envs_v1(agents_env, int(n_envs), num_cpus=0, base_class="stable_baselines3"))
    venv.actor_dim = parallel.actor_dim if with_state else None
    if seed is not None:
        venv.seed(seed)
    venv = VecMonitor(venv, filename=monitor_file)
    return VecNormalize(venv, norm_obs=True, norm_reward=False) if normalize else venv


class _StateCriticExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` whose policy network reads only the first ``actor_dim`` features."""

    def __init__(self, feature_dim: int, net_arch, activation_fn, actor_dim: int, device: th.device | str = "auto") -> None:
        super().__init__(feature_dim, net_arch, activation_fn, device)
        self.actor_dim = actor_dim
        self.policy_net = MlpExtractor(actor_dim, net_arch, activation_fn, device).policy_net

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features[..., : self.actor_dim])


class StateCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` (MLP) on ``[agent's observation (actor_dim), global state]``: the actor
    reads the agent's observation alone, the critic all of it (a MAPPO-style centralised critic).

    :param actor_dim: how many leading values are the agent's own observation (default: the training
        env's ``actor_dim``, see :class:`MAPPO`)
    :param kwargs: ``ActorCriticPolicy``'s (``net_arch``, ``activation_fn``, ...); the observation must
        be a flat ``Box`` and the features extractor the default ``FlattenExtractor``
    """

    def __init__(self, observation_space, action_space, lr_schedule, actor_dim: int, **kwargs) -> None:
        if not 0 < actor_dim < int(np.prod(observation_space.shape)):
            raise ValueError(f"actor_dim must be in [1, {int(np.prod(observation_space.shape))}), got {actor_dim}")
        self.actor_dim = int(actor_dim)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _StateCriticExtractor(
            self.features_dim, self.net_arch, self.activation_fn, self.actor_dim, device=self.device
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "actor_dim": self.actor_dim}


class MAPPO(PPO):
    """SB3's PPO with the alias ``"StateCriticPolicy"`` (:class:`StateCriticPolicy`), whose ``actor_dim``
    defaults to the env's (``make_ps_ppo_env(with_state=True)`` sets it). Nothing else differs from PPO."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**PPO.policy_aliases, "StateCriticPolicy": StateCriticPolicy}

    def _setup_model(self) -> None:
        if issubclass(self.policy_class, StateCriticPolicy) and "actor_dim" not in self.policy_kwargs:
            actor_dim = getattr(self.env, "actor_dim", None)
            if actor_dim is None:
                raise ValueError(
                    "StateCriticPolicy needs actor_dim, the size of each agent's own observation: pass "
                    "policy_kwargs=dict(actor_dim=D) or an env of make_ps_ppo_env(with_state=True)"
                )
            self.policy_kwargs = {**self.policy_kwargs, "actor_dim": int(actor_dim)}
        super()._setup_model()


def flat_observations(observation: dict[str, np.ndarray]) -> np.ndarray:
    """The per-agent flat observations of a joint observation, as the PettingZoo env gives them.

    ``flat[..., n, :] = concat(own[n], flatten(concat(others[n], observable[n][..., None], axis=-1)))``.

    :param observation: a joint observation with ``own`` ``(..., N, 10)``, ``others`` ``(..., N, N - 1, 3)``
        and ``observable`` ``(..., N, N - 1)`` (``state`` is ignored); batched or not
    :return: float32 array ``(..., N, D)``
    """
    if not isinstance(observation, dict) or any(key not in observation for key in JOINT_KEYS):
        got = sorted(observation) if isinstance(observation, dict) else type(observation).__name__
        raise ValueError(f"expected a joint observation with keys {list(JOINT_KEYS)}, got {got}")
    return flatten_agent_observation(*(np.asarray(observation[key], dtype=np.float32) for key in JOINT_KEYS))


class SharedPolicyActor:
    """Runs one shared per-agent policy (e.g. PS-PPO's) on a joint observation (``UAVURLLC-v0``'s by default).

    It has SB3's ``predict`` signature, so ``evaluate_policy(SharedPolicyActor(model), UAVURLLCVecEnv(8))``
    and the package's evaluation code work unchanged. Every agent acts on its own observation as the
    per-agent env gave it during training (``per_agent``: :func:`flat_observations` for the UAV task's
    PettingZoo env, :func:`~sb3_gaxnet.common.agent_vec_env.own_observations` for
    :class:`~sb3_gaxnet.common.agent_vec_env.AgentVecEnv`), normalised with the model's
    ``VecNormalize`` statistics if it was trained with ``normalize=True``. A :class:`StateCriticPolicy`
    gets zeros where the state goes: its actor does not read them, so acting is decentralised.

    :param model: a trained SB3 model or policy over the flat per-agent ``Box(D)`` observation
    :param per_agent: the per-agent observations ``(..., N, D)`` of a joint observation
    """

    def __init__(
        self,
        model: BaseAlgorithm | BasePolicy,
        per_agent: Callable[[dict[str, np.ndarray]], np.ndarray] = flat_observations,
    ) -> None:
        space = model.observation_space
        if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
            raise ValueError(f"model must take a flat per-agent Box(D) observation, got observation space {space}")
        self.model, self.per_agent = model, per_agent
        policy = model.policy if isinstance(model, BaseAlgorithm) else model
        self.normalizer = model.get_vec_normalize_env() if isinstance(model, BaseAlgorithm) else None
        self.input_dim = int(space.shape[0])
        self.obs_dim = policy.actor_dim if isinstance(policy, StateCriticPolicy) else self.input_dim

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """The joint action: every agent's action from the shared policy.

        :param observation: joint observation, batched ``(B, N, ...)`` or not ``(N, ...)``
        :param state: unused (the policy has no memory)
        :param episode_start: unused
        :param deterministic: take the policy's most likely actions
        :return: int64 actions ``(B, N)`` or ``(N,)``, and ``None`` for the state
        """
        flat = self.per_agent(observation)
        if flat.ndim not in (2, 3):
            raise ValueError(
                f"expected a joint observation (N, ...) or (B, N, ...), got own of shape {np.shape(observation['own'])}"
            )
        if flat.shape[-1] != self.obs_dim:
            raise ValueError(
                f"the model takes per-agent observations of size {self.obs_dim}, but this joint observation gives "
                f"{flat.shape[-1]} (own {np.shape(observation['own'])}); was it trained with another number of agents?"
            )
        inputs = flat.reshape(-1, self.obs_dim)
        if self.input_dim > self.obs_dim:  # the state columns of a StateCriticPolicy, which its actor ignores
            inputs = np.concatenate([inputs, np.zeros((len(inputs), self.input_dim - self.obs_dim), np.float32)], axis=1)
        if self.normalizer is not None:
            inputs = self.normalizer.normalize_obs(inputs)
        actions, _ = self.model.predict(inputs, deterministic=deterministic)
        return np.asarray(actions, dtype=np.int64).reshape(flat.shape[:-1]), None
