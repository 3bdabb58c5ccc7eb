"""Train GAXNet on 4 UAVs, deploy it on 4, 6 and 8: a policy whose weights do not depend on N
(shared weights, no agent id, the pairwise SR exchange), with the rule hand-tuned on seed 0 on 8 batched envs.

    python examples/deploy_on_more_uavs.py --episodes 5000 --out docs/results/deployment/results.md   # the README's

The table is printed and written to ``--out`` (default outside ``docs/``: ``deployment_out/results.md``).
"""

import argparse
from pathlib import Path

import gymnasium as gym

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.evaluation import evaluate
from uav_urllc import GreedyChasePolicy, UAVURLLCConfig, make_uav_vec_env

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=5000, help="training episodes on UAVURLLC-v0 (4 UAVs)")
parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation episodes per task (seeds 20 000 and up)")
parser.add_argument("--out", default="deployment_out/results.md", help="where the table goes")
args = parser.parse_args()

# The rule hand-tuned on seed 0 (zoo_configs/gaxnet_qmix_fast.yml before 0.2.0), which the committed table used.
model = GAXNetQMIX(
    env=make_uav_vec_env(8, seed=0),
    seed=0,
    device="cpu",
    learning_rate=2e-3,
    batch_size=min(64, args.episodes),
    gamma=0.9,
    td_lambda=0.8,
    gradient_steps=4,
    target_update_interval=50,
    policy_kwargs={"hidden_dim": 64, "attention_dim": 32, "sr_mode": "pairwise", "share_parameters": True, "agent_id": False},
)
model.learn(args.episodes * 20)
model.save("gaxnet_any_n")

command = f"python examples/deploy_on_more_uavs.py --episodes {args.episodes} --eval-episodes {args.eval_episodes}"
rows = [
    f"Measured with `{command}` (seed 0; evaluation episodes seeded 20 000 and up).",
    "",
    "| task | UAVs | GAXNet (trained on 4) | collisions / episode | greedy chase |",
    "| --- | --- | --- | --- | --- |",
]
for env_id in ("UAVURLLC-v0", "UAVURLLC6-v0", "UAVURLLC8-v0"):
    kwargs = dict(gym.spec(env_id).kwargs)
    config = UAVURLLCConfig(**kwargs)
    deployed = GAXNetQMIX.load("gaxnet_any_n", env=make_uav_vec_env(1, **kwargs))
    result = evaluate(deployed, args.eval_episodes, seed=20_000, config=config)
    greedy = evaluate(GreedyChasePolicy(config), args.eval_episodes, seed=20_000, config=config)
    rows.append(
        f"| {env_id} | {config.n_uavs} | {result.returns.mean():.1f} | {result.collisions.sum(axis=1).mean():.2f} "
        f"| {greedy.returns.mean():.1f} |"
    )
print("\n".join(rows))
Path(args.out).parent.mkdir(parents=True, exist_ok=True)
Path(args.out).write_text("\n".join(rows) + "\n")
