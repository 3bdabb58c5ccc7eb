"""Observation and action spaces of the task, built from a config (shared by every face)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from uav_urllc.config import MAX_UAVS, UAVURLLCConfig


def other_agents(n_agents: int) -> np.ndarray:
    """The pair index of the observations: row n lists agent n's other agents in increasing order.

    Entry ``[n, j]`` is agent n's j-th other agent m (m != n), i.e. ``j + (j >= n)``; so
    ``others[..., n, j, :]`` and ``observable[..., n, j]`` of a joint observation describe agent
    ``other_agents(N)[n, j]`` as seen by agent n.

    :param n_agents: the number of agents N, 1 <= N <= :data:`~uav_urllc.config.MAX_UAVS`
    :return: int64 array of shape ``(N, N - 1)``
    """
    if isinstance(n_agents, (bool, np.bool_)) or not isinstance(n_agents, (int, np.integer)) or n_agents < 1:
        raise ValueError(f"n_agents must be an integer >= 1, got {n_agents!r}")
    if n_agents > MAX_UAVS:
        raise ValueError(f"n_agents must be at most MAX_UAVS = {MAX_UAVS}, got {n_agents!r}")
    j = np.arange(int(n_agents) - 1, dtype=np.int64)
    return j[None, :] + (j[None, :] >= np.arange(int(n_agents), dtype=np.int64)[:, None])


def flatten_agent_observation(own: np.ndarray, others: np.ndarray, observable: np.ndarray) -> np.ndarray:
    """The flat per-agent observation o^n_t from its parts, batched or not
    (``docs/task.rst``, section Observations and actions).

    ``flat[..., n, :] = concat(own[..., n, :], flatten(concat(others[..., n, :, :], observable[..., n, :, None])))``:
    the own features, then for every other agent m in increasing order (:func:`other_agents`) its
    pair features and observability flag. The inverse is :func:`split_agent_observation`.

    :param own: ``(..., N, d)`` own features (d = ``config.own_dim``: 10, or 11 with ``time_feature``)
    :param others: ``(..., N, N - 1, p)`` pair features of the other agents (p = 3)
    :param observable: ``(..., N, N - 1)`` observability flags e^{n,m}
    :return: ``(..., N, d + (p + 1) (N - 1))``, of the arrays' common dtype (D = 22 for N = 4 and d = 10)
    """
    own, others, observable = np.asarray(own), np.asarray(others), np.asarray(observable)
    lead = own.shape[:-1]  # (..., N)
    if (
        own.ndim < 2
        or others.shape[:-2] != lead
        or others.shape[-2:-1] != (lead[-1] - 1,)
        or observable.shape != others.shape[:-1]
    ):
        raise ValueError(
            "observation parts do not match: expected own (..., N, d), others (..., N, N - 1, p) and "
            f"observable (..., N, N - 1), got own {own.shape}, others {others.shape}, observable {observable.shape}"
        )
    pairs = np.concatenate([others, observable[..., None].astype(others.dtype, copy=False)], axis=-1)
    return np.concatenate([own, pairs.reshape(*lead, pairs.shape[-2] * pairs.shape[-1])], axis=-1)


def split_agent_observation(flat: np.ndarray, own_dim: int, pair_dim: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts ``own``, ``others`` and ``observable`` of flat per-agent observations (see :func:`flatten_agent_observation`).

    :param flat: ``(..., N, D)`` with D = ``own_dim + (pair_dim + 1) (N - 1)``
    :param own_dim: ``config.own_dim`` (11 by default, 10 with ``time_feature=False``)
    :param pair_dim: ``config.pair_dim`` (3)
    :return: ``own`` ``(..., N, own_dim)``, ``others`` ``(..., N, N - 1, pair_dim)`` and ``observable``
        ``(..., N, N - 1)``, contiguous copies
    """
    flat = np.asarray(flat)
    if flat.ndim < 2 or (flat.shape[-1] - own_dim) != (pair_dim + 1) * (flat.shape[-2] - 1):
        raise ValueError(f"flat observations must have shape (..., N, {own_dim} + {pair_dim + 1} (N - 1)), got {flat.shape}")
    pairs = flat[..., own_dim:].reshape(*flat.shape[:-1], flat.shape[-2] - 1, pair_dim + 1)
    return (
        np.ascontiguousarray(flat[..., :own_dim]),
        np.ascontiguousarray(pairs[..., :pair_dim]),
        np.ascontiguousarray(pairs[..., pair_dim]),
    )


