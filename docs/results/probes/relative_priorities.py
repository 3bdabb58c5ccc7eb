"""Probe: prioritised replay in no unit of the reward. Does LBF need the reward scale for its priorities?

The package's prioritised replay (:class:`~sb3_gaxnet.common.buffers.PrioritizedEpisodeReplayBuffer`) gives a new
episode the largest priority seen so far, starting at 1, and adds 1e-3 to every priority: both are in the reward's
units. LBF's mean absolute TD errors are near 0.01 for an episode with a food and far below for one without, so
unscaled every new episode is drawn as if it had a TD error of 1 (about 100 times a food episode's), and the floor
flattens the rest. This buffer gives a new episode the largest priority *stored*, and adds ``relative_eps`` times
the batch's mean priority instead, so that a reward's units change nothing.

Run from the repository root like ``gaxnet_rule.py`` (same arguments; the overrides are applied with this buffer):
``python docs/results/probes/relative_priorities.py NAME 'JSON' SEED --learner qmix --env LBF-Foraging-8x8-2p-2f-coop-v3
--hparams defaults [--budget N]``; runs go to ``benchmark_runs_probes/NAME/``.
"""

import json
import runpy
import sys
from pathlib import Path

import numpy as np

from sb3_gaxnet.common.buffers import REPLAY_BUFFERS, PrioritizedEpisodeReplayBuffer


class RelativePriorities(PrioritizedEpisodeReplayBuffer):
    """Prioritised replay whose new-episode priority and floor are relative to the stored priorities."""

    def __init__(self, *args, relative_eps: float = 0.01, **kwargs) -> None:
        super().__init__(*args, priority_eps=0.0, **kwargs)
        self.relative_eps = relative_eps

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        priorities = np.asarray(priorities, dtype=np.float64)
        super().update_priorities(indices, priorities + self.relative_eps * max(float(priorities.mean()), 1e-12))
        self.max_priority = float(self.priorities[: self.n_episodes].max())


REPLAY_BUFFERS["RelativePriorities"] = RelativePriorities
sys.argv[2] = json.dumps({**json.loads(sys.argv[2]), "replay_buffer_class": "RelativePriorities"})
runpy.run_path(str(Path(__file__).with_name("gaxnet_rule.py")), run_name="__main__")
