"""RL Zoo integration: this package's algorithms, hyperparameter files and Optuna sampler in rl_zoo3.

rl_zoo3 reads its algorithms from ``rl_zoo3.utils.ALGOS`` and its samplers from
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``; :func:`register_algorithms` adds ours there
(the documented route for third-party algorithms), and :func:`zoo_argv` points ``--conf-file`` at
``zoo_configs/<algo>.yml`` unless the user gave one. ``python -m sb3_gaxnet.train`` and
``python -m sb3_gaxnet.enjoy`` are then rl_zoo3's own commands, made safe: rl_zoo3 evaluates some
hyperparameter strings as Python (:data:`EVALUATED_KEYS`, ``replay_buffer_class``, the values of
``--hyperparams`` and ``--env-kwargs``) and imports the classes others name (:data:`IMPORTED_KEYS`);
these commands parse every such value as data first (:func:`parse_entry`, :func:`zoo_hyperparams`,
:class:`LiteralStoreDict`) and refuse the rest with a :class:`ZooConfigError`.
"""

from __future__ import annotations

import argparse
import ast
import importlib.resources
from pathlib import Path
from typing import Any

import yaml

from sb3_gaxnet.common.buffers import REPLAY_BUFFERS
from sb3_gaxnet.gaxnet_qmix import QMIX, VDN, GAXNetQMIX
from sb3_gaxnet.search_spaces import sample_hyperparams

#: Algorithm names in the Zoo's tables.
ALGORITHMS = {"gaxnet_qmix": GAXNetQMIX, "qmix": QMIX, "vdn": VDN}
#: The policies an algorithm's hyperparameter files may name: an entry with another is for another algorithm.
POLICIES = {"gaxnet_qmix": ("GAXNetPolicy", "AttentionPolicy"), "qmix": ("RNNPolicy",), "vdn": ("RNNPolicy",)}
#: The packaged file of an algorithm without one of its own (VDN: QMIX's entries, with the sum as mixer).
DEFAULT_CONFIGS = {"vdn": "qmix"}
#: Hyperparameters an algorithm fixes, whatever its file says.
FIXED_HYPERPARAMS = {"vdn": {"mixer": "vdn"}}
#: The packaged files of the PPO learners: (learner, ``--hparams``) of ``python -m sb3_gaxnet.reproduce``, which
#: trains them on the per-agent env of :func:`sb3_gaxnet.ps_ppo.make_ps_ppo_env` (the Zoo would build the joint env).
PER_AGENT_CONFIGS = {
    "ppo": ("ps_ppo", "paper"),
    "ppo_tuned": ("ps_ppo", "tuned"),
    "mappo": ("mappo", "paper"),
    "mappo_tuned": ("mappo", "tuned"),
}
#: Zoo keys whose strings rl_zoo3 evaluates as Python: here they are parsed as literal dicts.
EVALUATED_KEYS = ("policy_kwargs", "replay_buffer_kwargs", "normalize", "monitor_kwargs")
#: Zoo keys naming classes that rl_zoo3 imports and calls: refused (so is a dotted ``policy``).
IMPORTED_KEYS = ("env_wrapper", "vec_env_wrapper", "callback")


class ZooConfigError(ValueError):
    """A hyperparameter file, command-line value or run folder that the package will not evaluate or import."""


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
    if isinstance(node, ast.Dict) and None not in node.keys:
        return {_literal(key): _literal(value) for key, value in zip(node.keys, node.values, strict=True)}
    if isinstance(node, ast.List):
        return [_literal(element) for element in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_literal(element) for element in node.elts)
    return ast.literal_eval(node)


def parse_literal(key: str, text: str) -> Any:
    """The Zoo's value string ``text`` of ``key`` as data: a Python literal, where ``dict(...)`` of literals counts as
    one; never evaluated as code.

    :raises ZooConfigError: ``text`` is anything else
    """
    try:
        return _literal(ast.parse(text.strip(), mode="eval").body)
    except (SyntaxError, ValueError) as error:
        raise ZooConfigError(
            f"{key} {text!r} must be a literal (numbers, strings, lists, dicts, or dict(...) of them), not code: {error}"
        ) from None


def parse_kwargs(key: str, text: str) -> dict[str, Any]:
    """The Zoo's keyword-argument string ``text`` of ``key`` (``"dict(hidden_dim=64)"`` or ``"{'hidden_dim': 64}"``)
    as a dict (:func:`parse_literal`)."""
    value = parse_literal(key, text)
    if not isinstance(value, dict):
        raise ZooConfigError(f"{key} {text!r} must be a dict, got {type(value).__name__}")
    return value


