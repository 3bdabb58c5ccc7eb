"""``python -m sb3_gaxnet.train``: rl_zoo3's ``train`` with this package's algorithms.

Every Zoo flag works (``--algo gaxnet_qmix --env UAVURLLC-v0 -n 20000 -f logs --seed 0
--eval-freq 2000 -P --tensorboard-log tb --optimize ...``); hyperparameters come from
``zoo_configs/<algo>.yml`` unless ``--conf-file`` says otherwise. Unlike the Zoo's, the command runs
nothing it reads: the hyperparameter file (YAML only) and the values of ``--hyperparams``,
``--env-kwargs`` and ``--eval-env-kwargs`` are parsed as data (:mod:`sb3_gaxnet.zoo`), and a file
whose entries are for another algorithm than ``--algo`` is refused. At the end it prints where the
Zoo saved the model and its config.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

import rl_zoo3.train
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import get_latest_run_id

from sb3_gaxnet.zoo import (
    FIXED_HYPERPARAMS,
    LiteralStoreDict,
    ZooConfigError,
    check_entry,
    register_algorithms,
    zoo_argv,
    zoo_hyperparams,
)


class DataExperimentManager(ExperimentManager):
    """rl_zoo3's ``ExperimentManager``, reading the hyperparameters as data: from a YAML file only (the Zoo's would
    run a ``.py`` file or import a module), with the algorithm's fixed settings (:data:`~sb3_gaxnet.zoo.FIXED_HYPERPARAMS`),
    the entry checked against ``--algo`` (:func:`~sb3_gaxnet.zoo.check_entry`) and parsed
    (:func:`~sb3_gaxnet.zoo.zoo_hyperparams`) before the Zoo evaluates any of it. The saved ``config.yml`` keeps the
    file's strings. Without ``--eval-env-kwargs`` the evaluation env is built with the same ``env_kwargs`` as the
    training env, the file's included (rl_zoo3 2.x applies only those of the command line to it, so an entry's
    ``env_kwargs: {time_feature: false}`` trained on one observation and evaluated on another)."""

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        if not self.config.endswith((".yml", ".yaml")):
            raise ZooConfigError(f"--conf-file {self.config!r} must be a YAML file: the package runs no Python configuration")
        self.custom_hyperparams = {**(self.custom_hyperparams or {}), **FIXED_HYPERPARAMS.get(self.algo, {})}
        hyperparams, saved_hyperparams = super().read_hyperparameters()
        check_entry(self.algo, self.config, hyperparams)
        return zoo_hyperparams(hyperparams, self.config), saved_hyperparams

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False):
        if eval_env and self.args.eval_env_kwargs is None:
            self.eval_env_kwargs = self.env_kwargs
        return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)


def main(argv: list[str] | None = None) -> None:
    """Run the Zoo's ``train`` on ``argv`` (default: the command line)."""
    register_algorithms()
    rl_zoo3.train.ExperimentManager = DataExperimentManager
    rl_zoo3.train.StoreDict = LiteralStoreDict
    sys.argv = zoo_argv([sys.argv[0], *(sys.argv[1:] if argv is None else argv)])
    try:
        rl_zoo3.train.train()
    except ZooConfigError as error:
        raise SystemExit(f"python -m sb3_gaxnet.train: {error}") from None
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
