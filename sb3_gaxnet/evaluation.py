"""The paper's evaluation (its section IV), for any policy with SB3's ``predict``.

:func:`evaluate` runs a model, a policy, :class:`uav_urllc.GreedyChasePolicy`,
:class:`RandomPolicy` or :class:`sb3_gaxnet.ps_ppo.SharedPolicyActor` on a batch of seeded
``UAVURLLC-v0`` episodes and records, per slot, the URLLC metrics of the served user
(``docs/task.rst``, section Info keys), positions, collisions and, for attention policies, the
attention weights w and the exchanged semantic representations wbar.

Latency is ``inf`` in slots where no number of channel uses up to the cap (1 ms by default)
meets the target error rate. Summaries never average ``inf``: they report the fraction of
infeasible slots, the mean over feasible slots, and the mean with ``inf`` replaced by the cap.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from sb3_gaxnet.gaxnet_qmix import GAXNetQMIX
from sb3_gaxnet.gaxnet_qmix.policies import MultiAgentQPolicy
from uav_urllc import UAVURLLCConfig, UAVURLLCCore
from uav_urllc.core import ACTION_VECTORS
from uav_urllc.spaces import other_agents


class RandomPolicy:
    """Uniformly random compass moves for every UAV (a reference line), with SB3's ``predict``."""

    def __init__(self, seed: int | None = None, n_actions: int = 8) -> None:
        self.rng = np.random.default_rng(seed)
        self.n_actions = n_actions

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        return self.rng.integers(0, self.n_actions, np.asarray(observation["own"]).shape[:-1]), None


