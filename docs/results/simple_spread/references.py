"""Two scripted references for MPESimpleSpread-v4 on the benchmark's final-evaluation episodes (seeds 20 000 to
20 099): every agent doing nothing, and agent i driving to landmark i (a fixed assignment, no coordination).
Run from the repository root: python docs/results/simple_spread/references.py (writes references.md here)."""

from pathlib import Path

import numpy as np

from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID, FixedAssignmentPolicy
from sb3_gaxnet.reproduce.runs import FINAL_SEED
from sb3_gaxnet.tasks import evaluate_returns


class NoOp:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(observation["own"].shape[:-1], np.int64), None


if __name__ == "__main__":
    rows = ["| reference | return (mean over 100 episodes) |", "| --- | --- |"]
    for name, policy in (("every agent does nothing", NoOp()), ("agent i drives to landmark i", FixedAssignmentPolicy())):
        rows.append(f"| {name} | {evaluate_returns(policy, SIMPLE_SPREAD_ID, 100, FINAL_SEED).mean():.1f} |")
    table = "\n".join(rows) + "\n"
    (Path(__file__).parent / "references.md").write_text(table)
    print(table)
