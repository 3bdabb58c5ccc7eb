"""Where and why finished runs collide: per-slot collisions of greedy episodes, and whether each collision
could have been avoided by one of the two UAVs alone.

Run from the repository root: ``python docs/results/probes/collisions.py RUN_FOLDER [RUN_FOLDER ...]``, e.g.
``benchmark_runs/paper/tuned/gaxnet/seed_10`` (GAXNet or QMIX runs). For 200 greedy episodes (seed 777) it prints

* ``per slot``: collisions per episode in each of the last eight slots;
* ``avoidable``: the fraction of colliding pairs where one of the two UAVs had a move that, with every other
  UAV's move as played, ends within URLLC range of the user and closer than d_i to no UAV;
* ``in range before``: the fraction where both UAVs were within range one slot earlier;
* ``already close``: the fraction where the pair was closer than d_i one slot earlier (a collision that lasts);
* ``Q gap``: for each UAV of a pair that had such a move, its own utility of the move it made minus that of its
  best such move (quartiles): > 0 means the agent valued the colliding move more.
"""

import json
import sys
from pathlib import Path

import numpy as np
import torch as th
from rollouts import greedy_episodes  # this folder

from sb3_gaxnet import GAXNetQMIX
from uav_urllc import UAVURLLCConfig
from uav_urllc.core import ACTION_VECTORS

EPISODES = 200


def collision_events(model: GAXNetQMIX, config: UAVURLLCConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Collisions per slot and episode, ``(T,)``; one row per colliding pair and slot: (avoidable, in range
    before, already close); and the Q gaps of the UAVs that could have avoided it."""
    positions, targets = [], []  # before every slot
    everything = np.arange(EPISODES)

    def record(venv) -> None:
        positions.append(venv.core.positions.copy())
        targets.append((venv.core.target.copy(), venv.core._target_at(everything, venv.core.t + 1)))

    observations, taken = greedy_episodes(model, config, EPISODES, seed=777, before_step=record)
    with th.no_grad():
        q = model.q_net.unroll(observations, taken).numpy()  # (E, T + 1, N, A)
    taken = taken.numpy()  # (E, T, N)
    moves = ACTION_VECTORS * config.uav_step
    per_slot, events, gaps = np.zeros(config.episode_length), [], []
    for t, (before, (target_before, target_after)) in enumerate(zip(positions, targets)):
        after = np.clip(before + moves[taken[:, t]], 0.0, config.grid_size)
        pairs = np.linalg.norm(after[:, :, None] - after[:, None], axis=-1)
        for e, n, m in zip(*np.nonzero(np.triu(pairs < config.collision_distance, k=1))):
            per_slot[t] += 1
            avoidable = False
            for k in (n, m):
                options = np.clip(before[e, k] + moves, 0.0, config.grid_size)  # (8, 2)
                others = np.delete(after[e], k, axis=0)
                apart = (np.linalg.norm(options[:, None] - others, axis=-1) >= config.collision_distance).all(-1)
                safe = apart & (np.linalg.norm(options - target_after[e], axis=-1) < config.urllc_range)
                if safe.any():
                    avoidable = True
                    gaps.append(q[e, t, k, taken[e, t, k]] - q[e, t, k][safe].max())
            in_range_before = all(np.linalg.norm(before[e, k] - target_before[e]) < config.urllc_range for k in (n, m))
            close = np.linalg.norm(before[e, n] - before[e, m]) < config.collision_distance
            events.append((avoidable, in_range_before, close))
    return per_slot / EPISODES, np.array(events, dtype=float).reshape(-1, 3), np.array(gaps)


if __name__ == "__main__":
    th.set_num_threads(1)
    for folder in map(Path, sys.argv[1:]):
        env_kwargs = json.loads((folder / "config.json").read_text())["hyperparams"].get("env_kwargs") or {}
        model = GAXNetQMIX.load(folder / "model.zip", device="cpu")
        per_slot, events, gaps = collision_events(model, UAVURLLCConfig(**env_kwargs))
        print(f"{folder}: {per_slot.sum():.3f} collisions / episode; per slot 12-19 {np.round(per_slot[12:], 3)}")
        if len(events):
            avoidable, in_range, close = events.mean(axis=0)
            print(f"  avoidable {avoidable:.2f}, in range before {in_range:.2f}, already close {close:.2f}")
        if len(gaps):
            print(f"  Q gap (quartiles) {np.round(np.quantile(gaps, [0.25, 0.5, 0.75]), 3)}")
