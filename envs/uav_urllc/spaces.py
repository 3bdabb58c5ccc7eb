"""Observation and action spaces of the task, built from a config (shared by every face)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from uav_urllc.config import UAVURLLCConfig


def flat_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the flat per-agent observation o^n_t (spec section 5), in observation units."""
    unit = 1.0 if config.normalize_obs else config.grid_size
    # own: position in [0, L], vector to target in [-L, L], distance in [0, 1.5 L]; twice (t, t - 1).
    own_low = np.array([0, 0, -1, -1, 0] * 2) * unit
    own_high = np.array([1, 1, 1, 1, 1.5] * 2) * unit
    # per other agent: e * l^{n,m} in [-L, L], e * d^{n,m} in [0, 1.5 L], and the flag e in {0, 1}.
    pair_low = np.array([-unit, -unit, 0.0, 0.0])
    pair_high = np.array([unit, unit, 1.5 * unit, 1.0])
    n_others = config.n_uavs - 1
    low = np.concatenate([own_low, np.tile(pair_low, n_others)]).astype(np.float32)
    high = np.concatenate([own_high, np.tile(pair_high, n_others)]).astype(np.float32)
    return low, high


def flat_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(D)`` of one agent's flat observation (the PettingZoo face); D = 22 for N = 4."""
    low, high = flat_bounds(config)
    return spaces.Box(low, high, dtype=np.float32)


def own_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(10)`` of one agent's own features (the single-UAV face)."""
    low, high = flat_bounds(config)
    return spaces.Box(low[: config.own_dim], high[: config.own_dim], dtype=np.float32)


def state_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(S)`` of the global state s_t; S = 180 for N = 4."""
    low, high = flat_bounds(config)
    unit = 1.0 if config.normalize_obs else config.grid_size
    half_low = np.concatenate([np.tile(low, config.n_uavs), [0.0, 0.0]])
    half_high = np.concatenate([np.tile(high, config.n_uavs), [unit, unit]])
    return spaces.Box(np.tile(half_low, 2).astype(np.float32), np.tile(half_high, 2).astype(np.float32), dtype=np.float32)


def joint_observation_space(config: UAVURLLCConfig) -> spaces.Dict:
    """The ``Dict`` joint observation of ``spec/gaxnet.md`` section 1."""
    n, d_own, d_pair = config.n_uavs, config.own_dim, config.pair_dim
    low, high = flat_bounds(config)
    pair_low = low[d_own : d_own + d_pair]
    pair_high = high[d_own : d_own + d_pair]
    return spaces.Dict(
        {
            "own": spaces.Box(np.tile(low[:d_own], (n, 1)), np.tile(high[:d_own], (n, 1)), dtype=np.float32),
            "others": spaces.Box(
                np.broadcast_to(pair_low, (n, n - 1, d_pair)).copy(),
                np.broadcast_to(pair_high, (n, n - 1, d_pair)).copy(),
                dtype=np.float32,
            ),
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
