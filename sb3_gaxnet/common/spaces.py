"""The joint observation contract shared by every multi-agent learner of the package.

A joint env has a ``Dict`` observation with ``own (N, D_own)``, ``others (N, N-1, D_pair)``,
``observable (N, N-1)``, ``state (D_state,)`` and optionally ``action_mask (N, A)``, and a
``MultiDiscrete([A] * N)`` action space (``docs/algorithm.rst``, section Observation contract).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from gymnasium import spaces

REQUIRED_KEYS = ("own", "others", "observable", "state")
OPTIONAL_KEYS = ("action_mask",)

CONTRACT = (
    "a Dict observation with Box entries own (N, D_own), others (N, N-1, D_pair), observable (N, N-1), "
    "state (D_state,) and optionally action_mask (N, A), and a MultiDiscrete([A] * N) action space "
    "(wrap a PettingZoo parallel env with sb3_gaxnet.PettingZooJointEnv to get one)"
)


def other_agents(n_agents: int) -> np.ndarray:
    """The contract's pair index, ``(N, N-1)``: row n lists agent n's other agents in increasing order, so that
    ``others[..., n, j, :]`` and ``observable[..., n, j]`` describe agent ``m = j + (j >= n)``."""
    if n_agents < 1:
        raise ValueError(f"n_agents must be >= 1, got {n_agents}")
    j = np.arange(n_agents - 1)[None, :]
    return j + (j >= np.arange(n_agents)[:, None])


@dataclasses.dataclass(frozen=True)
class JointSpaces:
    """The sizes of a joint env (N agents, A actions, feature widths)."""

    n_agents: int
    n_actions: int
    own_dim: int
    pair_dim: int
    state_dim: int
    has_action_mask: bool

    @property
    def flat_dim(self) -> int:
        """Width of the flat per-agent observation concat(own, flatten(concat(others, observable)))."""
        return self.own_dim + (self.n_agents - 1) * (self.pair_dim + 1)

    @classmethod
    def from_spaces(cls, observation_space: spaces.Space, action_space: spaces.Space, algorithm: str = "GAXNetQMIX"):
        """Read the sizes, or raise a ``ValueError`` that says what is supported."""

        def fail(problem: str) -> ValueError:
            return ValueError(f"{algorithm} supports {CONTRACT}; {problem}")

        if not isinstance(action_space, spaces.MultiDiscrete) or action_space.nvec.ndim != 1:
            raise fail(f"got action space {action_space}")
        if len(set(action_space.nvec.tolist())) != 1:
            raise fail(f"every agent needs the same number of actions, got nvec={action_space.nvec.tolist()}")
        if not isinstance(observation_space, spaces.Dict):
            raise fail(f"got observation space {observation_space}")
        keys = set(observation_space.spaces)
        missing = [key for key in REQUIRED_KEYS if key not in keys]
        unknown = sorted(keys - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
        if missing or unknown:
            raise fail(f"observation keys {sorted(keys)} lack {missing} or have unknown {unknown}")
        for key in keys:
            if not isinstance(observation_space[key], spaces.Box):
                raise fail(f"observation {key!r} is {observation_space[key]}, not a Box")
        n, n_actions = len(action_space.nvec), int(action_space.nvec[0])
        own, others = observation_space["own"].shape, observation_space["others"].shape
        expected = {
            "own": own[:1] == (n,) and len(own) == 2,
            "others": len(others) == 3 and others[:2] == (n, n - 1),
            "observable": observation_space["observable"].shape == (n, n - 1),
            "state": len(observation_space["state"].shape) == 1,
            "action_mask": "action_mask" not in keys or observation_space["action_mask"].shape == (n, n_actions),
        }
        bad = [key for key, ok in expected.items() if not ok]
        if bad:
            shapes = {key: observation_space[key].shape for key in sorted(keys)}
            raise fail(f"with N={n} agents and A={n_actions} actions the shapes of {bad} do not fit: {shapes}")
        return cls(
            n_agents=n,
            n_actions=n_actions,
            own_dim=own[1],
            pair_dim=others[2],
            state_dim=observation_space["state"].shape[0],
            has_action_mask="action_mask" in keys,
        )


def pair_transpose_index(n_agents: int) -> np.ndarray:
    """Index that transposes per-pair values stored as ``(N, N-1)`` (agent n, its j-th other agent m).

    ``x.reshape(N * (N-1))[index].reshape(N, N-1)[n, j] == x[m, k]``, where m is n's j-th other
    agent and k is n's position among m's others: entry (n, m) receives what m holds about n.
    """
    others = other_agents(n_agents)  # m = others[n, j]
    receiver = np.arange(n_agents)[:, None]
    position = receiver - (receiver > others)  # k: n's position among m's others
    return (others * (n_agents - 1) + position).reshape(-1)
