"""QMIX with GAXNet's previous recommended learning rule (study v2's trial 13 with the separation term: VDN, shared
parameters with agent ids, shaping 3, one-step targets, gamma 1) on the held-out seeds: the table
qmix_with_gaxnet_rule.md. The rule is written out here as the table's runs used it; GAXNet's recommendation has
since become QMIX's own rule (zoo_configs/gaxnet_qmix_tuned.yml), so the two learners' rows of results.md now share
one rule. Run from the repository root: python docs/results/heldout/qmix_with_gaxnet_rule.py"""

from pathlib import Path

from sb3_gaxnet.reproduce.reports import aggregate
from sb3_gaxnet.reproduce.runs import RunSpec, run_one

RULE = {
    "n_envs": 8,
    "buffer_size": 5000,
    "learning_starts": 0,
    "train_freq": [1, "episode"],
    "max_grad_norm": 10,
    "mixer": "vdn",
    "gradient_steps": 8,
    "gamma": 1.0,
    "td_lambda": 0.0,
    "tau": 1.0,
    "target_update_interval": 200,
    "learning_rate": 0.0024904137840501403,
    "batch_size": 128,
    "exploration_initial_eps": 0.3,
    "exploration_final_eps": 0.05,
    "exploration_fraction": 0.4,
    "reward_transforms": {"potential_shaping": 3.0},  # shaping_coef 3 when the table was made
    "agent_td_coef": 0.0,  # the default then; QMIX's recommendation has 1 now
    "env_kwargs": {"time_feature": True, "shaping_separation": 5.0},
    "policy_kwargs": {"hidden_dim": 64, "last_action": True, "share_parameters": True},
}
specs = [
    RunSpec("qmix", "paper", seed, 5000, 100, 20, 100, "benchmark_runs_qmix_gaxnet_rule", "tuned", tuple(sorted(RULE.items())))
    for seed in range(10, 15)
]
if __name__ == "__main__":
    for spec in specs:
        if not (spec.path / "summary.json").exists():
            s = run_one(spec)
            print(spec.seed, s["return_mean"], s["collisions_per_episode"], flush=True)
    print(aggregate(specs, Path("benchmark_runs_qmix_gaxnet_rule/paper/tuned")))
