"""Level-Based Foraging (the ``lbforaging`` package) as a joint env of the package.

``pip install -c constraints.txt -e ".[lbf]"`` (from the checkout) installs ``lbforaging``; importing
:mod:`sb3_gaxnet` registers
:data:`FORAGING_ID`, LBF's ``Foraging-8x8-2p-2f-coop-v3`` (2 agents and 2 foods on an 8 x 8 grid,
every food needs both agents, 50 steps, full sight), as a joint env.

LBF is a Gymnasium env over ``Tuple`` spaces, not a PettingZoo one: :class:`ForagingParallelEnv`
is the adapter (one agent per entry of the tuples), which :class:`~sb3_gaxnet.PettingZooJointEnv`
then wraps like any parallel env, decentralised. The adapter also separates LBF's ``done``: an
episode whose food is all collected is *terminated*, one that reaches the step limit first is
*truncated* (LBF reports both as done, which would make a learner treat the time limit as an end
of the task). Each agent's observation is ``[food (x, y, level) x F, itself (x, y, level), the
others (x, y, level) x (P-1)]``; the attention policies' pairwise features are where the other
agents are relative to it and their levels (:func:`foraging_pair_features`).

**A food slot without a food.** LBF observes a food slot with no food in it (a food collected, or one out of
sight) as ``(-1, -1, 0)``: a position off the grid, past its top-left corner. A policy that has learnt to walk
toward the foods' positions then walks into the top wall after the first food: QMIX trained 850 000 steps on
the coop task collected both foods in none of 100 greedy episodes, and the *same* network, shown the remaining food
in the empty slot, in 42 (mean return 0.425 against 0.635; ``docs/results/probes/lbf_empty_slot.py``,
``docs/results/diagnosis/README.md``, "LBF's empty food slot"). So the adapter's default
(``empty_food="repeat"``) fills an empty slot with the first food in view: the slots always hold foods, and
nothing is lost (two foods never share a cell, so a repeat is told apart from a second food).
``empty_food="lbf"`` keeps LBF's own observation, as EPyMARL's results use it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from sb3_gaxnet.common.wrappers import PettingZooJointEnv

FORAGING_ID = "LBF-Foraging-8x8-2p-2f-coop-v3"
_LBF_ID = "Foraging-8x8-2p-2f-coop-v3"
#: The observations of an empty food slot :class:`ForagingParallelEnv` offers (its ``empty_food``).
EMPTY_FOOD = ("repeat", "lbf")


class ForagingParallelEnv(ParallelEnv):
    """An LBF env (a Gymnasium env with ``Tuple`` spaces) as a PettingZoo ``ParallelEnv``.

    :param env_id: an LBF id (``Foraging-...-v3``); partial-sight ids (``-2s``) list the players an
        agent sees first, so row j of its observation is not always the same agent
    :param empty_food: how a food slot without a food is observed: ``"repeat"`` (default) as the first food in view
        (none in view: LBF's ``(-1, -1, 0)``), ``"lbf"`` as LBF's ``(-1, -1, 0)``
    :param kwargs: keywords of LBF's ``ForagingEnv``
    """

    metadata = {"name": "lbforaging_v3", "render_modes": []}

    def __init__(self, env_id: str = _LBF_ID, empty_food: str = "repeat", **kwargs) -> None:
        if empty_food not in EMPTY_FOOD:
            raise ValueError(f"empty_food must be one of {EMPTY_FOOD}, got {empty_food!r}")
        try:
            import lbforaging  # noqa: F401  (registers the Foraging ids)
        except ImportError as error:
            raise ImportError(
                f"{env_id} needs lbforaging: pip install -c constraints.txt -e '.[lbf]' (from the checkout)"
            ) from error
        self.env = gym.make(env_id, **kwargs).unwrapped  # LBF ends episodes itself; no Gymnasium checker on Tuple rewards
        self.possible_agents = [f"agent_{i}" for i in range(self.env.n_agents)]
        self.agents: list[str] = []
        self.max_cycles = int(self.env._max_episode_steps)
        self.empty_food = empty_food

    def _observe(self, observations) -> dict[str, np.ndarray]:
        """Each agent's observation, its empty food slots filled as ``empty_food`` says."""
        observations = [np.array(own, dtype=np.float32) for own in observations]
        if self.empty_food == "repeat":
            for own in observations:
                foods = own[: 3 * self.env.max_num_food].reshape(-1, 3)  # a view: filled in place
                empty = foods[:, 2] == 0
                if empty.any() and not empty.all():
                    foods[empty] = foods[~empty][0]
        return dict(zip(self.agents, observations))

    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self.env.observation_space[self.possible_agents.index(agent)]

    def action_space(self, agent: str) -> gym.spaces.Discrete:
        return self.env.action_space[self.possible_agents.index(agent)]

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, info = self.env.reset(seed=seed, options=options)
        self.agents = self.possible_agents[:]
        return self._observe(observations), {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict[str, int]):
        observations, rewards, done, _, info = self.env.step(tuple(int(actions[agent]) for agent in self.agents))
        terminated = bool(done and self.env.field.sum() == 0)  # every food collected
        truncated = bool(done and not terminated)  # the step limit
        agents = self.agents
        observed = self._observe(observations)
        self.agents = [] if done else agents
        return (
            observed,
            {agent: float(reward) for agent, reward in zip(agents, rewards)},
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            {agent: dict(info) for agent in agents},
        )


def foraging_pair_features(own: np.ndarray, n: int, n_agents: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Agent ``n``'s view of each other agent from its own LBF observation: ``(dx, dy, level)`` relative
    to it, ``(N-1, 3)``, observable where LBF placed the agent (an unseen one has position -1)."""
    players = own[len(own) - 3 * n_agents :].reshape(n_agents, 3)
    me, others = players[0], players[1:]
    seen = (others[:, 0] >= 0).astype(np.float32)
    relative = np.concatenate([others[:, :2] - me[:2], others[:, 2:]], axis=1) * seen[:, None]
    return relative, seen


def make_foraging(
    reward: str = "sum", pair_features: bool = True, time_feature: bool = True, empty_food: str = "repeat"
) -> PettingZooJointEnv:
    """LBF's ``Foraging-8x8-2p-2f-coop-v3`` as a joint env (the entry point of :data:`FORAGING_ID`).

    :param reward: how the agents' rewards become the team reward: ``"sum"`` (LBF's usual return), ``"mean"``
    :param pair_features: give the attention policies the other agent's relative position and level
    :param time_feature: the remaining time as an input, and the time limit a termination (``PettingZooJointEnv``;
        default True; False: the env's own observation)
    :param empty_food: how a food slot without a food is observed (:class:`ForagingParallelEnv`)
    """
    pairs = foraging_pair_features if pair_features else None
    parallel_env = ForagingParallelEnv(empty_food=empty_food)
    return PettingZooJointEnv(parallel_env, pair_features=pairs, reward=reward, time_feature=time_feature)


def register_envs() -> None:
    """Register :data:`FORAGING_ID` (lbforaging is imported only when the env is made)."""
    from gymnasium.envs.registration import register, registry

    if FORAGING_ID not in registry:
        register(id=FORAGING_ID, entry_point="sb3_gaxnet.lbf:make_foraging")
