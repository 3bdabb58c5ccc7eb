"""The cost of one update at batch 64, per policy, against a dense matmul measured in the same process, and of a
GAXNet training iteration with the paper's settings once the replay holds 2 000 episodes.

    python scripts/update_cost.py
    python scripts/update_cost.py --checkout /path/to/old-checkout   # another version, e.g. a git worktree

It measures whichever ``sb3_gaxnet`` is imported (the first line says which), so that two versions can be
compared in one sitting; ``--checkout`` imports that checkout's packages instead of the installed ones (an
editable install would otherwise win over ``PYTHONPATH``). The measuring code is this repository's
``sb3_gaxnet/throughput.py`` (``make bench``), loaded from its file, whichever version it measures.
"""

import argparse
import importlib.util
import sys
from pathlib import Path

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--checkout", help="a checkout of another version of this repository")
parser.add_argument("--iterations", type=int, default=200, help="timed training iterations (0: skip)")
parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per update figure")
args = parser.parse_args()
if args.checkout:
    sys.meta_path = [finder for finder in sys.meta_path if "editable" not in repr(finder).lower()]
    sys.path[:0] = [args.checkout, f"{args.checkout}/envs"]

import torch  # noqa: E402

import sb3_gaxnet  # noqa: E402
from sb3_gaxnet import GAXNetQMIX  # noqa: E402
from uav_urllc import make_uav_vec_env  # noqa: E402

spec = importlib.util.spec_from_file_location("throughput", Path(__file__).parents[1] / "sb3_gaxnet" / "throughput.py")
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)

torch.set_num_threads(1)
print(sb3_gaxnet.__file__)
peak = bench.matmul_peak(args.seconds)
for policy in ("GAXNetPolicy", "AttentionPolicy", "RNNPolicy"):
    model = GAXNetQMIX(policy, make_uav_vec_env(8, seed=0), batch_size=64, buffer_size=5000, seed=0, device="cpu")
    model.learn(64 * 20 + 20 * 8)  # 72 episodes: the replay holds a batch
    if hasattr(model, "target_value_cache"):  # whole updates: repeated batches would find their target values kept
        model.target_value_cache.max_bytes = 0

    def update(model=model) -> int:
        model.train(1, 64)
        return 1

    seconds = 1.0 / bench.rate(update, args.seconds)
    flops = bench.flops(update)
    print(
        f"{policy}: {seconds * 1e3:.1f} ms, {flops / 1e9:.2f} GFLOP, {flops / seconds / 1e9:.1f} GFLOP/s, "
        f"matmul peak {peak:.0f} GFLOP/s, {seconds / (flops / 1e9 / peak):.2f}x the peak's time"
    )

if args.iterations:
    iteration, update = bench.update_in_training("GAXNetPolicy", episodes=args.iterations)
    print(
        f"GAXNetPolicy, paper settings, replay of 2 000 episodes: {iteration:.1f} ms per iteration, "
        f"{update:.1f} ms per update ({args.iterations} iterations)"
    )
