"""The UAV URLLC task of the GAXNet paper, as Gymnasium, SB3 and PettingZoo environments.

Importing this package registers the Gymnasium ids:

* ``UAVURLLC-v0``: the joint multi-agent task (``Dict`` observation, ``MultiDiscrete([8] * N)``),
  with a vector entry point for ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``;
* ``UAVURLLCSingle-v0``: one UAV, ``Box(11)`` observation (``Box(10)`` with ``time_feature=False``), ``Discrete(8)``;
* presets beyond the paper: ``UAVURLLCRandomInit-v0`` (``init="random"``), ``UAVURLLC6-v0`` and
  ``UAVURLLC8-v0`` (6 and 8 UAVs starting evenly spaced on the boundary).

The PettingZoo face is :mod:`uav_urllc.uav_urllc_v0`.
"""

from gymnasium.envs.registration import register, registry

from uav_urllc.callbacks import URLLCMetricsCallback
from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import ACTION_NAMES, ACTION_VECTORS, METRIC_KEYS, UAVURLLCCore
from uav_urllc.env import UAVURLLCEnv, UAVURLLCSingleEnv
from uav_urllc.planning import ClairvoyantPolicy, EpisodePlans, plan_episodes, upper_bound, upper_bounds
from uav_urllc.policies import GreedyChasePolicy
from uav_urllc.rendering import plot_trajectories, record_episode, render_frame
from uav_urllc.vector import UAVURLLCVecEnv, UAVURLLCVectorEnv, make_uav_vec_env

__version__ = "0.2.0"

#: Registered joint-task ids and their config overrides (all share the joint entry points).
JOINT_ENV_IDS = {
    "UAVURLLC-v0": {},
    "UAVURLLCRandomInit-v0": {"init": "random"},
    "UAVURLLC6-v0": {"n_uavs": 6, "init": "perimeter"},
    "UAVURLLC8-v0": {"n_uavs": 8, "init": "perimeter"},
}

for _env_id, _kwargs in JOINT_ENV_IDS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point="uav_urllc.env:UAVURLLCEnv",
            vector_entry_point="uav_urllc.vector:UAVURLLCVectorEnv",
            kwargs=_kwargs,
        )
if "UAVURLLCSingle-v0" not in registry:
    register(id="UAVURLLCSingle-v0", entry_point="uav_urllc.env:UAVURLLCSingleEnv")

__all__ = [
    "ACTION_NAMES",
    "ACTION_VECTORS",
    "JOINT_ENV_IDS",
    "METRIC_KEYS",
    "ClairvoyantPolicy",
    "EpisodePlans",
    "GreedyChasePolicy",
    "UAVURLLCConfig",
    "UAVURLLCCore",
    "UAVURLLCEnv",
    "UAVURLLCSingleEnv",
    "UAVURLLCVecEnv",
    "UAVURLLCVectorEnv",
    "URLLCMetricsCallback",
    "make_uav_vec_env",
    "plan_episodes",
    "plot_trajectories",
    "record_episode",
    "render_frame",
    "upper_bound",
    "upper_bounds",
]
