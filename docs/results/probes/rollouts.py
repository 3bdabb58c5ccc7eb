"""Greedy episodes of a finished model, kept whole for the probes of this folder (``lazy_agents.py``, ``collisions.py``)."""

from collections.abc import Callable

import numpy as np
import torch as th

from sb3_gaxnet import GAXNetQMIX
from uav_urllc import UAVURLLCConfig, UAVURLLCVecEnv


def greedy_episodes(
    model: GAXNetQMIX,
    config: UAVURLLCConfig,
    episodes: int,
    seed: int,
    before_step: Callable[[UAVURLLCVecEnv], None] | None = None,
) -> tuple[dict[str, th.Tensor], th.Tensor]:
    """One episode in each of ``episodes`` environments (seeds ``seed`` and up), greedy: the observations
    ``(E, T + 1, ...)`` per key (the last one of each episode included) and the actions ``(E, T, N)``.
    ``before_step(venv)`` is called before every slot (to read the simulator's state)."""
    venv = UAVURLLCVecEnv(episodes, config=config)
    venv.seed(seed)
    obs, state = venv.reset(), None
    rows, actions = [obs], []
    for _ in range(config.episode_length):
        if before_step is not None:
            before_step(venv)
        action, state = model.predict(obs, state, deterministic=True)
        obs, _, dones, infos = venv.step(action)
        if dones.all():  # the VecEnv has reset the episodes; their last observations are in the infos
            obs = {key: np.stack([info["terminal_observation"][key] for info in infos]) for key in obs}
        rows.append(obs)
        actions.append(action)
    observations = {key: th.as_tensor(np.stack([row[key] for row in rows], axis=1), dtype=th.float32) for key in obs}
    return observations, th.as_tensor(np.stack(actions, axis=1))
