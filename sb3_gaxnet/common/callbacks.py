"""What an environment declares for the algorithms trained on it: callbacks, and other hooks.

An env (or the envs of a ``VecEnv``) may have an ``episode_metrics_callback`` attribute: a
zero-argument factory of an SB3 ``BaseCallback`` that logs the task's own metrics from the
rollout's ``infos``. The UAV task declares :class:`uav_urllc.callbacks.URLLCMetricsCallback`.
This keeps the algorithm free of task knowledge, as SB3's ``DQN`` is: it only asks the env.
"""

from __future__ import annotations

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

#: The env attribute read by :func:`declared_callbacks`.
HOOK = "episode_metrics_callback"


def declared_attribute(env: VecEnv, name: str):
    """The attribute ``name`` of ``env``'s first environment, or None if it has none (asked with ``has_attr`` first,
    so that a ``SubprocVecEnv``'s worker is never sent a ``get_attr`` it would die of)."""
    if not env.has_attr(name):
        return None
    return env.get_attr(name, indices=0)[0]


def declared_callbacks(env: VecEnv | None) -> list[BaseCallback]:
    """The callbacks ``env`` declares through its :data:`HOOK` attribute (none if it declares none)."""
    factory = None if env is None else declared_attribute(env, HOOK)
    return [] if factory is None else [factory()]
