"""Probes of a learning rule: a learner's Zoo configuration with some hyperparameters replaced, on tuning seeds, at
the task's default budget (the UAV task: the paper's 5 000 episodes; MPE: 200 000 steps; LBF: 1 000 000 steps).

Run from the repository root: ``python docs/results/probes/gaxnet_rule.py NAME '{"key": value, ...}' SEED [SEED ...]
[--learner qmix] [--env MPESimpleSpread-v4 --hparams paper] [--budget N]``; runs go to ``benchmark_runs_probes/NAME/`` and are
resumable (a finished run is skipped). ``NAME`` only names the folder: ``gs16 '{"gradient_steps": 16}'``,
``al05 '{"advantage_coef": 0.5}'``, ``baseline '{}'``. The learner is GAXNet unless ``--learner`` names another of
the benchmark's; the task is the paper's UAV task with the recommended configuration (``--hparams tuned``) unless
``--env`` names another registered task (``--hparams paper`` reads its Zoo entry; ``--hparams defaults`` reads
none: the constructors' defaults with the overrides; the overrides may replace ``env_kwargs`` and ``policy_kwargs``
whole).
"""

import argparse
import json

from sb3_gaxnet.reproduce.runs import RunSpec, check_done, env_id_of, run_one
from sb3_gaxnet.tasks import get_task

parser = argparse.ArgumentParser()
parser.add_argument("name")
parser.add_argument("overrides", type=json.loads)
parser.add_argument("seeds", type=int, nargs="+")
parser.add_argument("--learner", default="gaxnet")
parser.add_argument("--env", default="paper", help="a UAV variant or a registered env id (default: paper)")
parser.add_argument("--hparams", default="tuned", choices=("paper", "fast", "tuned", "defaults"))
parser.add_argument("--budget", type=int, help="training episodes or joint env steps (default: the task's)")
args = parser.parse_args()
out = f"benchmark_runs_probes/{args.name}"
budget = get_task(env_id_of(args.env)).budget
for seed in args.seeds:
    spec = RunSpec(
        args.learner,
        args.env,
        seed,
        args.budget or budget.train,
        budget.eval_every,
        budget.eval_episodes,
        budget.final_episodes,
        out,
        args.hparams,
        tuple(args.overrides.items()),
    )
    if not check_done(spec):
        s = run_one(spec)
        print(args.name, seed, s["return_mean"], s.get("collisions_per_episode"), round(s["wall_time_s"]), flush=True)
