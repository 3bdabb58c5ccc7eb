"""Bring a cooperative PettingZoo parallel env into the joint observation contract of the package's learners.

:class:`PettingZooJointEnv` turns a PettingZoo ``ParallelEnv`` into one Gymnasium env with the
``Dict`` joint observation ``own (N, D_own)``, ``others (N, N-1, P)``, ``observable (N, N-1)``,
``state (D_state,)`` and optionally ``action_mask (N, A)``, a ``MultiDiscrete([A] * N)`` action
and a scalar reward (``docs/algorithm.rst``, section Other cooperative tasks).

The learners feed agent n's Q-network with ``own[n]``, ``others[n]`` and ``observable[n]`` only
and the ``state`` only to the mixer (centralised training, decentralised execution). What the
wrapper puts in ``others`` therefore decides what an agent conditions on when it acts:

* by default (decentralised) agent n's inputs come from agent n's own observation alone:
  ``others`` has width P = 0 and ``observable`` is all zeros (no neighbour is observed);
* ``pair_features=f`` (decentralised) lets ``f`` extract per-neighbour features from agent n's
  own observation (e.g. the relative positions of the other agents that MPE puts in it);
* ``share_observations=True`` (centralised execution) gives agent n every other agent's full
  observation, as this wrapper did before it had these arguments.

The team reward is the ``"sum"`` (default), the ``"mean"`` or the shared ``"team"`` reward of the
agents, and the info holds every agent's info.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from sb3_gaxnet.common.spaces import other_agents

PairFeatures = Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]]
"""``pair_features(own, n) -> (others, observable)``: see :class:`PettingZooJointEnv`."""

REWARDS = ("sum", "mean", "team")


class PettingZooJointEnv(gym.Env):
    """A cooperative PettingZoo ``ParallelEnv`` as one Gymnasium env with the joint contract.

    Agents are ``env.possible_agents`` in order, agent n the n-th; agent n's j-th other agent is
    ``m = j + (j >= n)`` (the others in increasing order, :func:`sb3_gaxnet.common.spaces.other_agents`).

    **Observation**, a ``Dict`` of float32 boxes:

    * ``own[n]``: agent n's observation, flattened with :func:`gymnasium.spaces.flatten` (for a
      ``Dict`` observation with ``"observation"`` and ``"action_mask"`` entries, PettingZoo's
      convention, the former), D_own wide;
    * ``others[n, j]`` and ``observable[n, j]``: what agent n sees of its j-th other agent, one of
      three choices:

      - default: nothing. ``others`` is ``(N, N-1, 0)`` (P = 0) and ``observable`` is all zeros,
        so each agent acts on its own observation only (decentralised execution);
      - ``pair_features``: ``others[n], observable[n] = pair_features(own[n], n)``, computed from
        agent n's own observation alone, so execution stays decentralised;
      - ``share_observations=True``: ``others[n, j]`` is the j-th other agent's full flattened
        observation and ``observable`` is 1 everywhere (P = D_own). Each agent then acts on every
        agent's observation: this is **centralised execution**, and a policy trained so needs all
        observations at run time (the layout of this wrapper before these arguments existed);

    * ``state``: ``env.state()`` when the env has a ``state_space``, else all agents' observations
      concatenated; only the mixer reads it, during training;
    * ``action_mask (N, A)``: present when the agents' observations carry one.

    **pair_features** is ``pair_features(own: np.ndarray, n: int) -> (others, observable)``:

    * ``own``: agent n's flattened observation, a float32 copy of ``own[n]``, shape ``(D_own,)``;
      ``n``: the agent's index in ``env.possible_agents``;
    * ``others``: array-like ``(N-1, P)``, row j the features of agent n's j-th other agent, with the
      same P for every agent and step; ``observable``: array-like ``(N-1,)`` in [0, 1], 1 where
      agent n sees that agent (the attention policies ignore the rows flagged 0; ``RNNPolicy``
      reads every row and its flag).

    P (the attribute ``pair_dim``) is read at construction by calling ``pair_features`` once per agent on the observation
    space's point nearest 0 (``clip(0, low, high)``); every later return is checked against it.
    The bounds of ``others`` are then unbounded (-inf, inf).

    **Reward** (``reward``): ``"sum"`` of the agents' rewards (the default: MPE returns are
    reported summed over agents, EPyMARL's default ``reward_scalarisation``), their ``"mean"``, or
    ``"team"``: every agent must get the same reward, which is taken as it is (a ``ValueError``
    naming the rewards if they differ). For an env whose agents all get one team reward,
    ``"sum"`` is N times it and ``"mean"`` and ``"team"`` are it.

    **Info**: ``{"agents": {agent: that agent's info, ...}, **first agent's info}`` at reset and
    at every step. The first agent's keys stay at top level so that code reading ``info[key]``
    (as this wrapper's infos were the first agent's alone) keeps working; a key ``"agents"`` of
    the first agent's own info is only in ``info["agents"][first_agent]``. A step's info also holds
    ``"agent_rewards"``, ``(N,)``: each agent's part of the scalar reward (they sum to it; see Reward),
    which ``GAXNetQMIX(agent_td_coef=...)`` learns from.

    **Replay**: the attribute ``own_views`` names the observation keys that are copies of ``own``
    (``others`` with ``share_observations=True``, ``state`` for an env without ``state_space``);
    the learners' episode replay stores ``own`` once and rebuilds them when it samples, so no
    observation is stored N times.

    **Episodes** end when every agent is done (terminated if all terminated, else truncated);
    agents that leave early are not supported. The episode length the learners need is
    ``max_episode_steps`` if given, else the env's ``max_cycles`` (or ``max_episode_steps``)
    attribute or its config's ``episode_length``.

    **Attention policies** (``GAXNetPolicy``, ``AttentionPolicy``) attend over the neighbours that
    ``observable`` marks. Without ``pair_features`` (P = 0, nothing observable) they run, but no
    neighbour is ever attended to and GAXNet exchanges nothing: both reduce to a recurrent agent on
    its own observation. Pass ``pair_features`` (or ``share_observations=True``) to use them.

    :param env: a parallel env whose agents share one ``Discrete`` action space and one
        observation size
    :param max_episode_steps: the longest episode (default: ``env.max_cycles`` or the config's episode length)
    :param pair_features: ``pair_features(own, n) -> (others (N-1, P), observable (N-1,))``, see above
        (default ``None``: P = 0, nothing observable)
    :param share_observations: give each agent the other agents' full observations (centralised
        execution); not together with ``pair_features``
    :param reward: ``"sum"``, ``"mean"`` or ``"team"``, how the agents' rewards become the scalar reward
    :param time_feature: append the remaining time (T - t) / T (t steps played of T = ``max_episode_steps``) to
        every agent's ``own`` features and to the ``state``, and end the episode at T with a termination instead
        of a truncation: the time limit becomes part of the task, which the agents then see (Pardo et al. 2018,
        "Time Limits in Reinforcement Learning"; the UAV task's ``time_feature``). ``pair_features`` still sees
        the agent's observation without it
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        env: ParallelEnv,
        max_episode_steps: int | None = None,
        *,
        pair_features: PairFeatures | None = None,
        share_observations: bool = False,
        reward: str = "sum",
        time_feature: bool = False,
    ) -> None:
        if pair_features is not None and share_observations:
            raise ValueError(
                "pair_features and share_observations=True exclude each other: pair_features builds others from "
                "each agent's own observation (decentralised), share_observations gives it the others' observations"
            )
        if pair_features is not None and not callable(pair_features):
            raise TypeError(f"pair_features must be a callable (own, n) -> (others, observable), got {pair_features!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
        self.env = env
        self.pair_features, self.share_observations, self.reward = pair_features, bool(share_observations), reward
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
        self.max_episode_steps = max_episode_steps or self._find_max_cycles(env)
        self.time_feature, self._t = bool(time_feature), 0
        if self.time_feature and not self.max_episode_steps:
            raise ValueError("time_feature=True needs the episode length: pass max_episode_steps")
        probe = np.clip(0.0, low, high).astype(np.float32)  # (before the time feature, which pair_features never sees)
        low, high = self._with_time(low, 0.0), self._with_time(high, 1.0)
        self._has_state = getattr(env, "state_space", None) is not None
        if self._has_state:
            state = spaces.flatten_space(env.state_space)
            state = spaces.Box(self._with_time(state.low, 0.0), self._with_time(state.high, 1.0))
        else:
            state = spaces.Box(low.ravel(), high.ravel())
        if share_observations:
            others = spaces.Box(low[self._others], high[self._others], dtype=np.float32)
        elif pair_features is not None:
            self.pair_dim = None
            widths = [self._pairs(probe[i], i)[0].shape[1] for i in range(n)]
            if len(set(widths)) != 1:
                raise ValueError(f"pair_features must return the same number P of features for every agent, got {widths}")
            others = spaces.Box(-np.inf, np.inf, shape=(n, n - 1, widths[0]), dtype=np.float32)
        else:
            others = spaces.Box(0.0, 0.0, shape=(n, n - 1, 0), dtype=np.float32)
        self.pair_dim = others.shape[2]
        observation = {
            "own": spaces.Box(low, high, dtype=np.float32),
            "others": others,
            "observable": spaces.Box(0.0, 1.0, shape=(n, n - 1), dtype=np.float32),
            "state": spaces.Box(state.low, state.high, dtype=np.float32),
        }
        if self._masked:
            observation["action_mask"] = spaces.Box(0.0, 1.0, shape=(n, self.n_actions), dtype=np.float32)
        self.observation_space = spaces.Dict(observation)
        self.action_space = spaces.MultiDiscrete([self.n_actions] * n)
        #: observation keys built from ``own``: the learners' replay stores ``own`` only and rebuilds these
        self.own_views = ("others",) * self.share_observations + ("state",) * (not self._has_state)
        self.render_mode = getattr(env, "render_mode", None)

    def _with_time(self, values: np.ndarray, time: float) -> np.ndarray:
        """``values`` (``(N, D)`` per agent, or a flat state) with the time feature ``time`` appended, if any."""
        if not self.time_feature:
            return values
        column = np.full((*values.shape[:-1], 1), time, dtype=values.dtype)
        return np.concatenate([values, column], axis=-1)

    @staticmethod
    def _find_max_cycles(env: ParallelEnv) -> int | None:
        for owner in (env, getattr(env, "unwrapped", env)):
            for name in ("max_cycles", "max_episode_steps"):
                if isinstance(getattr(owner, name, None), int):
                    return getattr(owner, name)
        config = getattr(env, "config", None)
        return getattr(config, "episode_length", None)

    def _pairs(self, own: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``pair_features(own, n)``, checked: ``(N-1, P)`` and ``(N-1,)`` float32."""
        n_others = len(self.agents) - 1
        result = self.pair_features(own.copy(), n)
        if not isinstance(result, tuple) or len(result) != 2:
            raise ValueError(f"pair_features(own, n) must return a tuple (others, observable), got {type(result).__name__}")
        others, observable = (np.asarray(x, dtype=np.float32) for x in result)
        if others.ndim != 2 or others.shape[0] != n_others or observable.shape != (n_others,):
            raise ValueError(
                f"pair_features(own, {n}) must return others of shape (N-1, P) = ({n_others}, P) and observable of shape "
                f"({n_others},), got {others.shape} and {observable.shape}"
            )
        if self.pair_dim is not None and others.shape[1] != self.pair_dim:
            raise ValueError(f"pair_features(own, {n}) returned P = {others.shape[1]} features, expected {self.pair_dim}")
        if np.any((observable < 0) | (observable > 1)):
            raise ValueError(f"pair_features(own, {n}) returned observable outside [0, 1]: {observable.tolist()}")
        return others, observable

    def _joint(self, observations: dict[str, Any]) -> dict[str, np.ndarray]:
        raw = [observations[agent] for agent in self.agents]
        inner = [obs["observation"] if self._masked else obs for obs in raw]
        plain = np.stack([spaces.flatten(space, obs) for space, obs in zip(self._inner, inner)]).astype(np.float32)
        remaining = 1.0 - self._t / self.max_episode_steps if self.time_feature else 0.0
        own = self._with_time(plain, remaining)
        if self._has_state:
            state = self._with_time(np.asarray(self.env.state(), dtype=np.float32).reshape(-1), remaining)
        else:
            state = own.reshape(-1)
        if self.share_observations:
            others, observable = own[self._others], np.ones(self._others.shape, dtype=np.float32)
        elif self.pair_features is not None:
            pairs = [self._pairs(plain[i], i) for i in range(len(self.agents))]
            others, observable = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
        else:
            others = np.zeros((*self._others.shape, 0), dtype=np.float32)
            observable = np.zeros(self._others.shape, dtype=np.float32)
        joint = {"own": own, "others": others, "observable": observable, "state": state}
        if self._masked:
            joint["action_mask"] = np.stack([obs["action_mask"] for obs in raw]).astype(np.float32)
        return joint

    def _info(self, infos: dict[str, Any], agent_rewards: np.ndarray | None = None) -> dict[str, Any]:
        per_agent = {agent: dict(infos.get(agent, {})) for agent in self.agents}
        info = {**per_agent[self.agents[0]], "agents": per_agent}
        if agent_rewards is not None:
            info["agent_rewards"] = agent_rewards
        return info

    def _reward(self, rewards: dict[str, Any]) -> tuple[float, np.ndarray]:
        """The scalar reward and each agent's part of it, ``(N,)``, which sum to it: its own reward
        (``"sum"``), a 1/N of it (``"mean"``) or an equal share of the team reward (``"team"``)."""
        values = np.array([float(rewards[agent]) for agent in self.agents])
        if self.reward == "sum":
            return float(values.sum()), values.astype(np.float32)
        if self.reward == "team" and np.any(values != values[0]):
            given = {agent: float(rewards[agent]) for agent in self.agents}
            raise ValueError(f"reward='team' needs every agent to get the same reward, got {given}; use 'sum' or 'mean'")
        reward = float(values.mean()) if self.reward == "mean" else float(values[0])
        return reward, (values / len(values)).astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        observations, infos = self.env.reset(seed=seed, options=options)
        self._t = 0
        return self._joint(observations), self._info(infos)

    def step(self, action):
        action = np.asarray(action)
        if action.shape != (len(self.agents),):
            raise ValueError(f"action must have shape ({len(self.agents)},), one per agent, got {action.shape}")
        integral = np.issubdtype(action.dtype, np.integer) or (
            np.issubdtype(action.dtype, np.floating) and np.all(np.mod(action, 1) == 0)
        )
        if not integral or np.any((action < 0) | (action >= self.n_actions)):
            raise ValueError(f"actions must be integers in [0, {self.n_actions}), one per agent, got {action.tolist()}")
        observations, rewards, terminations, truncations, infos = self.env.step(
            {agent: int(a) for agent, a in zip(self.agents, action)}
        )
        vanished = [agent for agent in self.agents if agent not in terminations or agent not in observations]
        if vanished:
            raise NotImplementedError(
                f"agents {vanished} left the env without being done; PettingZooJointEnv needs every agent until the end"
            )
        self._t += 1
        done = [terminations[agent] or truncations[agent] for agent in self.agents]
        if any(done) and not all(done):
            raise NotImplementedError("agents that leave before the episode ends are not supported by PettingZooJointEnv")
        reward, agent_rewards = self._reward(rewards)
        terminated = all(terminations[agent] for agent in self.agents)
        terminated = terminated or (self.time_feature and all(done) and self._t >= self.max_episode_steps)
        truncated = all(done) and not terminated
        return self._joint(observations), reward, terminated, truncated, self._info(infos, agent_rewards)

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()
