"""Quickstart: train GAXNet-QMIX on the UAV URLLC task, save it, load it, evaluate it.

python examples/quickstart.py --episodes 1000
"""

import argparse

from stable_baselines3.common.evaluation import evaluate_policy

from sb3_gaxnet import GAXNetQMIX  # importing sb3_gaxnet registers UAVURLLC-v0
from uav_urllc import make_uav_vec_env

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=500, help="training episodes (the paper: 5000)")
parser.add_argument("--save-path", default="gaxnet_uav")
args = parser.parse_args()

model = GAXNetQMIX("UAVURLLC-v0", seed=0, verbose=0)  # default policy: GAXNetPolicy
model.learn(args.episodes * 20, progress_bar=True)  # 20 slots per episode
model.save(args.save_path)

model = GAXNetQMIX.load(args.save_path)
mean, std = evaluate_policy(model, make_uav_vec_env(n_envs=8, seed=1000), n_eval_episodes=16, deterministic=True)
print(f"GAXNet-QMIX after {args.episodes} episodes: team return {mean:.2f} +/- {std:.2f} (random about 2, greedy about 27)")
