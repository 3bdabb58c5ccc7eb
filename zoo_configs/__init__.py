"""RL Zoo hyperparameter files of the package (installed as ``sb3_gaxnet.zoo_configs``)."""
