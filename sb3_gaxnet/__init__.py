"""sb3-gaxnet: GAXNet-QMIX for Stable-Baselines3, and the UAV URLLC task of the GAXNet paper.

Importing the package registers the task's Gymnasium ids (``UAVURLLC-v0``, ``UAVURLLCSingle-v0``, ...)
and two standard cooperative tasks as joint envs: MPE's cooperative navigation (``MPESimpleSpread-v4``,
with the ``mpe`` extra) and Level-Based Foraging (``LBF-Foraging-8x8-2p-2f-coop-v3``, the ``lbf`` extra).
"""

import uav_urllc  # noqa: F401  (registers the Gymnasium ids)
from sb3_gaxnet import lbf, mpe
from sb3_gaxnet.common.wrappers import PettingZooJointEnv
from sb3_gaxnet.gaxnet_qmix import QMIX, VDN, AttentionPolicy, GAXNetPolicy, GAXNetQMIX, RNNPolicy
from sb3_gaxnet.population import Population

mpe.register_envs()
lbf.register_envs()

__version__ = "0.2.0"

__all__ = [
    "QMIX",
    "VDN",
    "AttentionPolicy",
    "GAXNetPolicy",
    "GAXNetQMIX",
    "PettingZooJointEnv",
    "Population",
    "RNNPolicy",
    "__version__",
]
