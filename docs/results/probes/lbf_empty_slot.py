"""A trained LBF model's greedy return with LBF's own observation of an empty food slot and with the adapter's
(``empty_food="lbf"`` against ``"repeat"``, :class:`sb3_gaxnet.lbf.ForagingParallelEnv`): the same network, only
the observation of a collected food changed.

Run from the repository root: ``python docs/results/probes/lbf_empty_slot.py MODEL_ZIP [--episodes 40] [--seed 1000]``
(a QMIX or GAXNet-QMIX model saved by the benchmark, e.g. ``benchmark_runs_probes/NAME/.../seed_0/model.zip``).
Prints, for each observation, the mean return and the share of episodes with both foods and with none.
"""

import argparse

import numpy as np
import torch as th

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.lbf import EMPTY_FOOD, FORAGING_ID
from sb3_gaxnet.tasks import evaluate_returns

parser = argparse.ArgumentParser()
parser.add_argument("model")
parser.add_argument("--episodes", type=int, default=40)
parser.add_argument("--seed", type=int, default=1000)
args = parser.parse_args()
th.set_num_threads(1)
model = GAXNetQMIX.load(args.model, device="cpu")
for empty_food in EMPTY_FOOD:
    returns = evaluate_returns(model, FORAGING_ID, args.episodes, args.seed, {"empty_food": empty_food})
    both, none = np.mean(returns > 0.99), np.mean(returns == 0.0)
    print(f"empty_food={empty_food!r}: mean return {returns.mean():.3f}, both foods {both:.0%}, none {none:.0%}")
