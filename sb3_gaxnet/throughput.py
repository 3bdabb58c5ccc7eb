"""``python -m sb3_gaxnet.throughput`` (``make bench``): throughput of the simulator and of training.

Measured by wall clock on whatever machine runs it, one torch thread; the README reports the
numbers with the machine. Nothing here is a test: run it by hand.

* environments: agent-steps per second of the single Gymnasium env, the PettingZoo parallel env,
  the batched core at B = 1, 64, 1024 (actions, step, observations), the batched SB3 ``VecEnv``
  (with its per-environment info dicts), and a Python loop over 1024 single envs for the ratio;
* training: environment steps per second while training and updates per second at the paper's
  batch of 64 episodes, with 1 and 16 batched envs, for each policy, with the FLOPs of one whole update
  (torch's ``FlopCounterMode``) and the achieved GFLOP/s against a dense 512 x 512 matmul measured in
  the same run; the mean update of a training run with the default settings, where the target network's
  values of most episodes are kept from earlier updates; inference latency of one agent's decision
  (batch 1, decentralised);
* the cost of one GAXNet update against the batch of episodes (1 to 320), the bound on what training
  several replicas as one batched computation can save here, and the wall time of populations of
  R = 1, 2, 5, 10 GAXNet replicas (:class:`sb3_gaxnet.Population`) relative to a single model;
* an iteration of the recommended configuration (``zoo_configs/gaxnet_qmix_tuned.yml``) and of its fast version
  on smaller batches (``gaxnet_qmix_fast.yml``), split into acting, update and the rest;
* ``--full-run``: the wall time of the paper's whole run (5 000 iterations), measured.

Each section prints as it ends; ``--quick`` is a first look (short measurements, no scaling sections).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

import numpy as np


def rate(work: Callable[[], int], min_seconds: float) -> float:
    """Units of work per second: repeat ``work`` (which returns the units it did) for ``min_seconds``."""
    work()  # warm-up
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < min_seconds:
        done += work()
    return done / (time.perf_counter() - start)


def bench_envs(seconds: float) -> dict[str, float]:
    import gymnasium as gym

    from uav_urllc import UAVURLLCCore, UAVURLLCVecEnv, uav_urllc_v0

    n = 4
    rng = np.random.default_rng(0)
    results = {}

    env = gym.make("UAVURLLC-v0")
    env.reset(seed=0)

    def single() -> int:
        for _ in range(20):
            env.step(rng.integers(0, 8, n))
        env.reset()
        return 20 * n

    results["gymnasium UAVURLLC-v0"] = rate(single, seconds)

    pz = uav_urllc_v0.parallel_env()

    def parallel() -> int:
        pz.reset(seed=0)
        for _ in range(20):
            pz.step({agent: int(a) for agent, a in zip(pz.agents, rng.integers(0, 8, n))})
        return 20 * n

    results["pettingzoo uav_urllc_v0"] = rate(parallel, seconds)

    for batch in (1, 64, 1024):
        core = UAVURLLCCore(num_envs=batch)
        core.seed(0)
        actions = rng.integers(0, 8, (20, batch, n))

        def batched(core=core, actions=actions, batch=batch) -> int:
            core.reset()
            for t in range(20):
                core.step(actions[t])
                core.joint_observation()
            return 20 * batch * n

        results[f"batched core B={batch}"] = rate(batched, seconds)

    venv = UAVURLLCVecEnv(1024)
    venv.seed(0)
    venv.reset()
    vec_actions = rng.integers(0, 8, (20, 1024, n))

    def sb3_vec() -> int:
        for t in range(20):
            venv.step(vec_actions[t])
        return 20 * 1024 * n

    results["SB3 VecEnv B=1024"] = rate(sb3_vec, seconds)

    envs = [gym.make("UAVURLLC-v0") for _ in range(1024)]
    for i, e in enumerate(envs):
        e.reset(seed=i)

    def loop() -> int:
        for t in range(20):
            for i, e in enumerate(envs):
                e.step(vec_actions[t, i])
        for e in envs:
            e.reset()
        return 20 * 1024 * n

    results["loop over 1024 single envs"] = rate(loop, seconds)
    results["ratio batched B=1024 / loop"] = results["batched core B=1024"] / results["loop over 1024 single envs"]
    return {f"{k} [agent-steps/s]" if "ratio" not in k else k: v for k, v in results.items()}


def matmul_peak(seconds: float, size: int = 512) -> float:
    """GFLOP/s of a dense ``size x size`` float32 matmul on this process's torch threads: the yardstick
    of the update figures (what the same FLOPs would cost at the machine's best)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)

    def matmul() -> int:
        for _ in range(10):
            a @ b
        return 10

    return rate(matmul, seconds) * 2 * size**3 / 1e9


def flops(work: Callable[[], int]) -> int:
    """FLOPs of one call of ``work``, counted by torch's ``FlopCounterMode`` (matrix products only)."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        work()
    return counter.get_total_flops()


def bench_training(seconds: float) -> dict[str, float]:
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.gaxnet_qmix.decentralized import decentralized_agents, local_observation
    from uav_urllc import make_uav_vec_env

    results = {"dense matmul peak [GFLOP/s]": matmul_peak(seconds)}
    for policy in ("GAXNetPolicy", "AttentionPolicy", "RNNPolicy"):
        for n_envs in (1, 16):
            model = GAXNetQMIX(policy, make_uav_vec_env(n_envs, seed=0), batch_size=64, buffer_size=5000, seed=0, device="cpu")
            model.learn(64 * 20 + 20 * n_envs)  # fill the buffer with 64 episodes first
            start_steps, start = model.num_timesteps, time.perf_counter()
            model.learn(max(20 * n_envs, int(seconds * 100)), reset_num_timesteps=False)
            elapsed = time.perf_counter() - start
            results[f"{policy} n_envs={n_envs}: env steps/s while training"] = (model.num_timesteps - start_steps) / elapsed

        def update(model=model) -> int:
            model.train(1, 64)
            return 1

        # the whole update: the target network unrolled over the batch too (nothing kept from earlier updates)
        model.target_value_cache.max_bytes = 0
        updates = rate(update, seconds)
        work = flops(update)
        results[f"{policy}: updates/s (batch 64 episodes)"] = updates
        results[f"{policy}: ms per update"] = 1000.0 / updates
        results[f"{policy}: GFLOP per update"] = work / 1e9
        results[f"{policy}: achieved GFLOP/s"] = work * updates / 1e9
        peak = results["dense matmul peak [GFLOP/s]"]
        results[f"{policy}: update time / matmul-peak time of its FLOPs"] = peak / (work * updates / 1e9)
        _, in_training = update_in_training(policy)
        results[f"{policy}: ms per update in training (target values kept)"] = in_training
        results[f"{policy}: update in training / matmul-peak time of the whole update's FLOPs"] = (
            in_training / 1000.0 / (work / 1e9 / peak)
        )
        agents = decentralized_agents(model.policy)
        obs = {key: value[0] for key, value in model.env.reset().items()}
        local = local_observation(obs, 0)

        def decide(agent=agents[0], local=local) -> int:
            agent.act(local, np.zeros(3, dtype=np.float32))
            return 1

        results[f"{policy}: one agent's decision [ms]"] = 1000.0 / rate(decide, seconds)
    return results


def update_in_training(policy: str, stored: int = 2000, episodes: int = 100) -> tuple[float, float]:
    """ms per iteration and ms per update of a training run with the default settings once the replay holds
    ``stored`` episodes (one episode and one update of 64 per iteration, a target update every 200 episodes): an
    update then unrolls the target network only over the episodes that no update since the last target update
    has drawn. Imports ``sb3_gaxnet`` when called, so that ``scripts/update_cost.py`` can time another version."""
    from sb3_gaxnet import GAXNetQMIX
    from uav_urllc import make_uav_vec_env

    model = GAXNetQMIX(policy, make_uav_vec_env(1, seed=0), learning_starts=20 * stored, seed=0, device="cpu")
    model.learn(20 * stored)  # random episodes into the replay, no update yet
    model.learn(20 * 10, reset_num_timesteps=False)  # warm-up
    spent, train = [], model.train

    def timed_train(*args, **kwargs) -> None:
        start = time.perf_counter()
        train(*args, **kwargs)
        spent.append(time.perf_counter() - start)

    model.train = timed_train
    start = time.perf_counter()
    model.learn(20 * episodes, reset_num_timesteps=False)
    return 1000.0 * (time.perf_counter() - start) / episodes, 1000.0 * sum(spent) / len(spent)


def iteration_split(zoo_file: str = "gaxnet_qmix_tuned", iterations: int = 10) -> dict[str, float]:
    """ms per training iteration of a Zoo file's configuration (the recommended one by default: 8 envs, an episode
    each, then 16 updates of 64 episodes), split into acting (the rollout: the policy, the env steps, the replay),
    the update (``train``) and the rest (callbacks, logging, the loop), once the replay holds 100 episodes."""
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.zoo import constructor_arguments, load_hyperparams
    from uav_urllc import make_uav_vec_env

    arguments, n_envs, env_kwargs = constructor_arguments(load_hyperparams(zoo_file, "UAVURLLC-v0"))
    model = GAXNetQMIX(env=make_uav_vec_env(n_envs, seed=0, **env_kwargs), seed=0, device="cpu", **arguments)
    model.learn(20 * 100)  # the replay holds 100 episodes; updates run
    spent: dict[str, list[float]] = {"collect_rollouts": [], "train": []}
    for name in spent:
        method = getattr(model, name)

        def timed(*args, method=method, record=spent[name].append, **kwargs):
            start = time.perf_counter()
            result = method(*args, **kwargs)
            record(time.perf_counter() - start)
            return result

        setattr(model, name, timed)
    start = time.perf_counter()
    model.learn(20 * n_envs * iterations, reset_num_timesteps=False)
    total = 1000.0 * (time.perf_counter() - start) / iterations
    acting, update = (1000.0 * sum(spent[name]) / iterations for name in ("collect_rollouts", "train"))
    label = f"{zoo_file} ({n_envs} envs, {model.gradient_steps} updates of {model.batch_size} per iteration)"
    return {
        f"{label}: ms per iteration": total,
        f"{label}: acting [ms]": acting,
        f"{label}: update [ms]": update,
        f"{label}: rest [ms]": total - acting - update,
    }


def batch_scaling(seconds: float, batches: tuple[int, ...] = (1, 8, 64, 128, 320)) -> dict[str, float]:
    """ms per GAXNet update against the batch of episodes: what a population of R replicas trained as one
    batched computation could at best save on this machine (R replicas at batch 64 are one update at
    batch 64 R; the saving is the part of the cost that does not grow with the batch)."""
    from sb3_gaxnet import GAXNetQMIX
    from uav_urllc import make_uav_vec_env

    env = make_uav_vec_env(16, seed=0)
    model = GAXNetQMIX("GAXNetPolicy", env, buffer_size=5000, learning_starts=10**9, seed=0, device="cpu")
    model.learn(20 * max(batches))  # fill the buffer; no update before learning_starts
    model.target_value_cache.max_bytes = 0  # whole updates (the same batches again would find their target values kept)
    results = {}
    for batch in batches:

        def update(batch=batch) -> int:
            model.train(1, batch)
            return 1

        results[f"GAXNetPolicy: ms per update at batch {batch}"] = 1000.0 / rate(update, seconds)
    return results


def bench_population(iterations: int = 3, sizes: tuple[int, ...] = (1, 2, 5, 10)) -> dict[str, float]:
    """Wall time of ``iterations`` training iterations (8 envs, 8 updates of 64 episodes each) of a GAXNet
    :class:`~sb3_gaxnet.Population` of R replicas, relative to a single model's in the same run."""
    from sb3_gaxnet import GAXNetQMIX, Population
    from uav_urllc import make_uav_vec_env

    kwargs = {"policy": "GAXNetPolicy", "batch_size": 64, "buffer_size": 5000, "gradient_steps": 8, "device": "cpu"}
    fill, timed = 20 * 8 * 9, 20 * 8 * iterations  # 72 episodes first: the replay holds a batch, updates run

    def time_learn(learner) -> float:
        learner.learn(fill)
        start = time.perf_counter()
        learner.learn(timed)
        return time.perf_counter() - start

    single = time_learn(GAXNetQMIX(env=make_uav_vec_env(8, seed=0), seed=0, **kwargs))
    results = {f"GAXNet single model: {iterations} iterations [s]": single}
    for size in sizes:
        population = Population(GAXNetQMIX, lambda seed: make_uav_vec_env(8, seed=seed), seeds=range(size), **kwargs)
        results[f"GAXNet population R={size}: wall time / single model's"] = time_learn(population) / single
    return results


