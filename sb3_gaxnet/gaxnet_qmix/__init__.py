from sb3_gaxnet.gaxnet_qmix.gaxnet_qmix import QMIX, GAXNetQMIX
from sb3_gaxnet.gaxnet_qmix.policies import AttentionPolicy, GAXNetPolicy, RNNPolicy

__all__ = ["QMIX", "AttentionPolicy", "GAXNetPolicy", "GAXNetQMIX", "RNNPolicy"]
