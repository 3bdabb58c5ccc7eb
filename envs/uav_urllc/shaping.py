"""A potential for shaping the training reward of the task (beyond the paper; off unless a learner asks).

Potential-based shaping (Ng, Harada and Russell 1999) adds gamma Phi(s') - Phi(s) to the reward a
learner trains on, which leaves the optimal policies unchanged. The task declares
:class:`DistancePotential` as its faces' ``shaping_potential``; ``GAXNetQMIX(shaping_coef=c)`` uses it.
"""

from __future__ import annotations

from typing import Any

from uav_urllc.config import UAVURLLCConfig

#: Index of d^{n,c}, the distance to the user at t, among a UAV's own features.
DISTANCE_FEATURE = 4


class DistancePotential:
    """Phi(s) = -sum_n max(d_n - d_c, 0) / L: how far, in grid sides, the UAVs are from the URLLC range.

    Works on a batch of joint observations of torch tensors or numpy arrays (``own (..., N, D_own)``),
    and returns ``(...)``; it reads only the agents' own features, so a padding row of zeros gives 0.

    :param config: the task (for d_c, L and whether observations are normalised)
    """

    def __init__(self, config: UAVURLLCConfig) -> None:
        unit = config.grid_size if config.normalize_obs else 1.0  # metres per observation unit
        self.threshold = config.urllc_range / unit
        self.scale = unit / config.grid_size

    def __call__(self, observation: dict[str, Any]) -> Any:
        distance = observation["own"][..., DISTANCE_FEATURE]
        return -((distance - self.threshold).clip(min=0) * self.scale).sum(-1)
