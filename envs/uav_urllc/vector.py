"""Batched faces of the joint task: an SB3 ``VecEnv`` and a Gymnasium ``VectorEnv``, each over one core.

Both auto-reset finished environments in the same step and return the first observation of the
next episode; the last observation of the finished one is in the infos (SB3:
``infos[i]["terminal_observation"]``; Gymnasium: ``infos["final_obs"][i]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from uav_urllc import spaces as task_spaces
from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import METRIC_KEYS, UAVURLLCCore, validate_seed
from uav_urllc.env import metrics_info
from uav_urllc.hooks import LearnerHooks
from uav_urllc.rendering import render_frame


def _index_obs(obs: dict[str, np.ndarray], index: int) -> dict[str, np.ndarray]:
    return {key: value[index] for key, value in obs.items()}


class UAVURLLCVecEnv(LearnerHooks, VecEnv):
    """SB3 ``VecEnv`` of ``UAVURLLC-v0``: ``num_envs`` environments stepped together by one core.

    Seeding follows SB3: ``seed(s)`` gives environment i the seed ``s + i`` at the next
    ``reset()``, so that it replays ``gym.make("UAVURLLC-v0").reset(seed=s + i)`` exactly; so
    ``0 <= s`` and ``s + num_envs - 1 < 2**64``, else ``seed`` raises a ``ValueError``.
    Infos carry the per-slot URLLC metrics and, at episode ends, ``terminal_observation`` and
    ``TimeLimit.truncated`` (left out with ``time_feature=True``, where the end is terminal, so SB3
    learners do not bootstrap there). Wrap in ``VecMonitor`` (or use :func:`make_uav_vec_env`) for
    episode statistics.

    :param num_envs: the number of environments B
    :param config: the task parameters; other keyword arguments are config fields
    :param render_mode: ``"rgb_array"`` or ``None``
    """

    def __init__(
        self, num_envs: int = 1, config: UAVURLLCConfig | None = None, render_mode: str | None = None, **config_kwargs
    ) -> None:
        self.config = task_spaces.make_config(config, config_kwargs)
        self.core = UAVURLLCCore(self.config, num_envs)
        self.render_mode = render_mode
        self._actions: np.ndarray | None = None
        super().__init__(
            num_envs, task_spaces.joint_observation_space(self.config), task_spaces.joint_action_space(self.config)
        )

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Store the seeds of the next :meth:`reset`: environment i gets ``seed + i`` (``None``: SB3 draws one).

        :raises ValueError: unless ``seed`` is ``None`` or an integer with ``0 <= seed`` and ``seed + num_envs - 1 < 2**64``
        """
        return super().seed(None if seed is None else validate_seed(seed, self.num_envs))

    def reset(self) -> dict[str, np.ndarray]:
        seeded = [i for i, seed in enumerate(self._seeds) if seed is not None]
        if seeded:
            self.core.rng.seed([self._seeds[i] for i in seeded], np.array(seeded))
        self._reset_seeds()
        self._reset_options()
        self.core.reset()
        return self.core.joint_observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.core.validate_actions(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        reward, done, metrics = self.core.step(self._actions)
        self._actions = None
        obs = self.core.joint_observation()
        infos: list[dict[str, Any]] = [metrics_info(metrics, i) for i in range(self.num_envs)]
        _, truncated = self.core.episode_ends(done)  # every episode ends at the time limit: terminal with time_feature
        for i in np.flatnonzero(done):
            if truncated[i]:
                infos[i]["TimeLimit.truncated"] = True
            infos[i]["terminal_observation"] = _index_obs(obs, i)
        if done.any():
            self.core.reset(done)
            obs = self.core.joint_observation()
        return obs, reward.astype(np.float32), done.copy(), infos

    def close(self) -> None:
        pass

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [render_frame(self.core, i) for i in range(self.num_envs)]

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    # One core serves every environment, so attributes are the vector env's own.
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))


def make_uav_vec_env(
    n_envs: int = 1, seed: int | None = None, monitor: bool = True, config: UAVURLLCConfig | None = None, **config_kwargs
) -> VecEnv:
    """The batched SB3 ``VecEnv`` of ``UAVURLLC-v0``, wrapped in ``VecMonitor`` unless ``monitor=False``."""
    venv: VecEnv = UAVURLLCVecEnv(n_envs, config=config, **config_kwargs)
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv) if monitor else venv


class UAVURLLCVectorEnv(gym.vector.VectorEnv):
    """Gymnasium ``VectorEnv`` of ``UAVURLLC-v0`` over one core, for
    ``gymnasium.make_vec("UAVURLLC-v0", num_envs=B, vectorization_mode="vector_entry_point")``.

    Autoreset mode is ``SAME_STEP``: a finished environment is reset within the step, with its last
    observation and info in ``infos["final_obs"]`` and ``infos["final_info"]``. The end is reported in
    ``truncated``, or in ``terminated`` with ``time_feature=True``. Infos are dicts of
    arrays (the URLLC metrics of the step, for every environment). ``reset(seed=s)`` gives
    environment i the seed ``s + i`` (so ``s + num_envs - 1 < 2**64``); a list gives one seed per
    environment, each in ``[0, 2**64)``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self, num_envs: int = 1, render_mode: str | None = None, config: UAVURLLCConfig | None = None, **config_kwargs
    ) -> None:
        self.config = task_spaces.make_config(config, config_kwargs)
        self.core = UAVURLLCCore(self.config, num_envs)
        self.num_envs = self.core.num_envs
        self.render_mode = render_mode
        self.single_observation_space = task_spaces.joint_observation_space(self.config)
        self.single_action_space = task_spaces.joint_action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        if seed is not None:
            self.core.seed(seed)
        self.core.reset()
        return self.core.joint_observation(), {}

    def step(self, actions):
        reward, done, metrics = self.core.step(actions)
        obs = self.core.joint_observation()
        terminated, truncated = self.core.episode_ends(done)
        infos: dict[str, Any] = {key: metrics[key] for key in METRIC_KEYS}
        infos.update({f"_{key}": np.ones(self.num_envs, dtype=bool) for key in METRIC_KEYS})
        infos.update(agent_rewards=metrics["agent_rewards"], _agent_rewards=np.ones(self.num_envs, dtype=bool))
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = _index_obs(obs, i)
                final_info[i] = metrics_info(metrics, i)
            infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info, _final_info=done.copy())
            self.core.reset(done)
            obs = self.core.joint_observation()
        return obs, reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode == "rgb_array":
            return tuple(render_frame(self.core, i) for i in range(self.num_envs))
        return None
