"""Issue-7 probes: GAXNet's recommended configuration (zoo_configs/gaxnet_qmix_tuned.yml) with some hyperparameters
replaced, on tuning seeds at the paper's budget of 5 000 episodes.

Run from the repository root: ``python docs/results/probes/gaxnet_rule.py NAME '{"key": value, ...}' SEED [SEED ...]``;
runs go to ``benchmark_runs_probes/NAME/`` and are resumable (a finished run is skipped). ``NAME`` only names the
folder: ``gs16 '{"gradient_steps": 16}'``, ``al05 '{"advantage_coef": 0.5}'``, ``baseline '{}'``.
"""

import json
import sys

from sb3_gaxnet.reproduce.runs import RunSpec, check_done, run_one

name, overrides, seeds = sys.argv[1], json.loads(sys.argv[2]), [int(s) for s in sys.argv[3:]]
for seed in seeds:
    out = f"benchmark_runs_probes/{name}"
    spec = RunSpec("gaxnet", "paper", seed, 5000, 100, 20, 100, out, "tuned", tuple(overrides.items()))
    if not check_done(spec):
        s = run_one(spec)
        print(name, seed, s["return_mean"], s["collisions_per_episode"], round(s["wall_time_s"]), flush=True)
