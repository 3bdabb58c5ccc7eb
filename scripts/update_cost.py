"""The cost of one update at batch 64, per policy, against a dense matmul measured in the same process.

    python scripts/update_cost.py
    PYTHONPATH=/path/to/old-checkout:/path/to/old-checkout/envs python scripts/update_cost.py   # another version

It measures whichever ``sb3_gaxnet`` is imported (the first line says which), so that two versions can be
compared in one sitting; ``make bench`` reports the same figures for the installed version.
"""

import time

import torch
from torch.utils.flop_counter import FlopCounterMode

import sb3_gaxnet
from sb3_gaxnet import GAXNetQMIX
from uav_urllc import make_uav_vec_env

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
