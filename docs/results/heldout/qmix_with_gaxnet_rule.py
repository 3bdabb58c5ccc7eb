"""QMIX with GAXNet's recommended learning rule (zoo_configs/gaxnet_qmix_tuned.yml without its policy, but with its
parameter sharing; without the advantage learning the rule gained after this table was made) on the held-out seeds:
the table qmix_with_gaxnet_rule.md. Run from the repository root: python docs/results/heldout/qmix_with_gaxnet_rule.py"""

from pathlib import Path

from sb3_gaxnet.reproduce.reports import aggregate
from sb3_gaxnet.reproduce.runs import RunSpec, run_one
from sb3_gaxnet.zoo import load_hyperparams

rule = load_hyperparams("gaxnet_qmix_tuned", "UAVURLLC-v0")
for key in ("policy", "n_timesteps", "advantage_coef"):  # the table predates GAXNet's advantage learning (0.2)
    rule.pop(key, None)
shared = rule.pop("policy_kwargs").get("share_parameters", False)
rule["policy_kwargs"] = {**load_hyperparams("qmix_tuned", "UAVURLLC-v0")["policy_kwargs"], "share_parameters": shared}
overrides = tuple(sorted(rule.items()))
specs = [
    RunSpec("qmix", "paper", seed, 5000, 100, 20, 100, "benchmark_runs_qmix_gaxnet_rule", "tuned", overrides)
    for seed in range(10, 15)
]
if __name__ == "__main__":
    for spec in specs:
        if not (spec.path / "summary.json").exists():
            s = run_one(spec)
            print(spec.seed, s["return_mean"], s["collisions_per_episode"], flush=True)
    print(aggregate(specs, Path("benchmark_runs_qmix_gaxnet_rule/paper/tuned")))
