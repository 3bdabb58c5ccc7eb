"""Issue-7 probes: a learner's recommended configuration (``zoo_configs/<learner>_tuned.yml``) with some
hyperparameters replaced, on tuning seeds at the paper's budget of 5 000 episodes.

Run from the repository root: ``python docs/results/probes/gaxnet_rule.py NAME '{"key": value, ...}' SEED [SEED ...]
[--learner qmix]``; runs go to ``benchmark_runs_probes/NAME/`` and are resumable (a finished run is skipped).
``NAME`` only names the folder: ``gs16 '{"gradient_steps": 16}'``, ``al05 '{"advantage_coef": 0.5}'``,
``baseline '{}'``. The learner is GAXNet unless ``--learner`` names another of the benchmark's.
"""

import argparse
import json

from sb3_gaxnet.reproduce.runs import RunSpec, check_done, run_one

parser = argparse.ArgumentParser()
parser.add_argument("name")
parser.add_argument("overrides", type=json.loads)
parser.add_argument("seeds", type=int, nargs="+")
parser.add_argument("--learner", default="gaxnet")
args = parser.parse_args()
for seed in args.seeds:
    out = f"benchmark_runs_probes/{args.name}"
    spec = RunSpec(args.learner, "paper", seed, 5000, 100, 20, 100, out, "tuned", tuple(args.overrides.items()))
    if not check_done(spec):
        s = run_one(spec)
        print(args.name, seed, s["return_mean"], s["collisions_per_episode"], round(s["wall_time_s"]), flush=True)
