"""UAV URLLC (PettingZoo parallel environment)

N fixed-wing UAVs keep a moving ground user inside URLLC range (error rate 1e-7 within a 39 us
latency budget, from an air-to-ground channel and the finite-blocklength error model) while
avoiding each other. The task of "Attention-based Reinforcement Learning for Real-Time UAV
Semantic Communication" (Yun et al., GAXNet), documented in ``docs/task.rst``.

.. code-block:: python

    from uav_urllc import uav_urllc_v0

    env = uav_urllc_v0.parallel_env(n_uavs=4, render_mode="rgb_array")
    observations, infos = env.reset(seed=42)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

==================== ====================================================================
Import               ``from uav_urllc import uav_urllc_v0``
Actions              Discrete(8): compass moves E, W, N, S, NE, NW, SE, SW of ``uav_speed * slot_duration``
Parallel API         Yes (native); ``env()`` gives the AEC version
Manual control       No
Agents               ``agents = ["uav_0", ..., "uav_{N-1}"]`` (N = 4 by default)
Action shape         (1,)
Action values        0..7
Observation shape    (11 + 4 (N - 1),): 23 for N = 4 (the paper's 22 with ``time_feature=False``)
Observation values   lengths divided by the grid side L (``normalize_obs=True``); flags in {0, 1}
State shape          (2 (N D + 2) + 1,), D = 10 + 4 (N - 1): 181 for N = 4 (the paper's 180 with ``time_feature=False``)
Average total reward greedy chase about 27, uniform random about 2 (the team reward, per agent)
==================== ====================================================================

**Observation** of UAV n at slot t (the paper's o^n_t): its own features
``[x_t, y_t, l^{n,c}_t, d^{n,c}_t, x_{t-1}, y_{t-1}, l^{n,c}_{t-1}, d^{n,c}_{t-1}]`` (l^{n,c} = vector
to the ground user, d^{n,c} its length) and the time feature, then for every other UAV m in increasing order
``[e l^{n,m}_t, e d^{n,m}_t, e]`` where e = 1 when m is within ``observation_radius`` (all zero otherwise).

**State** ``[o^1_t .. o^N_t, l^c_t, o^1_{t-1} .. o^N_{t-1}, l^c_{t-1}]`` with l^c the user's position.

**Reward** (the same team reward for every agent): each UAV adds 1 inside the URLLC range d_c
(938.35 m by default), 0.05 outside it when it got closer, -0.01 otherwise; each colliding pair
(closer than 563 m) costs 1.0 in total.

**Episode**: ``max_cycles`` (20) slots, then every agent is terminated; collisions never end it.

**Time feature** (``time_feature=True``, the default; beyond the paper): the own features end with the
remaining fraction of the episode ``(T - t) / T`` (1 at reset, 0 in the last observation), the state ends
with it once, and the end of the episode is a termination (every agent terminated, none truncated).
``time_feature=False`` gives the paper's observation and state, and truncates every agent at the end.

**Infos**: every agent's info holds the slot's URLLC metrics of the served user: ``latency_s``
(``inf`` when infeasible), ``log10_error_rate``, ``error_rate``, ``serving_uav``, ``n_in_range``,
``collisions``, ``latency_ok``, ``reliability_ok``; and ``agent_reward``, the agent's own part of the
team reward (its in-range, approach or otherwise term, and its share of the collision penalty: the
parts of all agents sum to the team reward).

Arguments
---------
``parallel_env(render_mode=None, max_cycles=20, config=None, **config_kwargs)``: ``max_cycles`` is
the episode length; other keywords are fields of :class:`uav_urllc.UAVURLLCConfig` (``n_uavs``,
``init``, ``target_motion``, ``excess_loss_db``, ...). ``render_mode="rgb_array"`` draws the grid,
UAVs with half the collision distance around each, the user and its URLLC range.

Version history
---------------
* v0: initial release.
"""

from __future__ import annotations

import functools

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from uav_urllc import spaces as task_spaces
from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import UAVURLLCCore
from uav_urllc.env import metrics_info
from uav_urllc.rendering import render_frame

__all__ = ["UAVURLLCParallelEnv", "env", "parallel_env", "raw_env"]


class UAVURLLCParallelEnv(ParallelEnv):
    """The PettingZoo ``ParallelEnv`` of the UAV URLLC task (see the module docstring)."""

    metadata = {"name": "uav_urllc_v0", "render_modes": ["rgb_array"], "render_fps": 4, "is_parallelizable": True}

    def __init__(
        self, render_mode: str | None = None, max_cycles: int = 20, config: UAVURLLCConfig | None = None, **config_kwargs
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            gymnasium.logger.warn(f"render_mode {render_mode!r} is not supported (only 'rgb_array'); render() returns None")
        self.render_mode = render_mode
        self.config = task_spaces.make_config(config, {"episode_length": max_cycles, **config_kwargs})
        self.core = UAVURLLCCore(self.config, num_envs=1)
        self.possible_agents = [f"uav_{i}" for i in range(self.config.n_uavs)]
        self.agents: list[str] = []
        self.state_space = task_spaces.state_space(self.config)
        self._observation_space = task_spaces.flat_observation_space(self.config)
        self._action_space = spaces.Discrete(self.config.n_actions)
        self._seeded = False

    @functools.cache  # noqa: B019  (PettingZoo's idiom: the same space object per agent)
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._observation_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` (an integer in ``[0, 2**64)``, else a ``ValueError``) restarts the random stream."""
        if seed is not None or not self._seeded:
            self.core.seed([seed])
            self._seeded = True
        self.core.reset()
        self.agents = self.possible_agents[:]
        return self._observations(), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"actions are missing for agents {missing}; expected one action for each of {self.agents}")
        extra = [agent for agent in actions if agent not in self.agents]
        if extra:
            raise ValueError(f"actions given for unknown or finished agents {extra}; agents are {self.agents}")
        joint = np.array([[np.asarray(actions[agent]).item() for agent in self.agents]])
        reward, done, metrics = self.core.step(joint)
        terminated, truncated = self.core.episode_ends(done)
        observations = self._observations()
        info = metrics_info(metrics, 0)
        rewards = {agent: float(reward[0]) for agent in self.agents}
        terminations = dict.fromkeys(self.agents, bool(terminated[0]))
        truncations = dict.fromkeys(self.agents, bool(truncated[0]))
        own_rewards = info.pop("agent_rewards")
        infos = {agent: {**info, "agent_reward": float(r)} for agent, r in zip(self.agents, own_rewards)}
        if done[0]:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observations(self) -> dict[str, np.ndarray]:
        flat = self.core.flat_observation()[0]
        return {agent: flat[i] for i, agent in enumerate(self.possible_agents)}

    def state(self) -> np.ndarray:
        return self.core.global_state()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return render_frame(self.core)
        return None

    def close(self) -> None:
        pass


def parallel_env(**kwargs) -> UAVURLLCParallelEnv:
    """The parallel environment (keywords: ``render_mode``, ``max_cycles``, ``config`` and config fields)."""
    return UAVURLLCParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC version of :func:`parallel_env`, without PettingZoo's safety wrappers."""
    return parallel_to_aec(parallel_env(**kwargs))


def env(**kwargs):
    """The AEC environment with PettingZoo's usual wrappers (action bounds, call order)."""
    aec = raw_env(**kwargs)
    aec = wrappers.AssertOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)
