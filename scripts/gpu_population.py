"""GPU timing of population training on the UAV task (not run by the tests; no GPU was at hand when it was written).

    python scripts/gpu_population.py                 # on a CUDA machine: R = 1, 32, 256
    python scripts/gpu_population.py --device cpu --sizes 1 2 --iterations 1   # a dry run anywhere

For each population size R it builds ``sb3_gaxnet.Population(GAXNetQMIX, ..., seeds=range(R))`` with 8 envs per
replica and 8 updates of 64 episodes per iteration, fills the replays (72 episodes each), then times
``--iterations`` training iterations, and prints one table row per R: the wall time, the time per replica, and
the split between acting (per replica, on the CPU side) and updating (one batched computation). The replay is
kept small (1 000 episodes per replica) so that R = 256 fits in host memory.
"""

import argparse
import time

import torch as th

from sb3_gaxnet import GAXNetQMIX, Population
from uav_urllc import make_uav_vec_env

parser = argparse.ArgumentParser()
parser.add_argument("--device", default="cuda")
parser.add_argument("--sizes", type=int, nargs="+", default=[1, 32, 256])
parser.add_argument("--iterations", type=int, default=3)
args = parser.parse_args()
th.set_num_threads(1)
kwargs = {"policy": "GAXNetPolicy", "batch_size": 64, "buffer_size": 1000, "gradient_steps": 8, "device": args.device}
print(f"device {args.device}" + (f" ({th.cuda.get_device_name()})" if args.device.startswith("cuda") else ""))
print("| R | wall time [s] | per replica [s] | of which updates [s] |")
print("| --- | --- | --- | --- |")
for size in args.sizes:
    population = Population(GAXNetQMIX, lambda seed: make_uav_vec_env(8, seed=seed), seeds=range(size), **kwargs)
    population.learn(20 * 8 * 9)
    spent = {"train": 0.0}
    train = population.train

    def timed_train(replicas, steps, train=train, spent=spent):
        start = time.perf_counter()
        train(replicas, steps)
        if args.device.startswith("cuda"):
            th.cuda.synchronize()
        spent["train"] += time.perf_counter() - start

    population.train = timed_train
    start = time.perf_counter()
    population.learn(20 * 8 * args.iterations)
    wall = time.perf_counter() - start
    print(f"| {size} | {wall:.2f} | {wall / size:.3f} | {spent['train']:.2f} |", flush=True)
