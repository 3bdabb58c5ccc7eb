from sb3_gaxnet.gaxnet_qmix.gaxnet_qmix import QMIX, VDN, GAXNetQMIX
from sb3_gaxnet.gaxnet_qmix.policies import AttentionPolicy, GAXNetPolicy, RNNPolicy

__all__ = ["QMIX", "VDN", "AttentionPolicy", "GAXNetPolicy", "GAXNetQMIX", "RNNPolicy"]
