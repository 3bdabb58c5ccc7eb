"""The per-agent ``VecEnv`` of a joint ``VecEnv``, for SB3's PPO on any env with the joint observation contract.

:class:`AgentVecEnv` is what PS-PPO and MAPPO train on for the tasks of :func:`sb3_gaxnet.tasks.joint_env_task`
(MPE, LBF); :func:`own_observations` is how :class:`sb3_gaxnet.ps_ppo.SharedPolicyActor` reads a joint
observation for a model trained there.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

__all__ = ["AgentVecEnv", "own_observations"]


def own_observations(observation: dict[str, np.ndarray]) -> np.ndarray:
    """The per-agent observations of a joint observation as :class:`AgentVecEnv` gives them: its ``own``
    ``(..., N, D)``, as float32 (batched or not)."""
    if not isinstance(observation, dict) or "own" not in observation:
        got = sorted(observation) if isinstance(observation, dict) else type(observation).__name__
        raise ValueError(f"expected a joint observation with the key 'own', got {got}")
    return np.asarray(observation["own"], dtype=np.float32)


class AgentVecEnv(VecEnvWrapper):
    """The per-agent ``VecEnv`` of a joint ``VecEnv``: PS-PPO and MAPPO on any env with the joint observation
    contract (a PettingZoo env in :class:`~sb3_gaxnet.PettingZooJointEnv`, such as MPE and LBF).

    What :func:`~sb3_gaxnet.ps_ppo.make_ps_ppo_env` builds for the UAV task with SuperSuit, built here from the
    joint env itself, so that the agents see what the value learners' agents see (the time feature included):
    entry ``j * N + n`` is agent n of copy j, observing its ``own`` features (:func:`own_observations`), followed
    by the joint ``state`` with ``with_state`` (then :attr:`actor_dim` is the size of ``own[n]``, for
    :class:`~sb3_gaxnet.ps_ppo.StateCriticPolicy`). Every entry gets the team reward and the copy's ``done``; a
    copy's ``TimeLimit.truncated`` and its ``terminal_observation`` (split per agent) reach its N entries, so PPO
    bootstraps at a time limit as on the UAV task. Other observation keys (``others``, ``observable``, an
    ``action_mask``) are not given to PPO: an agent's ``own`` is the whole observation of its PettingZoo env, and
    PPO takes no action mask.

    :param venv: a joint ``VecEnv``: ``Dict`` observations with ``own`` ``(N, D)`` and ``state`` ``(S,)``,
        ``MultiDiscrete`` actions of one size
    :param with_state: append the joint state to every agent's observation (MAPPO's critic input)
    """

    def __init__(self, venv: VecEnv, with_state: bool = False) -> None:
        space, actions = venv.observation_space, venv.action_space
        if not (isinstance(space, gym.spaces.Dict) and {"own", "state"} <= set(space.spaces)):
            raise ValueError(f"AgentVecEnv needs a joint observation (a Dict with 'own' and 'state'), got {space}")
        if not (isinstance(actions, gym.spaces.MultiDiscrete) and len(set(actions.nvec.tolist())) == 1):
            raise ValueError(f"AgentVecEnv needs MultiDiscrete actions of one size per agent, got {actions}")
        own, state = space["own"], space["state"]
        self.n_agents, self.with_state = int(own.shape[0]), bool(with_state)
        low, high = own.low[0], own.high[0]
        if self.with_state:
            low, high = np.concatenate([low, state.low]), np.concatenate([high, state.high])
        #: the size of an agent's own observation (None without the state): the actor input of a state critic policy
        self.actor_dim = int(own.shape[1]) if self.with_state else None
        self.venv = venv  # VecEnvWrapper.__init__, with one entry per agent
        VecEnv.__init__(
            self,
            venv.num_envs * self.n_agents,
            gym.spaces.Box(low, high, dtype=np.float32),
            gym.spaces.Discrete(actions.nvec[0]),
        )
        self.class_attributes = dict(inspect.getmembers(self.__class__))

    def _per_agent(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """``(C * N, D)`` (or ``(C * N, D + S)``) from a joint observation of ``C`` copies."""
        own = own_observations(observation)
        if self.with_state:
            state = np.asarray(observation["state"], dtype=np.float32)[..., None, :]
            own = np.concatenate([own, np.broadcast_to(state, (*own.shape[:-1], state.shape[-1]))], axis=-1)
        return own.reshape(-1, own.shape[-1])

    def _spread(self, infos: list[dict]) -> list[dict]:
        """Each copy's info for each of its agents, the terminal observation split per agent."""
        spread = []
        for info in infos:
            terminal = info.get("terminal_observation")
            agents = self._per_agent({key: np.asarray(value)[None] for key, value in terminal.items()}) if terminal else None
            for n in range(self.n_agents):
                spread.append({**info, "terminal_observation": agents[n]} if terminal else dict(info))
        return spread

    def reset(self) -> VecEnvObs:
        observation = self.venv.reset()
        self.reset_infos = self._spread(self.venv.reset_infos)
        return self._per_agent(observation)

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(np.asarray(actions).reshape(self.venv.num_envs, self.n_agents))

    def step_wait(self) -> VecEnvStepReturn:
        observation, rewards, dones, infos = self.venv.step_wait()
        return (
            self._per_agent(observation),
            np.repeat(rewards, self.n_agents),
            np.repeat(dones, self.n_agents),
            self._spread(infos),
        )

    def _copies(self, indices: VecEnvIndices) -> list[int]:
        return sorted({i // self.n_agents for i in self._get_indices(indices)})

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        values = dict(zip(self._copies(None), self.venv.get_attr(attr_name)))
        return [values[i // self.n_agents] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self.venv.set_attr(attr_name, value, self._copies(indices))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self.venv.env_method(method_name, *method_args, indices=self._copies(indices), **method_kwargs)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        wrapped = dict(zip(self._copies(None), self.venv.env_is_wrapped(wrapper_class)))
        return [wrapped[i // self.n_agents] for i in self._get_indices(indices)]
