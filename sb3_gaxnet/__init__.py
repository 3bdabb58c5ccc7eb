"""sb3-gaxnet: GAXNet-QMIX for Stable-Baselines3, and the UAV URLLC task of the GAXNet paper.

Importing the package registers the task's Gymnasium ids (``UAVURLLC-v0``, ``UAVURLLCSingle-v0``, ...)
and MPE's cooperative navigation as a joint env (``MPESimpleSpread-v4``, with the ``mpe`` extra).
"""

import uav_urllc  # noqa: F401  (registers the Gymnasium ids)
from sb3_gaxnet.common.wrappers import PettingZooJointEnv
from sb3_gaxnet.gaxnet_qmix import QMIX, AttentionPolicy, GAXNetPolicy, GAXNetQMIX, RNNPolicy
from sb3_gaxnet.mpe import register_envs

register_envs()

__version__ = "0.2.0"

__all__ = ["QMIX", "AttentionPolicy", "GAXNetPolicy", "GAXNetQMIX", "PettingZooJointEnv", "RNNPolicy", "__version__"]
