"""QMIX against GAXNet on the same seed and budget, with the paper's measures.

python examples/qmix_vs_gaxnet.py --episodes 1000
"""

import argparse

from sb3_gaxnet import QMIX, GAXNetQMIX
from sb3_gaxnet.evaluation import evaluate

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=500, help="training episodes of each learner")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()

for name, model in [("QMIX", QMIX("UAVURLLC-v0", seed=args.seed)), ("GAXNet", GAXNetQMIX("UAVURLLC-v0", seed=args.seed))]:
    model.learn(args.episodes * 20)
    summary = evaluate(model, n_episodes=50, seed=1000).summary()  # 50 greedy episodes, seeds 1000..1049
    print(
        f"{name:7s} return {summary['return_mean']:6.2f}  collisions/episode {summary['collisions_per_episode']:.2f}  "
        f"slots in URLLC range {summary['time_in_range_frac']:.2f}  mean latency {summary['latency_mean_capped_us']:.0f} us"
    )
    if "sr_asymmetry_mse" in summary:  # GAXNet: attention symmetry with (wbar) and without (w) the exchange
        print(
            f"        asymmetry MSE of w {summary['attention_asymmetry_mse']:.3f}, of wbar {summary['sr_asymmetry_mse']:.3f}"
        )
