"""Per-UAV diagnosis of finished runs: where each UAV's approach ends, how far it strayed, and, for the value
learners, how much the mixer lets each agent's utility count and how far apart its first-slot Q-values are.

Run from the repository root: ``python docs/results/probes/lazy_agents.py RUN_FOLDER [RUN_FOLDER ...]``, e.g.
``benchmark_runs/paper/tuned/gaxnet/seed_10``. Per UAV n (0 starts at (0, 0), 1 at (L, 0), 2 at (0, L), 3 at (L, L)):

* ``arrival``: the mean slot after which the UAV is first within URLLC range (final evaluation, 100 episodes);
* ``detour``: metres lost before arrival against the best move of each slot (``EvaluationResult.approach_detour``);
* ``mixing weight``: the mean of dQ_tot/dQ_n over 64 replayed episodes of the model's own greedy play (1 for VDN);
* ``Q spread at t=0``: max_a Q_n - min_a Q_n at the first slot, the scale of the action gap the greedy move rests on.
"""

import json
import sys
from pathlib import Path

import numpy as np
import torch as th
from rollouts import greedy_episodes  # this folder

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.reproduce.reports import _final
from uav_urllc import UAVURLLCConfig


def mixer_view(model: GAXNetQMIX, config: UAVURLLCConfig, episodes: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """(dQ_tot/dQ_n averaged over slots and episodes, Q spread at t = 0), per agent, on greedy episodes."""
    observations, taken_actions = greedy_episodes(model, config, episodes, seed=2000)
    with th.no_grad():
        q = model.q_net.unroll(observations, taken_actions)
    taken = q[:, :-1].gather(-1, taken_actions.unsqueeze(-1)).squeeze(-1).requires_grad_(True)
    (weights,) = th.autograd.grad(model.mixer_net(taken, observations["state"][:, :-1]).sum(), taken)
    spread = q[:, 0].max(dim=-1).values - q[:, 0].min(dim=-1).values
    return weights.mean(dim=(0, 1)).numpy(), spread.mean(dim=0).numpy()


for folder in map(Path, sys.argv[1:]):
    config_kwargs = json.loads((folder / "config.json").read_text())["hyperparams"].get("env_kwargs") or {}
    config = UAVURLLCConfig(**config_kwargs)
    result = _final(folder, config)
    print(f"{folder}: return {result.returns.mean():.1f}, collisions {result.collisions.sum(axis=1).mean():.2f}")
    print(f"  arrival        {np.round(result.agent_arrival.mean(axis=0), 2)}")
    print(f"  detour [m]     {np.round(result.approach_detour.mean(axis=0))}")
    try:
        model = GAXNetQMIX.load(folder / "model.zip", device="cpu")
    except (ValueError, KeyError):  # not a GAXNetQMIX model (PS-PPO)
        continue
    weights, spread = mixer_view(model, config)
    print(f"  mixing weight  {np.round(weights, 2)}")
    print(f"  Q spread t=0   {np.round(spread, 2)}")
