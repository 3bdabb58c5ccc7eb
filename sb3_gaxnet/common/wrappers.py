"""Bring a PettingZoo parallel env into the joint observation contract of the package's learners."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from uav_urllc.spaces import other_agents


class PettingZooJointEnv(gym.Env):
    """A cooperative PettingZoo ``ParallelEnv`` as one Gymnasium env with the joint contract.

    * ``own[n]``: agent n's observation, flattened (for a ``Dict`` observation with
      ``"observation"`` and ``"action_mask"`` entries, PettingZoo's convention, the former);
    * ``others[n, j]``: the flattened observation of n's j-th other agent, ``observable`` = 1;
    * ``state``: ``env.state()`` when the env has a ``state_space``, else all observations concatenated;
    * ``action_mask``: present when the agents' observations carry one;
    * reward: the mean of the agents' rewards (the team reward when every agent gets it);
    * the episode ends when every agent is done; agents that leave early are not supported.

    The episode length the learners need is ``max_episode_steps`` if given, else the env's
    ``max_cycles`` attribute. Infos are those of the first agent.

    :param env: a parallel env whose agents share one ``Discrete`` action space and one
        observation size
    :param max_episode_steps: the longest episode (default: ``env.max_cycles`` or the config's episode length)
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, env: ParallelEnv, max_episode_steps: int | None = None) -> None:
        self.env = env
        self.agents = list(env.possible_agents)
        n = len(self.agents)
        if n < 1:
            raise ValueError("the PettingZoo env has no agents")
        action_spaces = [env.action_space(agent) for agent in self.agents]
        if not all(isinstance(space, spaces.Discrete) for space in action_spaces) or len({s.n for s in action_spaces}) != 1:
            raise ValueError(f"every agent needs the same Discrete action space, got {action_spaces}")
        self.n_actions = int(action_spaces[0].n)
        obs_spaces = [env.observation_space(agent) for agent in self.agents]
        self._masked = all(isinstance(space, spaces.Dict) and "action_mask" in space.spaces for space in obs_spaces)
        inner = [space["observation"] if self._masked else space for space in obs_spaces]
        dims = {spaces.flatdim(space) for space in inner}
        if len(dims) != 1:
            raise ValueError(f"every agent needs an observation of the same size, got sizes {sorted(dims)}")
        self._inner = inner
        self._others = other_agents(n)
        flat = [spaces.flatten_space(space) for space in inner]
        low, high = np.stack([s.low for s in flat]), np.stack([s.high for s in flat])  # (N, D)
        self._has_state = getattr(env, "state_space", None) is not None
        state = spaces.flatten_space(env.state_space) if self._has_state else spaces.Box(low.ravel(), high.ravel())
        observation = {
            "own": spaces.Box(low, high, dtype=np.float32),
            "others": spaces.Box(low[self._others], high[self._others], dtype=np.float32),
            "observable": spaces.Box(0.0, 1.0, shape=(n, n - 1), dtype=np.float32),
            "state": spaces.Box(state.low, state.high, dtype=np.float32),
        }
        if self._masked:
            observation["action_mask"] = spaces.Box(0.0, 1.0, shape=(n, self.n_actions), dtype=np.float32)
        self.observation_space = spaces.Dict(observation)
        self.action_space = spaces.MultiDiscrete([self.n_actions] * n)
        self.max_episode_steps = max_episode_steps or self._find_max_cycles(env)
        self.render_mode = getattr(env, "render_mode", None)

    @staticmethod
    def _find_max_cycles(env: ParallelEnv) -> int | None:
        for owner in (env, getattr(env, "unwrapped", env)):
            for name in ("max_cycles", "max_episode_steps"):
                if isinstance(getattr(owner, name, None), int):
                    return getattr(owner, name)
        config = getattr(env, "config", None)
        return getattr(config, "episode_length", None)

    def _joint(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        raw = [observations[agent] for agent in self.agents]
        inner = [obs["observation"] if self._masked else obs for obs in raw]
        own = np.stack([spaces.flatten(space, obs) for space, obs in zip(self._inner, inner)]).astype(np.float32)
        state = np.asarray(self.env.state(), dtype=np.float32).reshape(-1) if self._has_state else own.reshape(-1)
        joint = {
            "own": own,
            "others": own[self._others],
            "observable": np.ones(self._others.shape, dtype=np.float32),
            "state": state,
        }
        if self._masked:
            joint["action_mask"] = np.stack([obs["action_mask"] for obs in raw]).astype(np.float32)
        return joint

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._joint(observations), dict(infos.get(self.agents[0], {}))

    def step(self, action):
        action = np.asarray(action)
        if action.shape != (len(self.agents),):
            raise ValueError(f"action must have shape ({len(self.agents)},), one per agent, got {action.shape}")
        observations, rewards, terminations, truncations, infos = self.env.step(
            {agent: int(a) for agent, a in zip(self.agents, action)}
        )
        done = [terminations[agent] or truncations[agent] for agent in self.agents]
        if any(done) and not all(done):
            raise NotImplementedError("agents that leave before the episode ends are not supported by PettingZooJointEnv")
        reward = float(np.mean([rewards[agent] for agent in self.agents]))
        terminated = all(terminations[agent] for agent in self.agents)
        truncated = all(done) and not terminated
        return self._joint(observations), reward, terminated, truncated, dict(infos.get(self.agents[0], {}))

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()
