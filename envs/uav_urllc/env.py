"""Gymnasium faces of the task: the joint multi-agent env and the single-UAV env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_urllc import spaces as task_spaces
from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import METRIC_KEYS, UAVURLLCCore, validate_seed
from uav_urllc.hooks import LearnerHooks
from uav_urllc.rendering import render_frame


def metrics_info(metrics: dict[str, np.ndarray], index: int) -> dict[str, Any]:
    """The ``info`` dict of environment ``index`` of a batch: the per-slot URLLC metrics as Python scalars,
    and ``"agent_rewards"``, each UAV's part of the team reward ``(N,)`` (they sum to it)."""
    info: dict[str, Any] = {key: metrics[key][index].item() for key in METRIC_KEYS}
    info["agent_rewards"] = metrics["agent_rewards"][index].astype(np.float32)
    return info


class _CoreEnv(LearnerHooks, gym.Env):
    """A Gymnasium env over a one-environment :class:`UAVURLLCCore`.

    Seeding follows Gymnasium: ``reset(seed=s)`` restarts the task's random stream from ``s``
    (the same stream a vector env gives its environment seeded ``s``); ``reset()`` continues it.
    Seeds are integers in ``[0, 2**64)`` (Python or numpy); others raise a ``ValueError``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None, config: UAVURLLCConfig | None = None, **config_kwargs) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = task_spaces.make_config(config, config_kwargs)
        self.core = UAVURLLCCore(self.config, num_envs=1)
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            seed = validate_seed(seed)
        super().reset(seed=seed)
        if seed is not None or not self._seeded:
            self.core.seed([seed if seed is not None else int(self.np_random.integers(2**63))])
            self._seeded = True
        self.core.reset()
        return self._observation(), {}

    def step(self, action):
        reward, done, metrics = self.core.step(self._joint_actions(action))
        terminated, truncated = self.core.episode_ends(done)
        return self._observation(), float(reward[0]), bool(terminated[0]), bool(truncated[0]), metrics_info(metrics, 0)

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return render_frame(self.core)
        return None

    def _observation(self):
        raise NotImplementedError

    def _joint_actions(self, action) -> np.ndarray:
        raise NotImplementedError


class UAVURLLCEnv(_CoreEnv):
    """``UAVURLLC-v0``: N fixed-wing UAVs keep a moving ground user in URLLC range, avoiding each other.

    * observation: ``Dict(own=Box(N, 11), others=Box(N, N-1, 3), observable=Box(N, N-1), state=Box(S))``
      (``docs/algorithm.rst``, section Observation contract; S = 181 for N = 4; the own features end with
      the remaining time, ``docs/task.rst``, section Time feature); the paper's ``own`` is ``Box(N, 10)``
      and S = 180 with ``time_feature=False``;
    * action: ``MultiDiscrete([8] * N)``, one compass move per UAV (E, W, N, S, NE, NW, SE, SW);
    * reward: the team reward of the paper; termination after ``episode_length`` (20) slots
      (truncation with ``time_feature=False``);
    * info: the per-slot URLLC metrics (:data:`uav_urllc.core.METRIC_KEYS`).

    Keyword arguments other than ``render_mode`` and ``config`` are fields of
    :class:`~uav_urllc.UAVURLLCConfig`, e.g. ``gym.make("UAVURLLC-v0", n_uavs=6, init="random")``.
    """

    def __init__(self, render_mode: str | None = None, config: UAVURLLCConfig | None = None, **config_kwargs) -> None:
        super().__init__(render_mode, config, **config_kwargs)
        self.observation_space = task_spaces.joint_observation_space(self.config)
        self.action_space = task_spaces.joint_action_space(self.config)

    def _observation(self) -> dict[str, np.ndarray]:
        return {key: value[0] for key, value in self.core.joint_observation().items()}

    def _joint_actions(self, action) -> np.ndarray:
        action = np.asarray(action)
        if action.shape != (self.config.n_uavs,):
            raise ValueError(f"action must have shape ({self.config.n_uavs},), one move per UAV, got {action.shape}")
        return action[None]


class UAVURLLCSingleEnv(_CoreEnv):
    """``UAVURLLCSingle-v0``: one UAV keeps the moving ground user in URLLC range.

    Observation ``Box(11)`` (the UAV's own features and the remaining time; the paper's ``Box(10)`` with
    ``time_feature=False``), action
    ``Discrete(8)``; usable as is by SB3's DQN and PPO. The other keyword arguments are config fields
    (``n_uavs`` is fixed to 1).
    """

    def __init__(self, render_mode: str | None = None, config: UAVURLLCConfig | None = None, **config_kwargs) -> None:
        if config_kwargs.get("n_uavs", 1) != 1 or (config is not None and config.n_uavs != 1):
            raise ValueError("UAVURLLCSingle-v0 has exactly one UAV (n_uavs=1); use UAVURLLC-v0 for several")
        super().__init__(render_mode, config, **{**config_kwargs, "n_uavs": 1})
        self.observation_space = task_spaces.own_observation_space(self.config)
        self.action_space = spaces.Discrete(self.config.n_actions)

    def _observation(self) -> np.ndarray:
        return self.core.flat_observation()[0, 0]

    def _joint_actions(self, action) -> np.ndarray:
        action = np.asarray(action)
        if action.shape not in ((), (1,)):
            raise ValueError(f"action must be a single integer in 0..7, got an array of shape {action.shape}")
        return action.reshape(1, 1)
