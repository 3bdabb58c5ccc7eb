"""sb3-gaxnet: GAXNet-QMIX for Stable-Baselines3, and the UAV URLLC task of the GAXNet paper."""

import uav_urllc  # noqa: F401  (registers the Gymnasium ids)

__version__ = "0.1.0"
