"""Issue-7 probe: GAXNet's recommended configuration (zoo_configs/gaxnet_qmix_tuned.yml) with more gradient
steps per episode, on the tuning seeds 0 to 2 at the paper's budget of 5 000 episodes.

Run from the repository root: ``python docs/results/probes/gaxnet_updates.py GRADIENT_STEPS [SEED ...]``;
runs go to ``benchmark_runs_probes/`` and are resumable (a finished run is skipped).
"""

import sys

from sb3_gaxnet.reproduce.runs import RunSpec, run_one

gradient_steps = int(sys.argv[1])
seeds = [int(s) for s in sys.argv[2:]] or [0, 1, 2]
overrides = (("gradient_steps", gradient_steps),)
for seed in seeds:
    spec = RunSpec(
        "gaxnet", "paper", seed, 5000, 100, 20, 100, f"benchmark_runs_probes/gs{gradient_steps}", "tuned", overrides
    )
    if not (spec.path / "summary.json").exists():
        s = run_one(spec)
        print(seed, s["return_mean"], s["collisions_per_episode"], s["wall_time_s"], flush=True)