def parse_policy_kwargs(text: str) -> dict[str, Any]:
    """The Zoo's ``policy_kwargs`` string as a dict (:func:`parse_kwargs`)."""
    return parse_kwargs("policy_kwargs", text)


def parse_entry(hyperparams: dict[str, Any], source: str) -> dict[str, Any]:
    """A Zoo entry (or a run folder's saved one) as data: the strings of :data:`EVALUATED_KEYS` parsed as dicts.

    :param source: where the entry comes from (a file, the command line), for the errors
    :raises ZooConfigError: a string that is not a literal dict, a key of :data:`IMPORTED_KEYS` or a dotted ``policy``
    """
    imported = [key for key in IMPORTED_KEYS if key in hyperparams]
    if "." in str(hyperparams.get("policy", "")):
        imported.append("policy")
    if imported:
        raise ZooConfigError(
            f"{source}: {imported[0]}={hyperparams[imported[0]]!r} names a class to import, which the package's commands "
            "never do (name a policy by its alias; rl_zoo3's own python -m rl_zoo3.train imports them, for files you trust)"
        )
    params = dict(hyperparams)
    try:
        for key in EVALUATED_KEYS:
            if isinstance(params.get(key), str):
                params[key] = parse_kwargs(key, params[key])
    except ZooConfigError as error:
        raise ZooConfigError(f"{source}: {error}") from None
    return params


def zoo_hyperparams(hyperparams: dict[str, Any], source: str) -> dict[str, Any]:
    """A Zoo entry ready for rl_zoo3's ``ExperimentManager``, which then evaluates nothing: :func:`parse_entry`, and
    ``replay_buffer_class`` resolved among the package's buffers (:data:`sb3_gaxnet.common.buffers.REPLAY_BUFFERS`).

    :raises ZooConfigError: as :func:`parse_entry`, or ``replay_buffer_class`` is none of those buffers
    """
    params = parse_entry(hyperparams, source)
    if "replay_buffer_class" in params:
        name = params["replay_buffer_class"]
        if name not in REPLAY_BUFFERS:
            raise ZooConfigError(
                f"{source}: replay_buffer_class {name!r} must be one of the package's replay buffers {sorted(REPLAY_BUFFERS)}"
            )
        params["replay_buffer_class"] = REPLAY_BUFFERS[name]
    return params


def refuse_per_agent(config: str) -> None:
    """Refuse ``config`` if it is one of the PPO learners' packaged files (:data:`PER_AGENT_CONFIGS`), with the command
    that trains it.

    :raises ZooConfigError: it is
    """
    name = Path(config).stem
    if name in PER_AGENT_CONFIGS and Path(config).resolve() == Path(config_path(name)).resolve():
        learner, hparams = PER_AGENT_CONFIGS[name]
        raise ZooConfigError(
            f"{config} holds {learner}'s hyperparameters for the per-agent env of sb3_gaxnet.ps_ppo.make_ps_ppo_env, "
            f"which the RL Zoo's train cannot build; train them with python -m sb3_gaxnet.reproduce --learners {learner} "
            f"--hparams {hparams} (or examples/ps_ppo_baseline.py)"
        )


def check_entry(algo: str, config: str, hyperparams: dict[str, Any]) -> None:
    """Refuse to train ``algo`` on an entry of the hyperparameter file ``config`` meant for another algorithm: one of
    the PPO learners' packaged files (:func:`refuse_per_agent`), or an entry whose ``policy`` is not one of ``algo``'s
    (:data:`POLICIES`).

    :raises ZooConfigError: naming the algorithm the entry is for
    """
    refuse_per_agent(config)
    policy = hyperparams.get("policy")
    if algo in POLICIES and policy is not None and policy not in POLICIES[algo]:
        owners = [other for other, policies in POLICIES.items() if policy in policies]
        raise ZooConfigError(
            f"--algo {algo} trains {' or '.join(POLICIES[algo])}, but {config} sets policy {policy!r}: its entries are for "
            + (f"--algo {' or '.join(owners)}" if owners else "another algorithm")
        )


