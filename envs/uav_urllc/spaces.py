"""Observation and action spaces of the task, built from a config (shared by every face)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from uav_urllc.config import UAVURLLCConfig


def _own_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # position in [0, L], vector to the target in [-L, L], its length in [0, 1.5 L]; at t and t - 1
    unit = 1.0 if config.normalize_obs else config.grid_size
    return np.array([0, 0, -1, -1, 0] * 2) * unit, np.array([1, 1, 1, 1, 1.5] * 2) * unit


def _pair_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    # e l^{n,m} in [-L, L] and e d^{n,m} in [0, 1.5 L]
    unit = 1.0 if config.normalize_obs else config.grid_size
    return np.array([-1, -1, 0]) * unit, np.array([1, 1, 1.5]) * unit


def flat_bounds(config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the flat per-agent observation o^n_t (spec section 5), in observation units."""
    own_low, own_high = _own_bounds(config)
    pair_low, pair_high = _pair_bounds(config)
    n_others = config.n_uavs - 1  # each other agent adds its pair features and the flag e in {0, 1}
    low = np.concatenate([own_low, np.tile([*pair_low, 0.0], n_others)]).astype(np.float32)
    high = np.concatenate([own_high, np.tile([*pair_high, 1.0], n_others)]).astype(np.float32)
    return low, high


def flat_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(D)`` of one agent's flat observation (the PettingZoo face); D = 22 for N = 4."""
    low, high = flat_bounds(config)
    return spaces.Box(low, high, dtype=np.float32)


def own_observation_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(10)`` of one agent's own features (the single-UAV face)."""
    low, high = _own_bounds(config)
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def state_space(config: UAVURLLCConfig) -> spaces.Box:
    """``Box(S)`` of the global state s_t; S = 180 for N = 4."""
    low, high = flat_bounds(config)
    unit = 1.0 if config.normalize_obs else config.grid_size
    half_low = np.concatenate([np.tile(low, config.n_uavs), [0.0, 0.0]])
    half_high = np.concatenate([np.tile(high, config.n_uavs), [unit, unit]])
    return spaces.Box(np.tile(half_low, 2).astype(np.float32), np.tile(half_high, 2).astype(np.float32), dtype=np.float32)


def joint_observation_space(config: UAVURLLCConfig) -> spaces.Dict:
    """The ``Dict`` joint observation of ``spec/gaxnet.md`` section 1."""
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
