"""RL Zoo integration: this package's algorithms, hyperparameter files and Optuna sampler in rl_zoo3.

rl_zoo3 reads its algorithms from ``rl_zoo3.utils.ALGOS`` and its samplers from
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``; :func:`register_algorithms` adds ours there
(the documented route for third-party algorithms), and :func:`zoo_argv` points ``--conf-file`` at
``zoo_configs/<algo>.yml`` unless the user gave one. ``python -m sb3_gaxnet.train`` and
``python -m sb3_gaxnet.enjoy`` are then rl_zoo3's own commands.
"""

from __future__ import annotations

import ast
import importlib.resources
from pathlib import Path
from typing import Any

import yaml

from sb3_gaxnet.gaxnet_qmix import QMIX, GAXNetQMIX

#: Algorithm names in the Zoo's tables.
ALGORITHMS = {"gaxnet_qmix": GAXNetQMIX, "qmix": QMIX}


def packaged_configs() -> list[str]:
    """The names of the packaged hyperparameter files (``zoo_configs/<name>.yml``)."""
    folder = importlib.resources.files("sb3_gaxnet.zoo_configs")
    return sorted(entry.name[: -len(".yml")] for entry in folder.iterdir() if entry.name.endswith(".yml"))


def config_path(name: str) -> str:
    """The packaged hyperparameter file ``zoo_configs/<name>.yml`` (``name`` with or without ``.yml``)."""
    name = name[: -len(".yml")] if name.endswith(".yml") else name
    path = importlib.resources.files("sb3_gaxnet.zoo_configs") / f"{name}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no packaged hyperparameter file {name!r}; the packaged ones are {packaged_configs()}")
    return str(path)


def resolve_config(conf_file: str) -> str:
    """A ``--conf-file`` value as a path: an existing file as it is, else a packaged file by name
    (``gaxnet_qmix_fast``, ``gaxnet_qmix_fast.yml`` or ``zoo_configs/gaxnet_qmix_fast.yml`` from any folder)."""
    if Path(conf_file).is_file():
        return conf_file
    try:
        return config_path(Path(conf_file).name)
    except FileNotFoundError:
        raise FileNotFoundError(
            f"--conf-file {conf_file!r} is neither a file nor a packaged hyperparameter file; "
            f"the packaged ones are {packaged_configs()}"
        ) from None


def _literal(node: ast.expr) -> Any:
    """A Python literal, where ``dict(key=value, ...)`` of literals counts as one (nested too)."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        if any(keyword.arg is None for keyword in node.keywords):
            raise ValueError("dict(**kwargs) is not supported")
        return {keyword.arg: _literal(keyword.value) for keyword in node.keywords}
    if isinstance(node, ast.List):
        return [_literal(element) for element in node.elts]
    return ast.literal_eval(node)


def parse_policy_kwargs(text: str) -> dict[str, Any]:
    """The Zoo's ``policy_kwargs`` string (``"dict(hidden_dim=64)"`` or ``"{'hidden_dim': 64}"``), parsed
    safely: only literals and ``dict(...)`` of literals, never evaluated as code."""
    try:
        value = _literal(ast.parse(text, mode="eval").body)
    except (SyntaxError, ValueError) as error:
        raise ValueError(
            f"policy_kwargs {text!r} must be dict(...) or a {{...}} of literals (numbers, strings, lists, dicts): {error}"
        ) from None
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs {text!r} must be a dict, got {type(value).__name__}")
    return value


def load_hyperparams(name: str, env_id: str, fallback: str | None = "UAVURLLC-v0") -> dict[str, Any]:
    """The hyperparameters of ``env_id`` in the packaged file ``zoo_configs/<name>.yml`` (falling back to
    the entry ``fallback`` unless it is None), as constructor arguments: ``policy_kwargs`` parsed,
    ``train_freq`` a tuple.

    :raises KeyError: the file has no entry for ``env_id`` (nor ``fallback``)
    """
    with open(config_path(name)) as f:
        table = yaml.safe_load(f)
    entry = table.get(env_id) or (table.get(fallback) if fallback is not None else None)
    if entry is None:
        raise KeyError(f"zoo_configs/{name}.yml has no entry for {env_id!r}; its entries are {sorted(table)}")
    params = dict(entry)
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = parse_policy_kwargs(params["policy_kwargs"])
    if isinstance(params.get("train_freq"), list):
        params["train_freq"] = tuple(params["train_freq"])
    return params


def sample_gaxnet_qmix_params(trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """The Zoo's ``--optimize`` sampler of GAXNetQMIX and QMIX: :func:`sb3_gaxnet.tune.sample_hyperparams`
    (the one search space) with the Zoo's ``n_envs`` (Zoo sampler signature)."""
    from sb3_gaxnet.tune import sample_hyperparams

    arguments, _, _ = constructor_arguments(sample_hyperparams(trial, n_envs=n_envs))
    return arguments


def convert_gaxnet_qmix_params(params: dict[str, Any]) -> dict[str, Any]:
    """A Zoo trial's parameters to constructor arguments (Zoo converter signature, for ``--trial-id``)."""
    import optuna

    return sample_gaxnet_qmix_params(optuna.trial.FixedTrial(params), 0, params["n_envs"], {})


def register_algorithms() -> None:
    """Add the package's algorithms and samplers to rl_zoo3's tables (idempotent)."""
    from rl_zoo3 import hyperparams_opt, utils

    utils.ALGOS.update(ALGORITHMS)
    for name in ALGORITHMS:
        hyperparams_opt.HYPERPARAMS_SAMPLER[name] = sample_gaxnet_qmix_params
        hyperparams_opt.HYPERPARAMS_CONVERTER[name] = convert_gaxnet_qmix_params


def constructor_arguments(params: dict[str, Any]) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """Split Zoo-style hyperparameters into constructor arguments, ``n_envs`` (default 1) and the env's
    ``env_kwargs``; ``n_timesteps`` is dropped and a ``lin_x`` learning rate becomes a linear schedule from x
    to 0 over the run, as the Zoo does."""
    from stable_baselines3.common.utils import LinearSchedule

    params = dict(params)
    params.pop("n_timesteps", None)
    n_envs, env_kwargs = params.pop("n_envs", 1), dict(params.pop("env_kwargs", None) or {})
    rate = params.get("learning_rate")
    if isinstance(rate, str) and rate.startswith("lin_"):
        params["learning_rate"] = LinearSchedule(float(rate[len("lin_") :]), 0.0, 1.0)
    return params, n_envs, env_kwargs


def zoo_argv(argv: list[str]) -> list[str]:
    """``argv`` with ``--conf-file`` resolved by :func:`resolve_config`, or set to ``zoo_configs/<algo>.yml``
    for the package's algorithms if absent."""
    argv = list(argv)
    for i, arg in enumerate(argv):
        if arg in ("-conf", "--conf-file") and i + 1 < len(argv):
            argv[i + 1] = resolve_config(argv[i + 1])
            return argv
        if arg.startswith("--conf-file="):
            argv[i] = "--conf-file=" + resolve_config(arg.split("=", 1)[1])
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
