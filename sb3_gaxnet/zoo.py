"""RL Zoo integration: this package's algorithms, hyperparameter files and Optuna sampler in rl_zoo3.

rl_zoo3 reads its algorithms from ``rl_zoo3.utils.ALGOS`` and its samplers from
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``; :func:`register_algorithms` adds ours there
(the documented route for third-party algorithms), and :func:`zoo_argv` points ``--conf-file`` at
``zoo_configs/<algo>.yml`` unless the user gave one. ``python -m sb3_gaxnet.train`` and
``python -m sb3_gaxnet.enjoy`` are then rl_zoo3's own commands.
"""

from __future__ import annotations

import importlib.resources
from typing import Any

from sb3_gaxnet.gaxnet_qmix import QMIX, GAXNetQMIX

#: Algorithm names in the Zoo's tables.
ALGORITHMS = {"gaxnet_qmix": GAXNetQMIX, "qmix": QMIX}


def config_path(algo: str) -> str:
    """The packaged hyperparameter file of ``algo`` (``zoo_configs/<algo>.yml``)."""
    path = importlib.resources.files("sb3_gaxnet.zoo_configs") / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no hyperparameter file for algo {algo!r} in zoo_configs/")
    return str(path)


def sample_gaxnet_qmix_params(trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space of GAXNetQMIX and QMIX (Zoo sampler signature)."""
    params = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [16, 32, 64]),
        "td_lambda": trial.suggest_categorical("td_lambda", [0.0, 0.4, 0.6, 0.8]),
        "target_update_interval": trial.suggest_categorical("target_update_interval", [10, 20, 50, 200]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
        "exploration_initial_eps": trial.suggest_categorical("exploration_initial_eps", [0.3, 0.6, 1.0]),
        "exploration_fraction": trial.suggest_categorical("exploration_fraction", [0.05, 0.1, 0.2]),
        "hidden_dim": trial.suggest_categorical("hidden_dim", [32, 64]),
    }
    return convert_gaxnet_qmix_params(params)


def convert_gaxnet_qmix_params(params: dict[str, Any]) -> dict[str, Any]:
    """Trial parameters to constructor arguments (Zoo converter signature)."""
    params = dict(params)
    hidden_dim = params.pop("hidden_dim", None)
    if hidden_dim is not None:
        params["policy_kwargs"] = {"hidden_dim": hidden_dim}
    return params


def register_algorithms() -> None:
    """Add the package's algorithms and samplers to rl_zoo3's tables (idempotent)."""
    from rl_zoo3 import hyperparams_opt, utils

    utils.ALGOS.update(ALGORITHMS)
    for name in ALGORITHMS:
        hyperparams_opt.HYPERPARAMS_SAMPLER[name] = sample_gaxnet_qmix_params
        hyperparams_opt.HYPERPARAMS_CONVERTER[name] = convert_gaxnet_qmix_params


def zoo_argv(argv: list[str]) -> list[str]:
    """``argv`` with ``--conf-file zoo_configs/<algo>.yml`` added for the package's algorithms if absent."""
    if any(arg in ("-conf", "--conf-file") or arg.startswith("--conf-file=") for arg in argv):
        return argv
    algo = None
    for i, arg in enumerate(argv):
        if arg == "--algo" and i + 1 < len(argv):
            algo = argv[i + 1]
        elif arg.startswith("--algo="):
            algo = arg.split("=", 1)[1]
    if algo in ALGORITHMS:
        return [*argv, "--conf-file", config_path(algo)]
    return argv
