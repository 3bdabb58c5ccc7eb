"""MPE's cooperative navigation (``simple_spread`` of the ``mpe2`` package) as a joint env of the package.

``pip install -c constraints.txt -e ".[mpe]"`` (from the checkout) installs ``mpe2``; importing :mod:`sb3_gaxnet` registers the
Gymnasium id :data:`SIMPLE_SPREAD_ID`, so that ``GAXNetQMIX("MPESimpleSpread-v4")``, the Zoo files
and ``python -m sb3_gaxnet.reproduce.cooperative`` work on it like on the UAV task.

The task: N agents (3) and N landmarks, 25 steps, 5 discrete moves; each agent's reward is the
team's (minus the sum over landmarks of the nearest agent's distance) and its own collision
penalty, weighted by ``local_ratio`` (``docs/reproducing.rst``, section A standard benchmark: MPE).

The joint env is decentralised (:class:`~sb3_gaxnet.PettingZooJointEnv`): each agent's inputs come
from its own observation, ``[velocity (2), position (2), landmarks relative (2N), other agents
relative (2(N-1)), communication (2(N-1))]``. The attention policies' pairwise features are the
other agents' relative positions, read from that observation (:func:`spread_pair_features`).
"""

from __future__ import annotations

import numpy as np

from sb3_gaxnet.common.wrappers import PettingZooJointEnv

SIMPLE_SPREAD_ID = "MPESimpleSpread-v4"


def spread_pair_features(own: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The other agents' positions relative to agent ``n`` (``(N-1, 2)``, every one observable), from
    ``n``'s own ``simple_spread`` observation of ``6N`` values (other agents in increasing order, as
    :class:`~sb3_gaxnet.PettingZooJointEnv` orders them)."""
    n_agents, rest = divmod(own.shape[0], 6)
    if rest or n_agents < 2:
        raise ValueError(f"a simple_spread observation of N >= 2 agents has 6N values, got {own.shape[0]}")
    start = 4 + 2 * n_agents  # after velocity, position and the N landmarks
    others = own[start : start + 2 * (n_agents - 1)].reshape(n_agents - 1, 2)
    return others, np.ones(n_agents - 1, np.float32)


def make_simple_spread(
    N: int = 3,  # mpe2 names it N
    max_cycles: int = 25,
    local_ratio: float = 0.5,
    reward: str = "sum",
    pair_features: bool = True,
    render_mode: str | None = None,
    time_feature: bool = True,
) -> PettingZooJointEnv:
    """``mpe2.simple_spread_v4`` with discrete actions, wrapped by :class:`~sb3_gaxnet.PettingZooJointEnv`
    (the entry point of :data:`SIMPLE_SPREAD_ID`).

    :param N: agents (and landmarks)
    :param max_cycles: steps per episode
    :param local_ratio: weight of each agent's own collision penalty against the team reward
    :param reward: how the agents' rewards become the team reward: ``"sum"`` (MPE's usual return), ``"mean"``
    :param pair_features: give the attention policies the other agents' relative positions
        (:func:`spread_pair_features`); ``False``: each agent's own observation only
    :param render_mode: mpe2's (``"rgb_array"`` or ``None``)
    :param time_feature: the remaining time as an input, and the time limit a termination (``PettingZooJointEnv``;
        default True; False: the env's own observation)
    """
    try:
        from mpe2 import simple_spread_v4
    except ImportError as error:
        raise ImportError(
            f"{SIMPLE_SPREAD_ID} needs mpe2: pip install -c constraints.txt -e '.[mpe]' (from the checkout)"
        ) from error
    env = simple_spread_v4.parallel_env(
        N=N, max_cycles=max_cycles, local_ratio=local_ratio, continuous_actions=False, render_mode=render_mode
    )
    pairs = spread_pair_features if pair_features else None
    return PettingZooJointEnv(env, max_cycles, pair_features=pairs, reward=reward, time_feature=time_feature)


def register_envs() -> None:
    """Register :data:`SIMPLE_SPREAD_ID` (mpe2 is imported only when the env is made)."""
    from gymnasium.envs.registration import register, registry

    if SIMPLE_SPREAD_ID not in registry:
        register(id=SIMPLE_SPREAD_ID, entry_point="sb3_gaxnet.mpe:make_simple_spread")


class FixedAssignmentPolicy:
    """MPE cooperative navigation's scripted reference: agent i moves towards landmark i, with no
    coordination (-36.6 on the 100 final episodes), braking with its velocity. It reads each agent's own
    ``simple_spread`` observation (velocity, position, landmarks relative, ...; the layout above) and
    takes MPE's discrete moves (0 stay, 1 -x, 2 +x, 3 -y, 4 +y)."""

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        own = observation["own"]  # (B, N, 6N)
        n = own.shape[1]
        target = np.stack([own[:, i, 4 + 2 * i : 6 + 2 * i] for i in range(n)], axis=1) - 0.5 * own[..., 0:2]
        along_x = np.abs(target[..., 0]) > np.abs(target[..., 1])
        actions = np.where(along_x, np.where(target[..., 0] > 0, 2, 1), np.where(target[..., 1] > 0, 4, 3))
        return np.where(np.abs(target).max(axis=-1) < 0.05, 0, actions), None
