"""Why PS-PPO's paper-settings column (``zoo_configs/ppo.yml``) ends far below PS-PPO with SB3's PPO constructor
defaults (``--hparams defaults``) on the UAV task: the two differ in the remaining-time input (the paper file sets
``time_feature: false``; the env's default is on) and in the PPO settings (the file's rollouts of 80 steps per
entry, minibatches of 256 and an entropy bonus of 0.01 against SB3's 2 048, 64 and 0). This trains PS-PPO four
ways, each file with and without the time input, through the benchmark's runner, and prints each run's final
greedy return (100 episodes) and collisions.

Run from the repository root: ``python docs/results/probes/ps_ppo_paper_gap.py [--seeds 0] [--episodes 5000]
[--workers 2] [--out benchmark_runs_probes/ps_ppo_gap]``. Finished runs are kept and not rerun (the benchmark's
own check: a finished run of other settings at the same path is refused).
"""

import argparse
import json

from sb3_gaxnet.reproduce.cli import run_all, todo_of
from sb3_gaxnet.reproduce.runs import RunSpec

#: name -> (Zoo files, env options replacing the file's)
VARIANTS = {
    "ppo.yml (no time input)": ("paper", {}),
    "ppo.yml + time input": ("paper", {"time_feature": True}),
    "SB3 defaults, no time input": ("defaults", {"time_feature": False}),
    "SB3 defaults (time input)": ("defaults", {}),
}


def spec_of(name: str, seed: int, args: argparse.Namespace) -> RunSpec:
    hparams, env_kwargs = VARIANTS[name]
    overrides = (("env_kwargs", env_kwargs),) if env_kwargs else ()
    out = f"{args.out}/{list(VARIANTS).index(name)}"
    return RunSpec("ps_ppo", "UAVURLLC-v0", seed, args.episodes, 100, 20, 100, out, hparams, overrides)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=5000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmark_runs_probes/ps_ppo_gap")
    args = parser.parse_args()
    runs = [(name, seed) for name in VARIANTS for seed in args.seeds]
    specs = [spec_of(name, seed, args) for name, seed in runs]
    run_all(todo_of(specs, force=False), args.workers)
    print("| variant | seed | final return | collisions / episode |\n| --- | --- | --- | --- |")
    for (name, seed), spec in zip(runs, specs):
        summary = json.loads((spec.path / "summary.json").read_text())
        print(f"| {name} | {seed} | {summary['return_mean']:.2f} | {summary['collisions_per_episode']:.2f} |")
