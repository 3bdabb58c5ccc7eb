"""Probe: does a count-based novelty bonus (Tang et al. 2017; Bellemare et al. 2016) let QMIX reach LBF's food?

The training reward is LBF's team reward plus ``beta / sqrt(n(s'))``, with ``n`` the number of visits so far of the
next joint state (the food and both players, without the remaining time), counted as the env is stepped; the
greedy evaluations and the food rate are on LBF's own reward. Everything else is the constructors' defaults.

Run from the repository root: ``python docs/results/probes/lbf_count_bonus.py BETA SEED [--budget STEPS]``; it writes
``benchmark_runs_probes/lbf_count_bonus/beta_BETA/seed_SEED/`` (``episodes.csv``: each training episode's LBF return;
``evaluations.csv``: the greedy evaluations, 32 episodes seeded 10 000 ... every 50 000 steps). Not resumable.
"""

import argparse
import csv
import math
import pathlib
from collections import Counter

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_gaxnet import QMIX
from sb3_gaxnet.lbf import FORAGING_ID
from sb3_gaxnet.reproduce.periodic import PeriodicEvaluation
from sb3_gaxnet.tasks import evaluate_returns


class CountBonus(gym.Wrapper):
    """LBF's team reward plus ``beta / sqrt(n(s'))``; each episode's own LBF return goes to ``log`` at its end."""

    def __init__(self, env: gym.Env, beta: float, log: csv.writer) -> None:
        super().__init__(env)
        self.beta, self.log, self.counts, self.extrinsic = beta, log, Counter(), 0.0

    def reset(self, **kwargs):
        self.extrinsic = 0.0
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        key = tuple(np.asarray(observation["own"][0][:-1]).round().astype(int))  # the whole grid, not the time left
        self.counts[key] += 1
        self.extrinsic += float(reward)
        if terminated or truncated:
            self.log.writerow([round(self.extrinsic, 4), len(self.counts)])
        return observation, float(reward) + self.beta / math.sqrt(self.counts[key]), terminated, truncated, info


parser = argparse.ArgumentParser()
parser.add_argument("beta", type=float)
parser.add_argument("seed", type=int)
parser.add_argument("--budget", type=int, default=1_000_000)
args = parser.parse_args()
th.set_num_threads(1)
out = pathlib.Path(f"benchmark_runs_probes/lbf_count_bonus/beta_{args.beta:g}/seed_{args.seed}")
out.mkdir(parents=True, exist_ok=True)
with open(out / "episodes.csv", "w", newline="") as episodes, open(out / "evaluations.csv", "w", newline="") as evaluations:
    episode_log, evaluation_log = csv.writer(episodes), csv.writer(evaluations)
    episode_log.writerow(["lbf_return", "distinct_states"])
    evaluation_log.writerow(["timesteps", "greedy_return"])
    venv = DummyVecEnv([lambda: CountBonus(gym.make(FORAGING_ID), args.beta, episode_log)])
    venv.seed(args.seed)
    model = QMIX(venv, seed=args.seed)

    def evaluate(steps: int) -> None:
        evaluation_log.writerow([steps, evaluate_returns(model, FORAGING_ID, 32, 10_000).mean()])
        evaluations.flush()

    model.learn(args.budget, callback=PeriodicEvaluation(50_000, args.budget, 1, evaluate, at_start=True, unit="steps"))