def full_run(policy: str, zoo_file: str) -> dict[str, float]:
    """The paper's whole run: 5 000 iterations of one episode with the Zoo file's settings, timed."""
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.zoo import load_hyperparams
    from uav_urllc import make_uav_vec_env

    params = load_hyperparams(zoo_file, "UAVURLLC-v0")
    steps, n_envs = int(params.pop("n_timesteps")), params.pop("n_envs", 1)
    params["policy"] = policy
    model = GAXNetQMIX(env=make_uav_vec_env(n_envs, seed=0), seed=0, device="cpu", **params)
    start = time.perf_counter()
    model.learn(steps)
    return {f"{policy} full paper run ({steps // 20} episodes) [s]": time.perf_counter() - start}


def main(argv: list[str] | None = None) -> None:
    import torch

    parser = argparse.ArgumentParser(prog="python -m sb3_gaxnet.throughput", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per figure")
    parser.add_argument("--quick", action="store_true", help="a first look: 0.5 s per figure, no batch or population scaling")
    parser.add_argument("--skip-training", action="store_true")
    parser.add_argument("--full-run", action="store_true", help="also time the paper's full run (GAXNet, about 10 min)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    seconds = 0.5 if args.quick else args.seconds
    torch.set_num_threads(1)
    machine = f"{platform.processor() or platform.machine()}, {platform.system()}, Python {platform.python_version()}"
    machine += f", torch {torch.__version__}"
    print(f"# machine: {machine}; torch threads: {torch.get_num_threads()}", flush=True)
    sections: list[tuple[str, Callable[[], dict[str, float]]]] = [("environments", lambda: bench_envs(seconds))]
    if not args.skip_training:
        sections += [
            ("an iteration of the recommended configuration", iteration_split),
            ("an iteration of the fast configuration", lambda: iteration_split("gaxnet_qmix_fast")),
            ("training and updates per policy", lambda: bench_training(seconds)),
        ]
        if not args.quick:
            sections += [("update against the batch", lambda: batch_scaling(seconds)), ("populations", bench_population)]
    if args.full_run:
        sections.append(("the paper's full run", lambda: full_run("GAXNetPolicy", "gaxnet_qmix")))
    results: dict[str, float] = {}
    for title, section in sections:
        print(f"## {title} ...", flush=True)
        figures = section()
        width = max(len(key) for key in figures)
        for key, value in figures.items():
            print(f"{key:<{width}}  {value:>14,.2f}", flush=True)
        results.update(figures)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine, **results}, f, indent=2)


if __name__ == "__main__":
    main()
