"""A scripted reference policy for the joint task: chase the ground user, keep clear of other UAVs."""

from __future__ import annotations

import numpy as np

from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import ACTION_VECTORS


class GreedyChasePolicy:
    """Greedy one-step chase on the joint observation of ``UAVURLLC-v0`` (the reference any learner
    is compared against).

    Each UAV picks the move minimising its predicted distance to the ground user one slot ahead
    (extrapolating the user's last displacement), plus a penalty for ending a slot within
    ``collision_distance + uav_step + safety_margin`` of an observed UAV (the others may fly one
    step towards it). It reads only its own observation, so it runs decentralised. It reads the
    kinematic own features by index (the first ``config.kinematic_dim``) and ignores the time
    feature that ``time_feature=True`` appends after them, so it acts the same with or without it.
    Follows SB3's ``predict`` signature, so ``evaluate_policy`` works with it.

    :param config: the task's config (needed to undo observation normalisation)
    :param safety_margin: extra clearance in m beyond the worst case of one step
    :param collision_weight: penalty per m of missing clearance, relative to a m of distance to the user
    """

    def __init__(self, config: UAVURLLCConfig | None = None, safety_margin: float = 0.0, collision_weight: float = 10.0):
        self.config = config or UAVURLLCConfig()
        self.safety_margin = safety_margin
        self.collision_weight = collision_weight

    def predict(self, observation: dict[str, np.ndarray], state=None, episode_start=None, deterministic: bool = True):
        cfg = self.config
        own = np.asarray(observation["own"], dtype=np.float64)
        batched = own.ndim == 3
        if not batched:
            observation = {key: np.asarray(value)[None] for key, value in observation.items()}
            own = own[None]
        unit = cfg.grid_size if cfg.normalize_obs else 1.0
        pos, to_target = own[..., 0:2] * unit, own[..., 2:4] * unit
        prev_pos, prev_to_target = own[..., 5:7] * unit, own[..., 7:9] * unit
        target = pos + to_target
        target_next = target + (target - (prev_pos + prev_to_target))  # constant-velocity guess

        moves = ACTION_VECTORS * cfg.uav_step  # (8, 2)
        candidates = np.clip(pos[..., None, :] + moves, 0.0, cfg.grid_size)  # (B, N, 8, 2)
        cost = np.linalg.norm(target_next[..., None, :] - candidates, axis=-1)

        others = np.asarray(observation["others"], dtype=np.float64)[..., :2] * unit  # l^{n,m}, zero if unseen
        seen = np.asarray(observation["observable"], dtype=np.float64)  # (B, N, N-1)
        other_pos = pos[..., None, :] + others  # (B, N, N-1, 2)
        gaps = np.linalg.norm(candidates[..., :, None, :] - other_pos[..., None, :, :], axis=-1)  # (B, N, 8, N-1)
        clearance = cfg.collision_distance + cfg.uav_step + self.safety_margin
        shortfall = np.maximum(clearance - gaps, 0.0) * seen[..., None, :]
        cost = cost + self.collision_weight * shortfall.sum(axis=-1)

        actions = np.argmin(cost, axis=-1).astype(np.int64)
        return (actions if batched else actions[0]), None
