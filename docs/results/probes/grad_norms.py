"""How often a short UAV run's gradient steps meet the gradient clipping: the gradient norm before clipping (each
training phase's mean, ``train/grad_norm``) and the TD loss, per block of episodes, for the constructors' defaults
with the overrides given.

Run from the repository root: ``python docs/results/probes/grad_norms.py 'JSON' [--episodes 600] [--seed 0]``, e.g.
``'{"exploration_fraction": 0.2, "reward_transforms": {"potential_shaping": 1.0, "reward_scale": 1.0}}'``. Prints,
per block of 100 episodes, the median and largest gradient norm and the share of training phases above
``max_grad_norm``.
"""

import argparse
import json

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.tasks import get_task

parser = argparse.ArgumentParser()
parser.add_argument("overrides", type=json.loads)
parser.add_argument("--episodes", type=int, default=600)
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()
th.set_num_threads(1)


class TrainingPhases(BaseCallback):
    """The gradient norm and the loss the last training phase recorded, read before each rollout."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[int, float, float]] = []

    def _on_rollout_start(self) -> None:
        values = self.model.logger.name_to_value
        if "train/grad_norm" in values:  # the UAV task's episodes all have one length
            self.rows.append((self.num_timesteps // episode_length, values["train/grad_norm"], values["train/loss"]))

    def _on_step(self) -> bool:
        return True


task = get_task("UAVURLLC-v0")
episode_length = task.episode_length(task.make_config({}))
model = GAXNetQMIX("UAVURLLC-v0", seed=args.seed, **args.overrides)
phases = TrainingPhases()
steps = episode_length * args.episodes
model.learn(steps, callback=phases, log_interval=None)  # no dumps: the logger keeps each phase's values
episodes, norms, losses = (np.array(column) for column in zip(*phases.rows))
print(f"{args.overrides}, seed {args.seed}, max_grad_norm {model.max_grad_norm}")
for start in range(0, args.episodes, 100):
    block = (episodes >= start) & (episodes < start + 100)
    print(
        f"episodes {start:4d}-{start + 99:4d}: grad norm median {np.median(norms[block]):7.2f}, largest "
        f"{norms[block].max():8.2f}, above the clip {np.mean(norms[block] > model.max_grad_norm):4.0%}; "
        f"loss median {np.median(losses[block]):.3f}"
    )
