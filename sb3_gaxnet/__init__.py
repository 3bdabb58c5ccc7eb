"""sb3-gaxnet: GAXNet-QMIX for Stable-Baselines3, and the UAV URLLC task of the GAXNet paper.

Importing the package registers the task's Gymnasium ids (``UAVURLLC-v0``, ``UAVURLLCSingle-v0``, ...).
"""

import uav_urllc  # noqa: F401  (registers the Gymnasium ids)
from sb3_gaxnet.common.wrappers import PettingZooJointEnv
from sb3_gaxnet.gaxnet_qmix import QMIX, AttentionPolicy, GAXNetPolicy, GAXNetQMIX, RNNPolicy

__version__ = "0.2.0"

__all__ = ["QMIX", "AttentionPolicy", "GAXNetPolicy", "GAXNetQMIX", "PettingZooJointEnv", "RNNPolicy", "__version__"]
