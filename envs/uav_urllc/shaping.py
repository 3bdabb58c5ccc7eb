"""Terms a learner may add to the task's training reward (beyond the paper; off unless a learner asks).

Potential-based shaping (Ng, Harada and Russell 1999) adds gamma Phi(s') - Phi(s) to the reward a
learner trains on, which leaves the optimal policies unchanged. The task declares
:class:`DistancePotential` as its faces' ``shaping_potential``, which
``GAXNetQMIX(reward_transforms={"potential_shaping": c})`` uses.
:class:`CollisionCost` is the faces' ``training_cost``, the collisions of a state, which
``GAXNetQMIX(reward_transforms={"training_cost": k})`` charges k more times in training.
"""

from __future__ import annotations

from typing import Any

from uav_urllc.config import UAVURLLCConfig

#: Index of d^{n,c}, the distance to the user at t, among a UAV's own features.
DISTANCE_FEATURE = 4
#: Index of d^{n,m}, the distance to another UAV (0 when unseen), among a pair's features.
PAIR_DISTANCE_FEATURE = 2


class DistancePotential:
    """Phi(s) = -sum_n max(d_n - d_c, 0) / L: how far, in grid sides, the UAVs are from the URLLC range;
    with the config's ``shaping_separation`` w > 0 also - w sum_n sum_m e^{n,m} max(d_s - d^{n,m}, 0) / L,
    how far the UAVs that see each other are inside the clearance d_s = d_i + one step (the greedy
    chase's), so that closing in on a neighbour costs at once and opening up pays.

    Works on a batch of joint observations of torch tensors or numpy arrays (``own (..., N, D_own)``,
    ``others (..., N, N - 1, 3)``, ``observable (..., N, N - 1)``), and returns ``(...)``; it reads only
    each agent's own observation, so a padding row of zeros gives 0.

    :param config: the task (for d_c, d_i, the step, L, w and whether observations are normalised)
    """

    def __init__(self, config: UAVURLLCConfig) -> None:
        unit = config.grid_size if config.normalize_obs else 1.0  # metres per observation unit
        self.threshold = config.urllc_range / unit
        self.clearance = (config.collision_distance + config.uav_step) / unit
        self.scale = unit / config.grid_size
        self.separation = config.shaping_separation

    def __call__(self, observation: dict[str, Any]) -> Any:
        return self.per_agent(observation).sum(-1)

    def per_agent(self, observation: dict[str, Any]) -> Any:
        """Each UAV's term, ``(..., N)`` (Phi is their sum)."""
        distance = observation["own"][..., DISTANCE_FEATURE]
        phi = -(distance - self.threshold).clip(min=0) * self.scale
        if self.separation > 0.0:
            pair_distance = observation["others"][..., PAIR_DISTANCE_FEATURE]
            inside = (self.clearance - pair_distance).clip(min=0) * observation["observable"]
            phi = phi - self.separation * inside.sum(-1) * self.scale
        return phi


class CollisionCost:
    """C(s') = the collisions in the observations, priced as the task's reward prices them: each UAV's
    term is -``collision_penalty`` times the number of other UAVs it sees closer than d_i,
    so that the team's C is minus the collision part of the team reward r_t (1 per colliding pair
    with the paper's -0.5 per ordered pair).

    Same batches as :class:`DistancePotential` (``(...)`` from ``__call__``, ``(..., N)`` from
    :meth:`per_agent`). Only pairs in view count (all colliding pairs while ``observation_radius`` >=
    ``collision_distance``, as by default).

    :param config: the task (for d_i, the penalty and whether observations are normalised)
    """

    def __init__(self, config: UAVURLLCConfig) -> None:
        unit = config.grid_size if config.normalize_obs else 1.0
        self.collision_distance = config.collision_distance / unit
        self.price = -config.collision_penalty

    def __call__(self, observation: dict[str, Any]) -> Any:
        return self.per_agent(observation).sum(-1)

    def per_agent(self, observation: dict[str, Any]) -> Any:
        """Each UAV's term, ``(..., N)``."""
        close = observation["others"][..., PAIR_DISTANCE_FEATURE] < self.collision_distance
        return self.price * (close * observation["observable"]).sum(-1)