@dataclasses.dataclass
class EvaluationResult:
    """Per-episode and per-slot records of :func:`evaluate` (E episodes, T slots, N UAVs)."""

    config: UAVURLLCConfig
    returns: np.ndarray  # (E,) team return
    collisions: np.ndarray  # (E, T) colliding pairs per slot
    n_in_range: np.ndarray  # (E, T) UAVs within URLLC range of the user
    latency_s: np.ndarray  # (E, T) latency of the served user, inf where infeasible
    log10_error_rate: np.ndarray  # (E, T) at the latency budget
    latency_ok: np.ndarray  # (E, T)
    reliability_ok: np.ndarray  # (E, T)
    positions: np.ndarray  # (E, T+1, N, 2)
    target: np.ndarray  # (E, T+1, 2)
    observable: np.ndarray  # (E, T+1, N, N-1) e^{n,m} at the slot's start
    attention: np.ndarray | None = None  # (E, T, N, N-1) w, if the policy has attention
    sr: np.ndarray | None = None  # (E, T, N, N-1) wbar (equal to w without exchange)

    @property
    def first_arrival(self) -> np.ndarray:
        """(E,) index of the first slot in which some UAV is in range (T if never)."""
        served = self.n_in_range > 0
        return np.where(served.any(axis=1), served.argmax(axis=1), served.shape[1])

    @property
    def agent_in_range(self) -> np.ndarray:
        """(E, T, N) whether UAV n is within the URLLC range d_c of the user after slot t."""
        distance = np.linalg.norm(self.positions[:, 1:] - self.target[:, 1:, None, :], axis=-1)
        return distance < self.config.urllc_range

    @property
    def agent_arrival(self) -> np.ndarray:
        """(E, N) index of the first slot after which UAV n is within the URLLC range d_c (T if never):
        where each UAV's approach ends, the number to compare with the greedy chase's."""
        inside = self.agent_in_range
        return np.where(inside.any(axis=1), inside.argmax(axis=1), inside.shape[1])

    @property
    def approach_detour(self) -> np.ndarray:
        """(E, N) metres UAV n lost before its arrival against the best move of each slot: the sum over
        its slots before :attr:`agent_arrival` of its distance to the user after the slot minus the least
        distance any of the 8 moves would have left (the user's next position known). 0 for a UAV that
        always flew the greedy line; a slot pressed against a wall costs up to a whole step."""
        cfg = self.config
        start = self.positions[:, :-1]  # (E, T, N, 2)
        moves = np.clip(start[..., None, :] + ACTION_VECTORS * cfg.uav_step, 0.0, cfg.grid_size)  # (E, T, N, 8, 2)
        target = self.target[:, 1:, None, :]
        best = np.linalg.norm(moves - target[..., None, :], axis=-1).min(axis=-1)
        lost = np.linalg.norm(self.positions[:, 1:] - target, axis=-1) - best
        before = np.arange(lost.shape[1])[None, :, None] < self.agent_arrival[:, None, :]
        return (lost * before).sum(axis=1)

    def _slots_out_after_arrival(self) -> np.ndarray:
        """(E, N) slots in which UAV n is out of range after its arrival (it lost the user again)."""
        inside = self.agent_in_range
        after = np.arange(inside.shape[1])[None, :, None] >= self.agent_arrival[:, None, :]
        return (after & ~inside).sum(axis=1)

    def after_arrival(self) -> np.ndarray:
        """(E, T) mask of the slots from the first arrival on."""
        slots = np.arange(self.n_in_range.shape[1])
        return slots[None, :] >= self.first_arrival[:, None]

    def latency_summary(self, mask: np.ndarray | None = None) -> dict[str, float]:
        """Latency over the slots of ``mask`` (default: all), with infeasible slots reported apart."""
        latency = self.latency_s if mask is None else self.latency_s[mask]
        finite = np.isfinite(latency)
        cap = self.config.max_channel_uses / self.config.bandwidth_hz
        return {
            "latency_infeasible_frac": float(1.0 - finite.mean()) if latency.size else float("nan"),
            "latency_mean_feasible_us": float(latency[finite].mean() * 1e6) if finite.any() else float("nan"),
            "latency_mean_capped_us": float(np.minimum(latency, cap).mean() * 1e6) if latency.size else float("nan"),
            "latency_median_us": float(np.median(np.minimum(latency, cap)) * 1e6) if latency.size else float("nan"),
        }

    def summary(self) -> dict[str, float]:
        """Means over episodes (and slots) of the paper's measures."""
        after = self.after_arrival()
        out = {
            "return_mean": float(self.returns.mean()),
            "return_std": float(self.returns.std()),
            "collisions_per_episode": float(self.collisions.sum(axis=1).mean()),
            "time_in_range_frac": float((self.n_in_range > 0).mean()),
            "first_arrival_slot": float(self.first_arrival.mean()),
            "agent_arrival_slot": float(self.agent_arrival.mean()),
            "agent_arrival_slot_last": float(self.agent_arrival.max(axis=1).mean()),
            "agent_slots_out_after_arrival": float(self._slots_out_after_arrival().mean()),
            "approach_detour_m": float(self.approach_detour.mean()),
            "approach_detour_m_worst": float(self.approach_detour.mean(axis=0).max()),
            "latency_ok_frac": float(self.latency_ok.mean()),
            "reliability_ok_frac": float(self.reliability_ok.mean()),
            "reliability_ok_frac_after_arrival": float(self.reliability_ok[after].mean()) if after.any() else float("nan"),
            "latency_ok_frac_after_arrival": float(self.latency_ok[after].mean()) if after.any() else float("nan"),
        }
        out.update(self.latency_summary())
        out.update({f"{key}_after_arrival": value for key, value in self.latency_summary(after).items()})
        if self.attention is not None:
            out.update({f"attention_{k}": v for k, v in attention_symmetry(self.attention, self.observable[:, :-1]).items()})
            out.update({f"sr_{k}": v for k, v in attention_symmetry(self.sr, self.observable[:, :-1]).items()})
        return out


def pairwise_matrix(values: np.ndarray) -> np.ndarray:
    """Per-pair values ``(..., N, N-1)`` (agent n, its j-th other agent) as ``(..., N, N)`` with a zero diagonal."""
    n = values.shape[-2]
    full = np.zeros((*values.shape[:-1], n), dtype=values.dtype)
    full[..., np.arange(n)[:, None], other_agents(n)] = values
    return full


