"""``python -m sb3_gaxnet.train``: rl_zoo3's ``train`` with this package's algorithms.

Every Zoo flag works (``--algo gaxnet_qmix --env UAVURLLC-v0 -n 20000 -f logs --seed 0
--eval-freq 2000 -P --tensorboard-log tb --optimize ...``); hyperparameters come from
``zoo_configs/<algo>.yml`` unless ``--conf-file`` says otherwise. At the end it prints where the
Zoo saved the model and its config.
"""

from __future__ import annotations

import argparse
import os
import sys

from sb3_gaxnet.zoo import register_algorithms, zoo_argv


def main() -> None:
    register_algorithms()
    from rl_zoo3.train import train
    from rl_zoo3.utils import get_latest_run_id

    sys.argv = zoo_argv(sys.argv)
    train()
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("-f", "--log-folder", default="logs")
    parser.add_argument("-optimize", "--optimize-hyperparameters", action="store_true")
    known, _ = parser.parse_known_args(sys.argv[1:])
    if not known.optimize_hyperparameters:
        folder = os.path.join(known.log_folder, known.algo)
        run = os.path.join(folder, f"{known.env}_{get_latest_run_id(folder, known.env)}")
        print(f"Results in {run}: the model {known.env}.zip, its config in {known.env}/config.yml, monitor files")


if __name__ == "__main__":
    main()
