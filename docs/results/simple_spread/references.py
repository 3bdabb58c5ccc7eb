"""Two scripted references for MPESimpleSpread-v4 on the benchmark's final-evaluation episodes (seeds 20 000 to
20 099): every agent doing nothing, and agent i driving to landmark i (a fixed assignment, no coordination).
Run from the repository root: python docs/results/simple_spread/references.py (writes references.md here)."""

from pathlib import Path

import numpy as np

from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID
from sb3_gaxnet.reproduce.cooperative import evaluate_returns
from sb3_gaxnet.reproduce.runs import FINAL_SEED


class NoOp:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(observation["own"].shape[:-1], np.int64), None


class FixedAssignment:
    """Agent i moves (MPE's actions: 1 -x, 2 +x, 3 -y, 4 +y) towards landmark i, braking with its velocity."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        own = observation["own"]  # (B, N, 18): velocity, position, landmarks relative, ...
        n = own.shape[1]
        target = np.stack([own[:, i, 4 + 2 * i : 6 + 2 * i] for i in range(n)], axis=1) - 0.5 * own[..., 0:2]
        along_x = np.abs(target[..., 0]) > np.abs(target[..., 1])
        actions = np.where(along_x, np.where(target[..., 0] > 0, 2, 1), np.where(target[..., 1] > 0, 4, 3))
        return np.where(np.abs(target).max(axis=-1) < 0.05, 0, actions), None


if __name__ == "__main__":
    rows = ["| reference | return (mean over 100 episodes) |", "| --- | --- |"]
    for name, policy in (("every agent does nothing", NoOp()), ("agent i drives to landmark i", FixedAssignment())):
        rows.append(f"| {name} | {evaluate_returns(policy, SIMPLE_SPREAD_ID, 100, FINAL_SEED).mean():.1f} |")
    table = "\n".join(rows) + "\n"
    (Path(__file__).parent / "references.md").write_text(table)
    print(table)