def attention_symmetry(weights: np.ndarray, observable: np.ndarray) -> dict[str, float]:
    """Asymmetry of the attention graph: with A[n, m] the weight n gives m, the MSE of A - A^T over
    observable off-diagonal pairs, and the largest ``|A - A^T|`` there (the paper's measures)."""
    a = pairwise_matrix(np.asarray(weights, dtype=np.float64))
    seen = pairwise_matrix(np.asarray(observable, dtype=np.float64)) > 0
    gap = (a - np.swapaxes(a, -1, -2))[seen]
    if gap.size == 0:
        return {"asymmetry_mse": float("nan"), "asymmetry_max": float("nan"), "observable_pairs": 0}
    return {
        "asymmetry_mse": float((gap**2).mean()),
        "asymmetry_max": float(np.abs(gap).max()),
        "observable_pairs": int(gap.size),
    }


def evaluate(
    model: Any,
    n_episodes: int = 100,
    seed: int = 0,
    deterministic: bool = True,
    config: UAVURLLCConfig | None = None,
    **config_kwargs,
) -> EvaluationResult:
    """Run ``n_episodes`` seeded episodes of the joint UAV task at once and record everything.

    Episode i is the episode of ``gym.make("UAVURLLC-v0").reset(seed=seed + i)``.

    :param model: anything with SB3's ``predict(obs, state, episode_start, deterministic)`` on the
        joint observation (a GAXNetQMIX model, a greedy, random or PS-PPO actor)
    :param n_episodes: episodes, stepped together in one batched core
    :param seed: seed of the first episode
    :param deterministic: greedy actions
    :param config: the task (default: that of ``gym.make("UAVURLLC-v0")``, with or without the time feature as the
        model's observations have it); keyword arguments are config fields
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    policy = model.policy if isinstance(model, GAXNetQMIX) else model
    own = getattr(getattr(policy, "observation_space", None), "spaces", {}).get("own")
    if config is None and "time_feature" not in config_kwargs and own is not None:
        config_kwargs["time_feature"] = own.shape[-1] == UAVURLLCConfig(**config_kwargs).kinematic_dim + 1
    cfg = config.replace(**config_kwargs) if config is not None else UAVURLLCConfig(**config_kwargs)
    core = UAVURLLCCore(cfg, n_episodes)
    core.seed(seed)
    core.reset()
    obs = core.joint_observation()
    recurrent_q = isinstance(policy, MultiAgentQPolicy)  # its attention weights are recorded too
    metric_keys = ("collisions", "n_in_range", "latency_s", "log10_error_rate", "latency_ok", "reliability_ok")
    rec: dict[str, list] = {key: [] for key in (*metric_keys, "attention", "sr")}
    positions, target, observable = [core.positions.copy()], [core.target.copy()], [obs["observable"]]
    returns = np.zeros(n_episodes)
    state, episode_start = None, np.ones(n_episodes, dtype=bool)
    for _ in range(cfg.episode_length):
        if recurrent_q:
            exploration = 0.0 if deterministic else getattr(model, "exploration_rate", 0.0)
            actions, state, extras = policy.act_with_extras(obs, state, episode_start, exploration)
            if "attention" in extras:
                rec["attention"].append(extras["attention"])
                rec["sr"].append(extras["sr"])
        else:
            actions, state = model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        episode_start = np.zeros(n_episodes, dtype=bool)
        rewards, _, metrics = core.step(actions)
        obs = core.joint_observation()
        returns += rewards
        for key in metric_keys:
            rec[key].append(metrics[key])
        positions.append(core.positions.copy())
        target.append(core.target.copy())
        observable.append(obs["observable"])

    def stack(values: list) -> np.ndarray:
        return np.stack(values, axis=1)  # (E, T, ...)

    return EvaluationResult(
        config=cfg,
        returns=returns,
        observable=stack(observable),
        positions=stack(positions),
        target=stack(target),
        attention=stack(rec["attention"]) if rec["attention"] else None,
        sr=stack(rec["sr"]) if rec["sr"] else None,
        **{key: stack(rec[key]) for key in metric_keys},
    )
