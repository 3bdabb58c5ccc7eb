"""QMIX with one UAV (N = 1, ``RNNPolicy``): the learning rule hand-tuned on seed 0 (``gaxnet_qmix_fast.yml`` before
0.2.0) on 8 batched envs for 300 episodes, against the greedy chase and random play (the README's one-UAV figures).

    python examples/one_uav.py --out docs/results/one_uav/results.md

The table is printed and written to ``--out`` (default outside ``docs/``: ``one_uav_out/results.md``).
"""

import argparse
from pathlib import Path

from sb3_gaxnet import QMIX
from sb3_gaxnet.evaluation import RandomPolicy, evaluate
from uav_urllc import GreedyChasePolicy, UAVURLLCConfig, make_uav_vec_env

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=300, help="training episodes")
parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation episodes (seeds 20 000 and up)")
parser.add_argument("--out", default="one_uav_out/results.md", help="where the table goes")
args = parser.parse_args()

rule = {"learning_rate": 2e-3, "gamma": 0.9, "td_lambda": 0.8, "target_update_interval": 50}
model = QMIX(make_uav_vec_env(8, seed=0, n_uavs=1), seed=0, gradient_steps=4, batch_size=32, **rule)
model.learn(args.episodes * 20)
config = UAVURLLCConfig(n_uavs=1)
policies = {"QMIX": model, "greedy chase": GreedyChasePolicy(config), "random": RandomPolicy(0)}
command = f"python examples/one_uav.py --episodes {args.episodes} --eval-episodes {args.eval_episodes}"
rows = [f"Measured with `{command}` (seed 0).", "", "| policy | return |", "| --- | --- |"]
for name, policy in policies.items():
    rows.append(f"| {name} | {evaluate(policy, args.eval_episodes, seed=20_000, config=config).returns.mean():.2f} |")
print("\n".join(rows))
Path(args.out).parent.mkdir(parents=True, exist_ok=True)
Path(args.out).write_text("\n".join(rows) + "\n")
