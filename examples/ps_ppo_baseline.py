"""Parameter-sharing PPO on the UAV URLLC task: one SB3 PPO policy shared by the 4 UAVs.

Trains on SuperSuit's per-agent view of the PettingZoo env (each UAV is one SB3 env entry), then
evaluates on the joint env like any other learner of the package.

    python examples/ps_ppo_baseline.py --timesteps 400000  # the paper's budget: 4 UAVs x 100 000 slots
"""

import argparse

from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy

import uav_urllc
from sb3_gaxnet.ps_ppo import SharedPolicyActor, make_ps_ppo_env

parser = argparse.ArgumentParser(description="Train and evaluate parameter-sharing PPO on uav_urllc_v0.")
parser.add_argument("--timesteps", type=int, default=50_000, help="agent-steps to train (4 per slot per env copy)")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--eval-episodes", type=int, default=16)
args = parser.parse_args()

# 8 copies of the parallel env x 4 UAVs = 32 SB3 env entries; every UAV gets the team reward.
env = make_ps_ppo_env(n_envs=8, seed=args.seed)
# zoo_configs/ppo.yml's values (not tuned; the others are SB3's defaults); n_steps = 4 episodes of 20 slots.
model = PPO("MlpPolicy", env, n_steps=80, batch_size=256, gamma=0.99, ent_coef=0.01, seed=args.seed, verbose=0)
model.learn(total_timesteps=args.timesteps)

# Evaluate on the joint env (Dict observation, MultiDiscrete action): each UAV acts on its own observation.
eval_env = uav_urllc.make_uav_vec_env(n_envs=8, seed=args.seed + 1000)
mean, std = evaluate_policy(SharedPolicyActor(model), eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
print(
    f"PS-PPO after {model.num_timesteps} agent-steps: mean team return {mean:.2f} +/- {std:.2f} "
    f"over {args.eval_episodes} episodes (uniform random about 2, greedy chase about 27)"
)
