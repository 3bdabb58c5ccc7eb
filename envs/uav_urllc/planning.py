"""The ceiling of the task: an exact per-episode upper bound of the team return, and a clairvoyant policy.

The team reward is the sum of the UAVs' parts (:func:`uav_urllc.core.agent_rewards`): UAV n earns its
target term r^{n,c}_t, which depends on its own positions and the user's only, plus the collision
penalty of every other UAV closer than d_i. Collisions are the only term that couples UAVs, and they
only lower the return (``collision_penalty <= 0``). The user's trajectory depends on the seed alone,
never on the UAVs' moves. So the sum over UAVs of each UAV's best return alone (its target terms,
the user's trajectory known) bounds the team return of every policy on that episode
(``docs/task.rst``, section The ceiling).

Each UAV's best return alone is an exact dynamic programme over the positions its eight moves can
reach in T slots (:func:`reachable_lattice`). Axis moves change a coordinate by the step s and
diagonal ones by s / sqrt(2), incommensurate lengths, and clipping at the walls decouples the two
coordinates of a diagonal move; so the reachable set is not a square lattice of (2T + 1)^2 points
but up to about 60 000 points after 20 slots from a corner (277 000 over the episode).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from uav_urllc.config import UAVURLLCConfig
from uav_urllc.core import ACTION_VECTORS, UAVURLLCCore, agent_rewards

#: Positions are merged on a grid of ``grid_size / 2**30`` (3.5 um on the default grid): far below the
#: distance between two distinct reachable points (decimetres at least in some coordinate), far above the
#: float drift between two paths to the same point (1e-12 m). Two paths that round apart merely give one
#: point two entries.
_CELLS = 2**30

#: The pair distances of a UAV alone, for :func:`~uav_urllc.core.agent_rewards`: no other UAV, no collision term.
_ALONE = np.zeros((1, 1))


@dataclasses.dataclass(frozen=True)
class Lattice:
    """The positions one UAV can reach: ``points[t]``, ``(P_t, 2)``, after t slots (``points[0]`` is the
    start), and ``successors[t]``, ``(P_t, 8)``, the index in ``points[t + 1]`` each move leads to."""

    points: list[np.ndarray]
    successors: list[np.ndarray]


def reachable_lattice(config: UAVURLLCConfig, start: np.ndarray) -> Lattice:
    """Every position a UAV starting at ``start`` can reach in each of the episode's slots.

    Moves are applied with the simulator's arithmetic (``clip(l + step * u(a), 0, L)``); a point
    reached along several paths is kept once, at the coordinates of its first path.

    :param config: the task (step, grid and episode length)
    :param start: the UAV's initial position ``(2,)``
    """
    steps, side = ACTION_VECTORS * config.uav_step, config.grid_size
    points, successors = [np.asarray(start, dtype=np.float64).reshape(1, 2)], []
    for _ in range(config.episode_length):
        moved = np.clip(points[-1][:, None, :] + steps, 0.0, side).reshape(-1, 2)
        cells = np.rint(moved * (_CELLS / side)).astype(np.int64)
        _, first, index = np.unique(cells[:, 0] * (_CELLS + 1) + cells[:, 1], return_index=True, return_inverse=True)
        points.append(moved[first])
        successors.append(index.reshape(-1, 8))
    return Lattice(points, successors)


def episode_trajectories(config: UAVURLLCConfig, seeds: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The UAVs' start positions ``(E, N, 2)`` and the user's trajectory ``(E, T + 1, 2)`` of the episodes
    that ``env.reset(seed=seeds[i])`` starts, played by the simulator itself (with any moves: the user's
    path does not depend on them)."""
    core = UAVURLLCCore(config, len(seeds))
    core.seed(list(seeds))
    core.reset()
    start, target = core.positions.copy(), [core.target.copy()]
    moves = np.zeros((len(seeds), config.n_uavs), dtype=np.int64)
    for _ in range(config.episode_length):
        core.step(moves)
        target.append(core.target.copy())
    return start, np.stack(target, axis=1)


