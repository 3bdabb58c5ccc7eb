"""What halving GAXNet's network widths saves in the fast configuration (``zoo_configs/gaxnet_qmix_fast.yml``: 8
envs, 16 updates of 16 episodes per iteration): ms per training iteration and per update at the file's widths
(``hidden_dim`` 64, ``attention_dim`` 32) and at 32 and 16, one model each in one process, the iterations of the two
alternated so that both see the same machine. One torch thread.

Run from the repository root: ``python docs/results/probes/fast_widths.py [--rounds 8]``.
"""

import argparse
import statistics
import time

import torch

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.zoo import constructor_arguments, load_hyperparams
from uav_urllc import make_uav_vec_env

WIDTHS = ((64, 32), (32, 16))


def timed_model(hidden_dim: int, attention_dim: int) -> tuple[GAXNetQMIX, list[float]]:
    """The fast configuration at these widths, its replay holding 100 episodes, with its ``train`` calls timed."""
    arguments, n_envs, env_kwargs = constructor_arguments(load_hyperparams("gaxnet_qmix_fast", "UAVURLLC-v0"))
    arguments["policy_kwargs"] = {**arguments["policy_kwargs"], "hidden_dim": hidden_dim, "attention_dim": attention_dim}
    model = GAXNetQMIX(env=make_uav_vec_env(n_envs, seed=0, **env_kwargs), seed=0, device="cpu", **arguments)
    model.learn(20 * 100)
    spent: list[float] = []
    train = model.train

    def timed(*args, **kwargs):
        start = time.perf_counter()
        train(*args, **kwargs)
        spent.append(time.perf_counter() - start)

    model.train = timed
    return model, spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=8, help="alternations of two iterations per model")
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = {widths: timed_model(*widths) for widths in WIDTHS}
    iterations: dict[tuple[int, int], list[float]] = {widths: [] for widths in WIDTHS}
    for _ in range(args.rounds):
        for widths, (model, _) in models.items():
            start = time.perf_counter()
            model.learn(20 * model.n_envs * 2, reset_num_timesteps=False)
            iterations[widths].append((time.perf_counter() - start) / 2)
    for widths, (model, spent) in models.items():
        parameters = sum(parameter.numel() for parameter in model.policy.parameters())
        print(
            f"widths {widths[0]}/{widths[1]}: {parameters} parameters, "
            f"{1e3 * statistics.median(iterations[widths]):.0f} ms per iteration, "
            f"{1e3 * statistics.median(spent) / model.gradient_steps:.1f} ms per update (medians)"
        )


if __name__ == "__main__":
    main()
