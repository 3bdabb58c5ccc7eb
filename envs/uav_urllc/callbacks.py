"""Training-time URLLC metrics of the task, logged by an SB3 callback under ``rollout/``.

The algorithms know nothing about this task: the joint faces declare
:class:`URLLCMetricsCallback` as their ``episode_metrics_callback`` (a zero-argument factory), and
``GAXNetQMIX`` adds the callback an env declares to the ones the user passes. Any SB3 algorithm
trained on a face of this task can pass it explicitly:
``model.learn(n, callback=URLLCMetricsCallback())``.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

#: Logged name -> what it is, per episode (means over the last ``stats_window_size`` training episodes).
LOGGED = {
    "rollout/ep_collisions_mean": "colliding pair-slots per episode",
    "rollout/ep_in_range_frac": "fraction of slots with the user within URLLC range of some UAV",
    "rollout/ep_latency_ok_frac": "fraction of slots within the latency budget",
    "rollout/ep_reliability_ok_frac": "fraction of slots at the target error rate",
    "rollout/ep_latency_mean_us": "mean latency [us] over the slots where it is finite",
}
#: The per-slot info keys the callback reads (every face puts them in each step's info).
INFO_KEYS = ("collisions", "n_in_range", "latency_ok", "reliability_ok", "latency_s")


class URLLCMetricsCallback(BaseCallback):
    """Per-episode URLLC metrics of the training episodes (the names and meanings are in :data:`LOGGED`).

    Reads ``infos`` and ``dones`` of every step from the algorithm's rollout (an SB3 ``VecEnv``'s
    list of per-environment info dicts); steps whose infos lack the task's keys are skipped, so the
    callback is harmless on another env.

    :param stats_window_size: episodes averaged (default: the model's ``stats_window_size``)
    """

    def __init__(self, stats_window_size: int | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.stats_window_size = stats_window_size
        self._episodes: dict[str, deque] = {}
        self._sums: dict[str, np.ndarray] = {}

    def _init_callback(self) -> None:
        window = self.stats_window_size or getattr(self.model, "_stats_window_size", 100)
        self._episodes = {name: deque(maxlen=window) for name in LOGGED}
        n_envs = self.training_env.num_envs
        self._sums = {key: np.zeros(n_envs) for key in (*INFO_KEYS, "finite_latency", "slots")}

    def _on_step(self) -> bool:
        infos: list[dict[str, Any]] = self.locals["infos"]
        if not infos or any(key not in infos[0] for key in INFO_KEYS):
            return True
        latency = np.array([info["latency_s"] for info in infos], dtype=np.float64)
        finite = np.isfinite(latency)
        step = {
            "collisions": [info["collisions"] for info in infos],
            "n_in_range": [info["n_in_range"] > 0 for info in infos],
            "latency_ok": [info["latency_ok"] for info in infos],
            "reliability_ok": [info["reliability_ok"] for info in infos],
            "latency_s": np.where(finite, latency, 0.0),
            "finite_latency": finite,
            "slots": np.ones(len(infos)),
        }
        for key, value in step.items():
            self._sums[key] += np.asarray(value, dtype=np.float64)
        for i in np.flatnonzero(self.locals["dones"]):
            self._end_episode(i)
        return True

    def _end_episode(self, i: int) -> None:
        sums = {key: value[i] for key, value in self._sums.items()}
        self._episodes["rollout/ep_collisions_mean"].append(sums["collisions"])
        for key in ("n_in_range", "latency_ok", "reliability_ok"):
            name = "rollout/ep_in_range_frac" if key == "n_in_range" else f"rollout/ep_{key}_frac"
            self._episodes[name].append(sums[key] / sums["slots"])
        if sums["finite_latency"] > 0:
            self._episodes["rollout/ep_latency_mean_us"].append(sums["latency_s"] / sums["finite_latency"] * 1e6)
        for value in self._sums.values():
            value[i] = 0.0
        for name, values in self._episodes.items():
            if values:
                self.logger.record(name, float(np.mean(values)))