def best_plan(
    config: UAVURLLCConfig, lattice: Lattice, target: np.ndarray, others: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """One UAV's best return over an episode and the moves that earn it, by backward induction on ``lattice``.

    The return is the sum of the UAV's target terms r^{n,c}_t and, with ``others``, of the collision
    penalties of its meetings with those UAVs, counted for both UAVs of a pair (the team's cost).
    Among equally good moves the first (lowest index) is taken.

    :param config: the task
    :param lattice: the UAV's reachable positions (:func:`reachable_lattice`)
    :param target: the user's trajectory ``(T + 1, 2)``
    :param others: positions ``(T + 1, K, 2)`` of UAVs whose moves are fixed (default: none)
    :return: the best return and the moves ``(T,)``
    """
    distance = [np.linalg.norm(target[t] - points, axis=-1) for t, points in enumerate(lattice.points)]
    value, choices = np.zeros(len(lattice.points[-1])), []
    for t in reversed(range(config.episode_length)):
        after = value
        if others is not None:
            gaps = np.linalg.norm(lattice.points[t + 1][:, None, :] - others[t + 1], axis=-1)
            after = after + 2 * config.collision_penalty * (gaps < config.collision_distance).sum(axis=-1)
        successor = lattice.successors[t]
        q = agent_rewards(config, distance[t + 1][successor], distance[t][:, None], _ALONE) + after[successor]
        choices.append(q.argmax(axis=-1))
        value = np.take_along_axis(q, choices[-1][:, None], axis=-1)[:, 0]
    point, moves = 0, []
    for successor, choice in zip(lattice.successors, reversed(choices)):
        moves.append(choice[point])
        point = successor[point, moves[-1]]
    return float(value[0]), np.array(moves, dtype=np.int64)


def fly(config: UAVURLLCConfig, start: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """Positions ``(..., T + 1, 2)`` of UAVs starting at ``start`` ``(..., 2)`` with the moves ``(..., T)``,
    computed as the simulator does."""
    steps, path = ACTION_VECTORS * config.uav_step, [np.asarray(start, dtype=np.float64)]
    for move in np.moveaxis(moves, -1, 0):
        path.append(np.clip(path[-1] + steps[move], 0.0, config.grid_size))
    return np.stack(path, axis=-2)


@dataclasses.dataclass(frozen=True)
class EpisodePlans:
    """Open-loop plans of every UAV for a batch of seeded episodes (E episodes, T slots, N UAVs).

    :param config: the task planned for
    :param seeds: the episodes' seeds ``(E,)``
    :param actions: the planned moves ``(E, T, N)``
    :param positions: where they take the UAVs ``(E, T + 1, N, 2)``, start included
    :param target: the user's trajectory ``(E, T + 1, 2)``
    :param values: ``(E, N)`` what each UAV's plan was chosen to maximise: its target terms, less, when
        planned to avoid the UAVs before it, the cost of its collisions with them
    """

    config: UAVURLLCConfig
    seeds: np.ndarray
    actions: np.ndarray
    positions: np.ndarray
    target: np.ndarray
    values: np.ndarray

    @property
    def returns(self) -> np.ndarray:
        """``(E, N)`` each UAV's return when the plans are flown together, as the simulator pays it
        (:func:`~uav_urllc.core.agent_rewards`, collisions included, summed over the slots)."""
        d = np.linalg.norm(self.target[:, :, None, :] - self.positions, axis=-1)  # (E, T + 1, N)
        pairs = np.linalg.norm(self.positions[:, 1:, None, :, :] - self.positions[:, 1:, :, None, :], axis=-1)
        return agent_rewards(self.config, d[:, 1:], d[:, :-1], pairs).sum(axis=1)


def plan_episodes(config: UAVURLLCConfig, seeds: Sequence[int], avoid_collisions: bool = False) -> EpisodePlans:
    """Every UAV's optimal plan for each of the episodes seeded ``seeds``, the user's trajectory known.

    Without ``avoid_collisions`` each UAV plans alone: ``values`` are the UAVs' best returns alone, whose
    sum is the episode's upper bound. With it the UAVs plan one after the other (prioritised planning),
    each against the fixed plans of those before it, so that ``values.sum(-1)`` is the team return of
    the joint plan (a collision is planned only where avoiding it costs more).

    :param config: the task
    :param seeds: episode seeds, as for ``env.reset(seed=...)``
    :param avoid_collisions: plan each UAV against the plans of the UAVs before it
    """
    if len(seeds) == 0:
        raise ValueError("seeds must hold at least one episode seed, got none")
    start, target = episode_trajectories(config, seeds)
    (episodes, n), length = start.shape[:2], config.episode_length
    actions, values = np.zeros((episodes, length, n), dtype=np.int64), np.zeros((episodes, n))
    positions = np.zeros((episodes, length + 1, n, 2))
    for uav in range(n):
        starts, group = np.unique(start[:, uav], axis=0, return_inverse=True)
        for g, point in enumerate(starts):  # one lattice per start, for the episodes that share it (a corner: all)
            lattice = reachable_lattice(config, point)
            for episode in np.flatnonzero(group == g):
                others = positions[episode, :, :uav] if avoid_collisions else None
                values[episode, uav], actions[episode, :, uav] = best_plan(config, lattice, target[episode], others)
        positions[:, :, uav] = fly(config, start[:, uav], actions[:, :, uav])
    return EpisodePlans(config, np.array(seeds), actions, positions, target, values)


def upper_bounds(config: UAVURLLCConfig, seeds: Sequence[int]) -> np.ndarray:
    """The upper bound of the team return of each episode seeded ``seeds``: the sum over UAVs of each
    UAV's best return alone (:func:`plan_episodes`), ``(E,)``.

    :raises ValueError: if ``collision_penalty > 0`` (collisions would then raise the return)
    """
    if config.collision_penalty > 0:
        raise ValueError(
            f"the bound needs collision_penalty <= 0 (collisions only lower the return), got {config.collision_penalty}"
        )
    return plan_episodes(config, seeds).values.sum(axis=-1)


def upper_bound(config: UAVURLLCConfig, seed: int) -> float:
    """The upper bound of the team return of the episode that ``env.reset(seed=seed)`` starts (:func:`upper_bounds`)."""
    return float(upper_bounds(config, [seed])[0])


class ClairvoyantPolicy:
    """Flies plans made knowing each episode's user trajectory in advance (:func:`plan_episodes`): a
    reference no policy that reads only its observations can be expected to reach.

    It plays exactly the episodes seeded ``seeds``, environment i of the batch ``seeds[i]``, from
    their first slot (``sb3_gaxnet.evaluation.evaluate(policy, n, seed=s)`` plays ``range(s, s + n)``),
    and raises a ``ValueError`` when an observation shows other positions than planned (another
    seed, an auto-reset episode, or another config). It follows SB3's ``predict``; ``state`` carries
    the slots played, ``(E,)``, and ``episode_start`` restarts them.

    :param config: the task (default: the paper's)
    :param seeds: the seeds of the episodes it plays, one per environment of the batch
    :param avoid_collisions: plan the UAVs one after the other, each against the plans of the UAVs
        before it (default); else every UAV flies its plan alone, which may collide
    """

    def __init__(
        self, config: UAVURLLCConfig | None = None, seeds: Sequence[int] = (0,), avoid_collisions: bool = True
    ) -> None:
        self.config = config or UAVURLLCConfig()
        self.plans = plan_episodes(self.config, seeds, avoid_collisions)

    def predict(self, observation: dict[str, np.ndarray], state=None, episode_start=None, deterministic: bool = True):
        """The planned moves of the slot each episode is at.

        :param observation: the joint observation, batched ``(E, ...)`` or of one environment
        :param state: the slots played ``(E,)``, as the last call returned it (None: 0)
        :param episode_start: ``(E,)`` bools; true restarts an episode's slot count
        :param deterministic: ignored (the plans are deterministic)
        :return: the moves ``(E, N)`` (``(N,)`` unbatched) and the slots played after them
        """
        plans, cfg = self.plans, self.config
        own = np.asarray(observation["own"], dtype=np.float64)
        batched = own.ndim == 3
        own = own if batched else own[None]
        episodes = len(plans.seeds)
        if len(own) != episodes:
            raise ValueError(f"ClairvoyantPolicy planned {episodes} episodes, got a batch of {len(own)}")
        slot = np.zeros(episodes, dtype=np.int64) if state is None else np.asarray(state, dtype=np.int64)
        if episode_start is not None:
            slot = np.where(np.asarray(episode_start, dtype=bool).reshape(-1), 0, slot)
        if (slot >= cfg.episode_length).any():
            raise ValueError(f"ClairvoyantPolicy planned {cfg.episode_length} slots per episode, got slots {slot.tolist()}")
        unit = cfg.grid_size if cfg.normalize_obs else 1.0
        rows = np.arange(episodes)
        position, target = own[..., 0:2] * unit, (own[..., 0:2] + own[..., 2:4]) * unit
        tolerance = 1e-6 * cfg.grid_size  # observations are float32
        planned = np.isclose(position, plans.positions[rows, slot], rtol=0, atol=tolerance).all(axis=(1, 2))
        planned &= np.isclose(target, plans.target[rows, slot, None], rtol=0, atol=tolerance).all(axis=(1, 2))
        if not planned.all():
            off = np.flatnonzero(~planned)
            raise ValueError(
                f"episodes {off.tolist()} of the batch are not the planned ones (seeds {plans.seeds[off].tolist()}) at "
                f"slots {slot[off].tolist()}: play the planned seeds from their first slot, with the planned config"
            )
        actions = plans.actions[rows, slot]
        return (actions if batched else actions[0]), slot + 1
