"""Behaviour kept across refactors: a GAXNet run and a QMIX run with the recommended rule (the ``*_tuned``
Zoo files: QMIX mixer, TD(lambda), prioritised replay, potential shaping, the per-agent TD loss) end with the
weights recorded before the learning rule was split into parts.

The reference (``data/recommended_rule_weights.json``: each parameter tensor's sum and sum of absolute values)
was written by this file's ``--write`` with the code before that change (commit 4c329ad) and torch 2.13.0 on
x86_64; a change that alters what these runs compute fails here. Rewrite it only for a change that means to
alter the learning rule, and say so in the changelog.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th

from sb3_gaxnet import QMIX, GAXNetQMIX
from sb3_gaxnet.zoo import constructor_arguments, load_hyperparams
from uav_urllc import make_uav_vec_env

REFERENCE = Path(__file__).with_name("data") / "recommended_rule_weights.json"
RUNS = {"gaxnet": (GAXNetQMIX, "gaxnet_qmix_tuned"), "qmix": (QMIX, "qmix_tuned")}
# small enough for the default suite: 2 envs, 30 episodes, 2 updates of 8 episodes per rollout
SMALL = {"batch_size": 8, "buffer_size": 40, "gradient_steps": 2, "target_update_interval": 10}


def _fingerprint(name: str) -> dict[str, list[float]]:
    th.manual_seed(0)
    algorithm, zoo_file = RUNS[name]
    params, _, env_kwargs = constructor_arguments(load_hyperparams(zoo_file, "UAVURLLC-v0"))
    model = algorithm(env=make_uav_vec_env(2, seed=0, **env_kwargs), seed=0, **{**params, **SMALL})
    model.learn(600)
    return {key: [float(value.sum()), float(value.abs().sum())] for key, value in model.policy.state_dict().items()}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_recommended_rule_ends_with_the_recorded_weights(name):
    th.set_num_threads(1)
    reference = json.loads(REFERENCE.read_text())[name]
    got = _fingerprint(name)
    assert sorted(got) == sorted(reference)
    for key, (total, absolute) in reference.items():
        np.testing.assert_allclose(got[key], [total, absolute], rtol=1e-4, atol=1e-4, err_msg=key)


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    th.set_num_threads(1)
    REFERENCE.write_text(json.dumps({name: _fingerprint(name) for name in sorted(RUNS)}, indent=1) + "\n")
