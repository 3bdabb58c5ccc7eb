"""``python -m sb3_gaxnet.train``: rl_zoo3's ``train`` with this package's algorithms.

Every Zoo flag works (``--algo gaxnet_qmix --env UAVURLLC-v0 -n 20000 -f logs --seed 0
--eval-freq 2000 -P --tensorboard-log tb --optimize ...``); hyperparameters come from
``zoo_configs/<algo>.yml`` unless ``--conf-file`` says otherwise.
"""

from __future__ import annotations

import sys

from sb3_gaxnet.zoo import register_algorithms, zoo_argv


def main() -> None:
    register_algorithms()
    from rl_zoo3.train import train

    sys.argv = zoo_argv(sys.argv)
    train()


if __name__ == "__main__":
    main()
