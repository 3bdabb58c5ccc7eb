"""The cost of one update at batch 64, per policy, against a dense matmul measured in the same process, and of a
GAXNet training iteration with the paper's settings once the replay holds 2 000 episodes.

    python scripts/update_cost.py
    python scripts/update_cost.py --checkout /path/to/old-checkout   # another version, e.g. a git worktree

It measures whichever ``sb3_gaxnet`` is imported (the first line says which), so that two versions can be
compared in one sitting; ``--checkout`` imports that checkout's packages instead of the installed ones (an
editable install would otherwise win over ``PYTHONPATH``). ``make bench`` reports the update figures for the
installed version.
"""

import argparse
import sys
import time

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--checkout", help="a checkout of another version of this repository")
parser.add_argument("--iterations", type=int, default=200, help="timed training iterations (0: skip)")
args = parser.parse_args()
if args.checkout:
    sys.meta_path = [finder for finder in sys.meta_path if "editable" not in repr(finder).lower()]
    sys.path[:0] = [args.checkout, f"{args.checkout}/envs"]

import torch  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

import sb3_gaxnet  # noqa: E402
from sb3_gaxnet import GAXNetQMIX  # noqa: E402
from uav_urllc import make_uav_vec_env  # noqa: E402

torch.set_num_threads(1)
print(sb3_gaxnet.__file__)
for policy in ("GAXNetPolicy", "AttentionPolicy", "RNNPolicy"):
    model = GAXNetQMIX(policy, make_uav_vec_env(8, seed=0), batch_size=64, buffer_size=5000, seed=0, device="cpu")
    model.learn(64 * 20 + 20 * 8)  # 72 episodes: the replay holds a batch
    if hasattr(model, "_target_cache"):  # whole updates: repeated batches would find their target values kept
        model._target_cache.max_bytes = 0
    for _ in range(5):
        model.train(1, 64)
    start, n = time.perf_counter(), 40
    for _ in range(n):
        model.train(1, 64)
    seconds = (time.perf_counter() - start) / n
    with FlopCounterMode(display=False) as counter:
        model.train(1, 64)
    a, b = torch.randn(512, 512), torch.randn(512, 512)
    for _ in range(10):
        a @ b
    start = time.perf_counter()
    for _ in range(300):
        a @ b
    peak = 2 * 512**3 / ((time.perf_counter() - start) / 300)
    flops = counter.get_total_flops()
    print(
        f"{policy}: {seconds * 1e3:.1f} ms, {flops / 1e9:.2f} GFLOP, {flops / seconds / 1e9:.1f} GFLOP/s, "
        f"matmul peak {peak / 1e9:.0f} GFLOP/s, {seconds / (flops / peak):.2f}x the peak's time"
    )

if args.iterations:
    # the paper's settings (one env, one update of 64 per episode): 2 000 random episodes into the replay, then
    # timed iterations (one episode and one update each), the updates also on their own
    model = GAXNetQMIX("GAXNetPolicy", make_uav_vec_env(1, seed=0), learning_starts=20 * 2000, seed=0, device="cpu")
    model.learn(20 * 2000)
    spent, train = [], model.train

    def timed_train(*train_args, **train_kwargs) -> None:
        start = time.perf_counter()
        train(*train_args, **train_kwargs)
        spent.append(time.perf_counter() - start)

    model.train = timed_train
    start = time.perf_counter()
    model.learn(20 * args.iterations, reset_num_timesteps=False)
    iteration = (time.perf_counter() - start) / args.iterations
    print(
        f"GAXNetPolicy, paper settings, replay of 2 000 episodes: {iteration * 1e3:.1f} ms per iteration, "
        f"{sum(spent) / len(spent) * 1e3:.1f} ms per update ({len(spent)} iterations)"
    )