def _kinematic_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # position in [0, L], vector to the target in [-L, L], its length in [0, 1.5 L]; at t and t - 1
    unit = 1.0 if config.normalize_obs else config.grid_size
    return np.array([0, 0, -1, -1, 0] * 2) * unit, np.array([1, 1, 1, 1, 1.5] * 2) * unit


def _time_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # the remaining fraction of the episode (T - t) / T in [0, 1], never scaled (no entries without time_feature)
    return np.zeros(config.time_dim), np.ones(config.time_dim)


def _own_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # the kinematic features, then the time feature if any
    (kin_low, kin_high), (time_low, time_high) = _kinematic_bounds(config), _time_bounds(config)
    return np.concatenate([kin_low, time_low]), np.concatenate([kin_high, time_high])


def _pair_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # e l^{n,m} in [-L, L] and e d^{n,m} in [0, 1.5 L]
    unit = 1.0 if config.normalize_obs else config.grid_size
    return np.array([-1, -1, 0]) * unit, np.array([1, 1, 1.5]) * unit


def _flat_bounds(config: UAVURLLCConfig, own_low: np.ndarray, own_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pair_low, pair_high = _pair_bounds(config)
    n_others = config.n_uavs - 1  # each other agent adds its pair features and the flag e in {0, 1}
    low = np.concatenate([own_low, np.tile([*pair_low, 0.0], n_others)]).astype(np.float32)
    high = np.concatenate([own_high, np.tile([*pair_high, 1.0], n_others)]).astype(np.float32)
    return low, high


def flat_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the flat per-agent observation o^n_t, in observation units
    (``docs/task.rst``, section Observations and actions)."""
    return _flat_bounds(config, *_own_bounds(config))


def flat_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(D)`` of one agent's flat observation (the PettingZoo face); D = 22 for N = 4 (23 with ``time_feature``)."""
    low, high = flat_bounds(config)
    return spaces.Box(low, high, dtype=np.float32)


def own_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(own_dim)`` of one agent's own features (the single-UAV face): 10, or 11 with ``time_feature``."""
    low, high = _own_bounds(config)
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def state_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(S)`` of the global state s_t; S = ``config.state_dim``, 180 for N = 4 (181 with ``time_feature``).

    Every o^n_t and o^n_{t-1} appears without its time feature; the time feature, if any, comes once at the end.
    """
    low, high = _flat_bounds(config, *_kinematic_bounds(config))
    unit = 1.0 if config.normalize_obs else config.grid_size
    half_low = np.concatenate([np.tile(low, config.n_uavs), [0.0, 0.0]])
    half_high = np.concatenate([np.tile(high, config.n_uavs), [unit, unit]])
    time_low, time_high = _time_bounds(config)
    low = np.concatenate([np.tile(half_low, 2), time_low]).astype(np.float32)
    high = np.concatenate([np.tile(half_high, 2), time_high]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def joint_observation_space(config: UAVURLLCConfig) -> spaces.Dict:
    """The ``Dict`` joint observation (``docs/algorithm.rst``, section Observation contract)."""
    n = config.n_uavs
    own_low, own_high = _own_bounds(config)
    pair_low, pair_high = _pair_bounds(config)

    def box(low: np.ndarray, high: np.ndarray, shape: tuple[int, ...]) -> spaces.Box:
        return spaces.Box(np.broadcast_to(low, shape).astype(np.float32), np.broadcast_to(high, shape).astype(np.float32))

    return spaces.Dict(
        {
            "own": box(own_low, own_high, (n, config.own_dim)),
            "others": box(pair_low, pair_high, (n, n - 1, config.pair_dim)),
            "observable": spaces.Box(0.0, 1.0, shape=(n, n - 1), dtype=np.float32),
            "state": state_space(config),
        }
    )


def joint_action_space(config: UAVURLLCConfig) -> spaces.MultiDiscrete:
    return spaces.MultiDiscrete([config.n_actions] * config.n_uavs)


def make_config(config: UAVURLLCConfig | None, overrides: dict) -> UAVURLLCConfig:
    """The config of a face: ``config`` (or the defaults) with keyword ``overrides`` applied."""
    if config is not None and not isinstance(config, UAVURLLCConfig):
        raise TypeError(f"config must be a UAVURLLCConfig or None, got {type(config).__name__}")
    base = config or UAVURLLCConfig()
    return base.replace(**overrides) if overrides else base
