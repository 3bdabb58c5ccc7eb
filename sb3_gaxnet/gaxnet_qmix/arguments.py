"""The arguments of :class:`~sb3_gaxnet.GAXNetQMIX`: their checks, and what a name or a position stands for."""

from __future__ import annotations

import json
import math
import os
import pathlib
import zipfile
from typing import Any

from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
from stable_baselines3.common.utils import LinearSchedule

from sb3_gaxnet.common.buffers import REPLAY_BUFFERS, EpisodeReplayBuffer
from sb3_gaxnet.common.mixers import MIXERS


def check_arguments(**arguments: Any) -> None:
    """Reject values outside the ranges the learning rule is defined for (each error names the value)."""
    ranges = {
        "gamma": (0.0, 1.0, False),  # (low, high, low included)
        "tau": (0.0, 1.0, False),
        "td_lambda": (0.0, 1.0, True),
        "exploration_initial_eps": (0.0, 1.0, True),
        "exploration_final_eps": (0.0, 1.0, True),
        "exploration_fraction": (0.0, 1.0, True),
        "agent_td_coef": (0.0, math.inf, True),
        "max_grad_norm": (0.0, math.inf, False),
    }
    for name, (low, high, closed) in ranges.items():
        value = arguments[name]
        inside = isinstance(value, (int, float)) and (low <= value if closed else low < value) and value <= high
        if not inside or not math.isfinite(value):
            interval = f"{'[' if closed else '('}{low:g}, {high:g}{')' if high == math.inf else ']'}"
            raise ValueError(f"{name} must be a finite number in {interval}, got {value!r}")
    if not 0.0 <= arguments["advantage_coef"] < 1.0:
        raise ValueError(f"advantage_coef must be in [0, 1), got {arguments['advantage_coef']!r}")
    steps = arguments["gradient_steps"]
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps == 0 or steps < -1):
        raise ValueError(
            f"gradient_steps must be >= 1, -1 for as many as environment steps, or None for two per episode, got {steps!r}"
        )
    frequency = arguments["train_freq"]
    frequency = frequency[0] if isinstance(frequency, tuple) else frequency
    if not isinstance(frequency, int) or frequency < 1:
        raise ValueError(f"train_freq must collect >= 1 step or episode between trainings, got {arguments['train_freq']!r}")
    if arguments["target_update_interval"] < 1:
        raise ValueError(f"target_update_interval must be >= 1 episode, got {arguments['target_update_interval']}")
    batch_size, buffer_size = arguments["batch_size"], arguments["buffer_size"]
    if batch_size < 1 or buffer_size < batch_size:
        raise ValueError(f"need 1 <= batch_size <= buffer_size (in episodes), got {batch_size} and {buffer_size}")
    for name in ("exploration_steps", "huber_delta"):  # optional positive numbers
        value = arguments[name]
        if value is not None and (not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0):
            raise ValueError(f"{name} must be None or a finite number > 0, got {value!r}")
    if arguments["mixer"] not in MIXERS:
        raise ValueError(f"mixer must be one of {MIXERS}, got {arguments['mixer']!r}")


#: The default learning rate: 2e-3 falling linearly to 0 over the run (the Zoo's ``lin_2e-3``).
DEFAULT_LEARNING_RATE = LinearSchedule(2e-3, 0.0, 1.0)
#: ``gradient_steps=None``: updates per episode collected (the recommended rule's 16 per rollout of 8 envs).
UPDATES_PER_EPISODE = 2


def default_gradient_steps(train_freq: TrainFreq, n_envs: int, episode_steps: int | None) -> int:
    """The gradient steps of ``gradient_steps=None``: :data:`UPDATES_PER_EPISODE` per episode collected in a rollout
    (``train_freq`` episodes in each of ``n_envs`` envs, or ``train_freq`` steps of each env, an episode counting
    ``episode_steps`` of them), at least one."""
    episodes = train_freq.frequency * n_envs
    if train_freq.unit == TrainFrequencyUnit.STEP:
        episodes /= episode_steps or 1
    return max(1, round(UPDATES_PER_EPISODE * episodes))


def replay_buffer_class_of(name_or_class: str | type[EpisodeReplayBuffer] | None) -> type[EpisodeReplayBuffer]:
    """The replay buffer class ``replay_buffer_class`` names (a :data:`~sb3_gaxnet.common.buffers.REPLAY_BUFFERS`
    name or an :class:`~sb3_gaxnet.common.buffers.EpisodeReplayBuffer` subclass; None: uniform replay)."""
    if name_or_class is None:
        return EpisodeReplayBuffer
    if isinstance(name_or_class, str):
        if name_or_class not in REPLAY_BUFFERS:
            raise ValueError(f"unknown replay_buffer_class {name_or_class!r}; the known ones are {sorted(REPLAY_BUFFERS)}")
        return REPLAY_BUFFERS[name_or_class]
    if isinstance(name_or_class, type) and issubclass(name_or_class, EpisodeReplayBuffer):
        return name_or_class
    raise ValueError(
        f"replay_buffer_class must be an EpisodeReplayBuffer class or one of {sorted(REPLAY_BUFFERS)}, got {name_or_class!r}"
    )


def split_policy_and_env(policy: Any, env: Any, aliases: dict[str, type[BasePolicy]], default: str) -> tuple[Any, Any]:
    """Allow the env as the only positional argument: a first argument that is not a policy alias or class is
    the env when ``env`` is not given (the policy is then ``default``)."""
    if policy is None:
        return default, env
    if (isinstance(policy, str) and policy in aliases) or (isinstance(policy, type) and issubclass(policy, BasePolicy)):
        return policy, env
    if env is None:
        if isinstance(policy, str) and policy.endswith("Policy"):
            raise ValueError(f"unknown policy {policy!r}; choose one of {sorted(aliases)} or a policy class")
        return default, policy
    raise ValueError(f"policy must be one of {sorted(aliases)} or a policy class, got {policy!r}")


def check_saved_algorithm(path: Any, algorithm: str) -> None:
    """Raise a clear error when the zip at ``path`` holds a model of another algorithm (file-likes are not checked)."""
    if not isinstance(path, (str, os.PathLike)):
        return
    file = pathlib.Path(path)
    if not file.exists() and file.with_suffix(".zip").exists():
        file = file.with_suffix(".zip")
    try:
        with zipfile.ZipFile(file) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError):
        return  # SB3's loader reports missing or unreadable files
    if "mixer" not in data:
        source = data.get("policy_class", {}).get("__module__", "an unknown module")
        raise ValueError(f"{path} holds a model of another algorithm (its policy is from {source}), not a {algorithm} model")
