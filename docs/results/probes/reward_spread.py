"""The spread per step of the UAV task's reward, and of the reward shaped by the potential the task declares, under
uniformly random play or a trained model's epsilon-greedy play: what ``RewardScale`` divides by, depending on where
it is computed (the env's reward, or the reward it scales, after shaping).

Run from the repository root: ``python docs/results/probes/reward_spread.py [MODEL_ZIP] [--episodes 30] [--seed 1000]``
(without a model: random play; a model saved by the benchmark plays with its final epsilon). Prints both standard
deviations over every step of the episodes.
"""

import argparse

import gymnasium as gym
import numpy as np
import torch as th

import sb3_gaxnet  # noqa: F401  (registers the env ids)
from sb3_gaxnet import GAXNetQMIX

parser = argparse.ArgumentParser()
parser.add_argument("model", nargs="?")
parser.add_argument("--episodes", type=int, default=30)
parser.add_argument("--seed", type=int, default=1000)
parser.add_argument("--gamma", type=float, default=0.99)
args = parser.parse_args()
th.set_num_threads(1)
env = gym.make("UAVURLLC-v0")
potential = env.unwrapped.shaping_potential
env.action_space.seed(args.seed)
model = None if args.model is None else GAXNetQMIX.load(args.model, device="cpu")


def phi(observation: dict) -> float:
    return float(potential({key: th.as_tensor(np.asarray(value))[None] for key, value in observation.items()}).reshape(-1)[0])


env_rewards, shaped = [], []
for episode in range(args.episodes):
    obs, _ = env.reset(seed=args.seed + episode)
    state, start, done = None, np.ones(1, bool), False
    while not done:
        if model is None:
            action = env.action_space.sample()
        else:
            action, state = model.predict({key: value[None] for key, value in obs.items()}, state, start)
            action, start[:] = action[0], False
        next_obs, reward, terminated, truncated, _ = env.step(action)
        env_rewards.append(reward)
        shaped.append(reward + args.gamma * (0.0 if terminated else phi(next_obs)) - phi(obs))
        obs, done = next_obs, terminated or truncated
print(
    f"{'random play' if model is None else args.model}: {len(env_rewards)} steps, standard deviation per step of the "
    f"env's reward {np.std(env_rewards):.3f}, of the shaped reward {np.std(shaped):.3f}"
)
