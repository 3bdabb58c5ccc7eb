"""Training checkpoints that are data: what a model needs to go on training where it stopped, read without unpickling.

SB3's ``save`` and ``save_replay_buffer`` pickle, so loading their files can run code. A checkpoint here holds only
tensors, numbers, strings and containers of them: it is written with ``torch.save`` and read with
``torch.load(weights_only=True)``, which refuses anything else. It does not hold the model's construction (the
hyperparameters, the env): it goes back into a model built with the same arguments (:func:`restore_checkpoint`).

What it holds: the networks and the optimiser (SB3's ``get_parameters``), ``num_timesteps`` (which the learning-rate
and exploration schedules follow), ``VecNormalize``'s statistics where the model's env has them, the state of the
random generators (Python's, NumPy's, torch's) and what the algorithm adds through its ``training_state`` /
``load_training_state`` methods (:class:`~sb3_gaxnet.GAXNetQMIX`: its replay, counters and reward statistics), plus
any ``extra`` entries of the caller's. Not the episodes in progress: a restored model starts new episodes, so a
continued run is not the same, step for step, as one that was never stopped.
"""

from __future__ import annotations

import copy
import pickle
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.vec_env import VecNormalize

from sb3_gaxnet.common.save_util import atomic_save

#: The checkpoint layout this version writes and reads.
CHECKPOINT_FORMAT = 1


def save_checkpoint(path: str | Path, model, extra: dict[str, Any] | None = None) -> None:
    """Write ``model``'s training state (and ``extra``: tensors, numbers, strings, lists and dicts) to ``path``,
    atomically (a failed save leaves the previous checkpoint intact)."""
    state = {"format": CHECKPOINT_FORMAT, "algorithm": type(model).__name__, "parameters": model.get_parameters()}
    state.update(num_timesteps=int(model.num_timesteps), random=_random_state(), extra=extra or {})
    if hasattr(model, "training_state"):
        state["algorithm_state"] = model.training_state()
    env = model.get_env()
    if isinstance(env, VecNormalize):
        state["normalization"] = {name: _statistics(getattr(env, name)) for name in ("obs_rms", "ret_rms")}
    atomic_save(path, lambda target: th.save(state, target), "pt")


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A checkpoint of :func:`save_checkpoint`, read as data.

    :raises ValueError: the file holds anything but data (it would need unpickling), or another layout
    """
    try:
        state = th.load(path, weights_only=True)
    except pickle.UnpicklingError as error:
        raise ValueError(
            f"{path} is not a checkpoint of data only (torch.load with weights_only=True refused it): {error}"
        ) from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"{path} is not a checkpoint of format {CHECKPOINT_FORMAT} (found {found!r})")
    return state


def restore_checkpoint(model, state: dict[str, Any]) -> dict[str, Any]:
    """Put a :func:`load_checkpoint` state back into ``model`` (built with the arguments of the one saved, on its env);
    returns its ``extra`` entries. Train on with ``model.learn(total - model.num_timesteps, reset_num_timesteps=False)``.

    :raises ValueError: the checkpoint is of another algorithm, or its networks do not fit the model's
    """
    if state["algorithm"] != type(model).__name__:
        raise ValueError(f"the checkpoint is of a {state['algorithm']}, not of a {type(model).__name__}")
    try:
        # a copy: the optimiser would take the state's moment tensors as its own and step them in place
        model.set_parameters(copy.deepcopy(state["parameters"]), exact_match=True, device=model.device)
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"the checkpoint's networks do not fit the model's: {error}") from None
    model.num_timesteps = state["num_timesteps"]
    if hasattr(model, "load_training_state"):
        model.load_training_state(state["algorithm_state"])
    env = model.get_env()
    if isinstance(env, VecNormalize):
        for name, statistics in state["normalization"].items():
            _load_statistics(getattr(env, name), statistics)
    _load_random_state(state["random"])
    return state["extra"]


def _random_state() -> dict[str, Any]:
    name, keys, position, has_gauss, cached = np.random.get_state()
    numpy_state = {"keys": th.from_numpy(keys.astype(np.int64)), "position": position, "gauss": [has_gauss, cached]}
    version, python_state, gauss = random.getstate()
    return {"torch": th.get_rng_state(), "numpy": numpy_state, "python": [version, list(python_state), gauss]}


def _load_random_state(state: dict[str, Any]) -> None:
    th.set_rng_state(state["torch"])
    numpy_state = state["numpy"]
    keys = numpy_state["keys"].numpy().astype(np.uint32)
    np.random.set_state(("MT19937", keys, numpy_state["position"], *numpy_state["gauss"]))
    version, python_state, gauss = state["python"]
    random.setstate((version, tuple(python_state), gauss))


def _statistics(statistics) -> Any:
    """A ``RunningMeanStd`` (or a dict of them, for Dict observations) as tensors."""
    if isinstance(statistics, dict):
        return {key: _statistics(value) for key, value in statistics.items()}
    return {"mean": th.as_tensor(statistics.mean), "var": th.as_tensor(statistics.var), "count": float(statistics.count)}


def _load_statistics(statistics, state: dict[str, Any]) -> None:
    if isinstance(statistics, dict):
        for key, value in statistics.items():
            _load_statistics(value, state[key])
        return
    statistics.mean, statistics.var = state["mean"].numpy().copy(), state["var"].numpy().copy()
    statistics.count = state["count"]