class LiteralStoreDict(argparse.Action):
    """rl_zoo3's ``StoreDict`` (``--hyperparams``, ``--env-kwargs``: ``key:value`` pairs), with each value parsed as
    a literal (:func:`parse_literal`) where the Zoo's evaluates it as Python."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        pairs = {}
        for pair in values:
            key, _, text = pair.partition(":")
            try:
                pairs[key] = parse_literal(f"{option_string} {key}", text)
            except ZooConfigError as error:
                raise argparse.ArgumentError(self, str(error)) from None
        setattr(namespace, self.dest, pairs)


def load_hyperparams(name: str, env_id: str, fallback: str | None = "UAVURLLC-v0") -> dict[str, Any]:
    """The entry of ``env_id`` in the packaged file ``zoo_configs/<name>.yml`` (falling back to the entry
    ``fallback`` unless it is None), as data (:func:`parse_entry`: ``policy_kwargs`` a dict) with ``train_freq`` a
    tuple. These are still Zoo keys (``n_timesteps``, ``n_envs``, ``env_kwargs``, ``lin_`` learning rates):
    :func:`constructor_arguments` splits them, :func:`make_model` builds the model.

    :raises KeyError: the file has no entry for ``env_id`` (nor ``fallback``)
    """
    with open(config_path(name)) as f:
        table = yaml.safe_load(f)
    entry = table.get(env_id) or (table.get(fallback) if fallback is not None else None)
    if entry is None:
        raise KeyError(f"zoo_configs/{name}.yml has no entry for {env_id!r}; its entries are {sorted(table)}")
    params = parse_entry(entry, f"zoo_configs/{name}.yml")
    if isinstance(params.get("train_freq"), list):
        params["train_freq"] = tuple(params["train_freq"])
    return params


def algorithm_of(name: str) -> str:
    """The algorithm of the packaged hyperparameter file ``name``: its name without ``_fast``, ``_tuned`` or
    ``_defaults``."""
    algo = name.removesuffix("_fast").removesuffix("_tuned").removesuffix("_defaults")
    if algo not in ALGORITHMS:
        refuse_per_agent(config_path(name))
        raise ZooConfigError(f"zoo_configs/{name}.yml is for none of the algorithms {sorted(ALGORITHMS)}; pass algo")
    return algo


def make_model(name: str, env_id: str = "UAVURLLC-v0", seed: int | None = None, algo: str | None = None, **kwargs: Any):
    """The model the packaged hyperparameter file ``zoo_configs/<name>.yml`` describes for ``env_id``, untrained:
    the entry's algorithm and constructor arguments, on ``n_envs`` environments with the entry's ``env_kwargs``
    (the task's batched ``VecEnv`` for its ids, else ``gym.make`` environments in a ``DummyVecEnv``), seeded.
    Train it for the entry's budget with ``model.learn(int(load_hyperparams(name, env_id)["n_timesteps"]))``.

    :param algo: a name of :data:`ALGORITHMS` (default: the file's, :func:`algorithm_of`)
    :param kwargs: constructor arguments replacing the entry's (``verbose``, ``device``, ``tensorboard_log``, ...)
    :raises ZooConfigError: the file is for another algorithm than ``algo`` (:func:`check_entry`)
    """
    from stable_baselines3.common.env_util import make_vec_env

    from uav_urllc import JOINT_ENV_IDS, make_uav_vec_env

    algo = algo or algorithm_of(name)
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {sorted(ALGORITHMS)}, got {algo!r}")
    params = load_hyperparams(name, env_id)
    check_entry(algo, config_path(name), params)
    arguments, n_envs, env_kwargs = constructor_arguments({**params, **FIXED_HYPERPARAMS.get(algo, {})})
    if env_id in JOINT_ENV_IDS:
        env = make_uav_vec_env(n_envs, seed=seed, **{**JOINT_ENV_IDS[env_id], **env_kwargs})
    else:
        env = make_vec_env(env_id, n_envs, seed=seed, env_kwargs=env_kwargs)
    return ALGORITHMS[algo](env=env, seed=seed, **{**arguments, **kwargs})


def sample_gaxnet_qmix_params(trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """The Zoo's ``--optimize`` sampler of the package's algorithms: :func:`sb3_gaxnet.search_spaces.sample_hyperparams`
    (the one search space) with the Zoo's ``n_envs`` (Zoo sampler signature)."""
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
    """``argv`` with ``--conf-file`` resolved by :func:`resolve_config`, or set to the packaged file of the
    package's algorithms if absent (``zoo_configs/<algo>.yml``, or :data:`DEFAULT_CONFIGS`)."""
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
        return [*argv, "--conf-file", config_path(DEFAULT_CONFIGS.get(algo, algo))]
    return argv
