"""The batched simulator core: B environments stepped at once with array operations.

Every face of the task (the Gymnasium envs, the SB3 and Gymnasium vector envs, the PettingZoo env)
is a thin layer over :class:`UAVURLLCCore`. Each environment in the batch owns a counter-based
random stream keyed by its seed, so environment ``i`` of a batch seeded ``[s0, s1, ...]`` follows
exactly the trajectory of a single environment seeded ``s_i``, whatever else is in the batch.
"""

from __future__ import annotations

import secrets
from collections.abc import Sequence

import numpy as np

from uav_urllc import channel
from uav_urllc.config import MAX_UAVS, UAVURLLCConfig, lattice_shape
from uav_urllc.spaces import flatten_agent_observation, other_agents, split_agent_observation

_S = 1.0 / np.sqrt(2.0)
#: Unit vectors of the 8 compass actions: E, W, N, S, NE, NW, SE, SW.
ACTION_VECTORS = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [_S, _S], [-_S, _S], [_S, -_S], [-_S, -_S]])
ACTION_NAMES = ("E", "W", "N", "S", "NE", "NW", "SE", "SW")

#: Keys of the per-slot URLLC metrics (``docs/task.rst``, section Info keys), reported in every step's ``info``.
METRIC_KEYS = (
    "latency_s",
    "log10_error_rate",
    "error_rate",
    "serving_uav",
    "n_in_range",
    "collisions",
    "latency_ok",
    "reliability_ok",
)

#: Seeds are the keys of SplitMix64 streams: integers 0 <= seed < SEED_BOUND = 2**64, each a distinct
#: stream (larger seeds would alias smaller ones, so they are rejected, as are negative ones).
SEED_BOUND = 2**64

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


def _mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's output function (uint64 arrays wrap around silently)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


def validate_seed(seed, num_envs: int = 1) -> int:
    """``seed`` as a plain ``int``, checked for every face of the task.

    A seed is an integer (Python or numpy, not a bool) with ``0 <= seed`` and ``seed + num_envs - 1 < 2**64``
    (:data:`SEED_BOUND`), since environment i of a batch seeded ``seed`` gets ``seed + i``.

    :param seed: the seed to check (``None`` is the caller's business)
    :param num_envs: the number of consecutive seeds ``seed, seed + 1, ...`` that must all be valid
    :raises ValueError: naming the seed and the valid range otherwise
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer in [0, 2**64) or None, got {seed!r}")
    seed = int(seed)
    if num_envs <= 1:
        if not 0 <= seed < SEED_BOUND:
            raise ValueError(f"seed must be an integer in [0, 2**64) or None, got {seed!r}")
    elif not 0 <= seed <= SEED_BOUND - num_envs:
        raise ValueError(
            f"seed must be an integer with 0 <= seed and seed + {num_envs - 1} < 2**64 (environment i of "
            f"{num_envs} gets seed + i), got {seed!r}"
        )
    return seed


class BatchedRandom:
    """One SplitMix64 stream per environment, drawn for any subset of environments at once."""

    def __init__(self, num_envs: int) -> None:
        self.keys = np.zeros(num_envs, dtype=np.uint64)
        self.counters = np.zeros(num_envs, dtype=np.uint64)
        self.seed([None] * num_envs)

    def seed(self, seeds: Sequence[int | None], index: np.ndarray | None = None) -> None:
        """Restart the streams of ``index`` (default: all) from ``seeds`` (``None``: fresh entropy)."""
        index = np.arange(len(self.keys)) if index is None else np.asarray(index)
        if len(seeds) != len(index):
            raise ValueError(f"expected {len(index)} seeds, got {len(seeds)}")
        raw = [secrets.randbits(64) if seed is None else validate_seed(seed) for seed in seeds]
        self.keys[index] = _mix64(np.array(raw, dtype=np.uint64) + _GOLDEN)
        self.counters[index] = 0

    def uniform(self, index: np.ndarray, size: int) -> np.ndarray:
        """``size`` uniforms in [0, 1) for each environment in ``index``: shape (len(index), size)."""
        steps = self.counters[index, None] + np.arange(1, size + 1, dtype=np.uint64)
        self.counters[index] += np.uint64(size)
        bits = _mix64(self.keys[index, None] + steps * _GOLDEN)
        return (bits >> np.uint64(11)).astype(np.float64) * (1.0 / 2**53)

    def unread(self, index: np.ndarray, counts: np.ndarray) -> None:
        """Step the streams of ``index`` back by ``counts`` uniforms, which the next draws repeat.

        Draws are counter-based, so one draw of ``a + b`` uniforms gives the same numbers as a draw
        of ``a`` followed by a draw of ``b``; drawing ahead and unreading the surplus changes nothing.
        """
        self.counters[index] -= np.asarray(counts, dtype=np.uint64)


def initial_positions(config: UAVURLLCConfig) -> np.ndarray:
    """The deterministic start positions of ``init="corners"`` or ``"perimeter"``: shape (N, 2)."""
    n, side = config.n_uavs, config.grid_size
    if config.init == "corners":
        return np.array([[0.0, 0.0], [side, 0.0], [0.0, side], [side, side]])[:n]
    # Evenly spaced along the boundary, counter-clockwise from (0, 0).
    s = np.arange(n) * (4.0 * side / n)
    edge, offset = np.divmod(s, side)
    x = np.choose(edge.astype(int) % 4, [offset, side + 0 * offset, side - offset, 0 * offset])
    y = np.choose(edge.astype(int) % 4, [0 * offset, offset, side + 0 * offset, side - offset])
    return np.stack([x, y], axis=-1)


def placement_lattice(config: UAVURLLCConfig, limit: int = 4 * MAX_UAVS) -> np.ndarray:
    """Points of the ``init="random"`` fallback lattice (:func:`uav_urllc.config.lattice_shape`): shape (P, 2).

    Rows in increasing y, points in increasing x, every pair at least ``collision_distance`` apart,
    all in ``[0, L]^2``. Only the first rows, ``limit`` points per row at most, are listed, up to the
    row that reaches ``limit`` points in all: so there are at least ``min(limit, capacity)`` points,
    where capacity is :func:`uav_urllc.config.random_init_capacity`.
    """
    spacing, row_step, rows, even, odd = lattice_shape(config.grid_size, config.collision_distance)
    points, total = [], 0
    for r in range(rows):
        count = min(even if r % 2 == 0 else odd, limit)
        x = (0.5 * (r % 2) + np.arange(count)) * spacing
        points.append(np.stack([x, np.full(count, r * row_step)], axis=-1))
        total += count
        if total >= limit:
            break
    return np.clip(np.concatenate(points), 0.0, config.grid_size)


def agent_rewards(
    config: UAVURLLCConfig, d_target: np.ndarray, d_prev: np.ndarray, d_pairs: np.ndarray, urllc_range: float | None = None
) -> np.ndarray:
    """Each UAV's part of the paper's team reward r_t (``docs/task.rst``, section Reward), batched.

    UAV n earns r^{n,c}_t + sum_{m != n} r^{i,n,m}_t: ``reward_in_range`` when d^{n,c}_t < d_c,
    ``reward_approach`` when d_c <= d^{n,c}_t < d^{n,c}_{t-1} and ``reward_otherwise`` else, plus
    ``collision_penalty`` for every other UAV closer than d_i. The team reward is their sum.

    :param d_target: distances to the target at t, ``(B, N)``
    :param d_prev: the same at t - 1, ``(B, N)``
    :param d_pairs: inter-UAV distances at t, ``(B, N, N)``
    :param urllc_range: d_c (default: ``config.urllc_range``)
    :return: ``(B, N)``
    """
    d_c = config.urllc_range if urllc_range is None else urllc_range
    approach = np.where(d_target < d_prev, config.reward_approach, config.reward_otherwise)
    r_target = np.where(d_target < d_c, config.reward_in_range, approach)
    n = d_pairs.shape[-1]
    collisions = ((d_pairs < config.collision_distance) & ~np.eye(n, dtype=bool)).sum(axis=-1)
    return r_target + config.collision_penalty * collisions


def team_reward(
    config: UAVURLLCConfig, d_target: np.ndarray, d_prev: np.ndarray, d_pairs: np.ndarray, urllc_range: float | None = None
) -> np.ndarray:
    """The paper's team reward r_t = sum_n r^{n,c}_t + sum_n sum_{m != n} r^{i,n,m}_t, ``(B,)``: the sum
    of :func:`agent_rewards` (same arguments)."""
    return agent_rewards(config, d_target, d_prev, d_pairs, urllc_range).sum(axis=-1)


class UAVURLLCCore:
    """B environments of the UAV URLLC task, stepped together.

    Arrays are batch-first: positions ``(B, N, 2)``, actions ``(B, N)``, rewards ``(B,)``. ``step``
    does not reset finished environments: the faces decide when to call :meth:`reset`, and stepping
    an environment whose episode ended raises an error.

    :param config: the task parameters
    :param num_envs: the batch size B
    """

    def __init__(self, config: UAVURLLCConfig | None = None, num_envs: int = 1) -> None:
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.config = config = config or UAVURLLCConfig()
        self.num_envs = b = int(num_envs)
        n = config.n_uavs
        self.rng = BatchedRandom(b)
        self.urllc_range = config.urllc_range
        self._scale = 1.0 / config.grid_size if config.normalize_obs else 1.0
        # Lengths are scaled by 1 / L when normalize_obs; the time feature and the flags e^{n,m} are not.
        unscaled = np.zeros(config.flat_obs_dim, dtype=bool)
        unscaled[config.kinematic_dim : config.own_dim] = True
        unscaled[config.own_dim + config.pair_dim :: config.pair_dim + 1] = True
        self._feature_scale = np.where(unscaled, 1.0, self._scale)
        # The columns of o^n_t that enter the global state: all but the time feature (which comes once, at the end).
        self._state_columns = np.delete(np.arange(config.flat_obs_dim), np.arange(config.kinematic_dim, config.own_dim))
        self._centre = np.full(2, config.grid_size / 2)
        self._action_steps = ACTION_VECTORS * config.uav_step
        # others_index[n, j] is agent n's j-th other agent m (m != n, increasing m).
        self.others_index = other_agents(n)
        self._lattice: np.ndarray | None = None  # the init="random" fallback lattice, built when first needed

        self.positions = np.zeros((b, n, 2))
        self.prev_positions = np.zeros((b, n, 2))
        self.target = np.zeros((b, 2))
        self.prev_target = np.zeros((b, 2))
        self.t = np.zeros(b, dtype=np.int64)
        self.needs_reset = np.ones(b, dtype=bool)
        self._phase = np.zeros(b)
        self._direction = np.ones(b)
        self._waypoint = np.zeros((b, 2))
        self._flat = np.zeros((b, n, config.flat_obs_dim))
        self._prev_flat = np.zeros_like(self._flat)

    # ------------------------------------------------------------------ seeding and reset
    def seed(self, seeds: Sequence[int | None] | int | None = None) -> None:
        """Seed every environment: a sequence of B seeds, or one int ``s`` (environment i gets ``s + i``).

        Seeds are integers in ``[0, 2**64)`` (:data:`SEED_BOUND`), so ``s + B - 1`` must be below 2**64;
        ``None`` draws fresh entropy. Anything else raises a ``ValueError``.
        """
        if seeds is None:
            seeds = [None] * self.num_envs
        elif isinstance(seeds, (int, np.integer, np.bool_)):  # bools are rejected by validate_seed
            base = validate_seed(seeds, self.num_envs)
            seeds = [base + i for i in range(self.num_envs)]
        self.rng.seed(list(seeds))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Start a new episode in the environments where ``mask`` is true (default: all)."""
        index = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        if index.size == 0:
            return
        cfg = self.config
        self.t[index] = 0
        self.needs_reset[index] = False

        # Target: random phase and direction of the orbit (drawn for every motion model, so that the
        # UAV placement below sees the same stream whichever target motion is chosen).
        u = self.rng.uniform(index, 2)
        self._phase[index] = 2 * np.pi * u[:, 0]
        self._direction[index] = np.where(u[:, 1] < 0.5, -1.0, 1.0)
        if cfg.target_motion == "random_waypoint":
            self.target[index] = self._disc_points(index)
            self._waypoint[index] = self._disc_points(index)
        else:
            self.target[index] = self._target_at(index, 0)

        if cfg.init == "random":
            self.positions[index] = self._random_positions(index)
        else:
            self.positions[index] = initial_positions(cfg)

        # Values "at t - 1" are copies of t = 0.
        self.prev_positions[index] = self.positions[index]
        self.prev_target[index] = self.target[index]
        self._update_observation(index, first=True)

    def _disc_points(self, index: np.ndarray) -> np.ndarray:
        u = self.rng.uniform(index, 2)
        radius = self.config.target_orbit_radius * np.sqrt(u[:, 0])
        angle = 2 * np.pi * u[:, 1]
        return self._centre + radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    def _target_at(self, index: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        cfg = self.config
        if cfg.target_motion == "static" or cfg.target_orbit_radius == 0:
            return np.broadcast_to(self._centre, (len(index), 2)).copy()
        omega = cfg.target_speed / cfg.target_orbit_radius
        angle = self._phase[index] + self._direction[index] * omega * cfg.slot_duration * t
        return self._centre + cfg.target_orbit_radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    def _random_positions(self, index: np.ndarray, max_rounds: int = 10_000) -> np.ndarray:
        """Uniform positions, rejection-sampled one UAV at a time so every pair is >= d_i apart.

        An environment whose UAV k collides in all ``max_rounds`` draws gets its remaining UAVs from
        the fallback lattice instead (:meth:`_lattice_fallback`), so placement never fails for a valid
        config (``n_uavs`` at most :func:`uav_urllc.config.random_init_capacity`).
        """
        cfg = self.config
        positions = np.zeros((len(index), cfg.n_uavs, 2))
        active = np.arange(len(index))  # environments still rejection sampling
        for k in range(cfg.n_uavs):
            pending, rounds, chunk = active, 0, 1
            # Draw one candidate after the other, as if in a loop of max_rounds draws of 2 uniforms,
            # but in chunks of growing size (the surplus after the first hit is unread): the same
            # stream and positions as one draw at a time, without thousands of rounds for a full grid.
            while pending.size and rounds < max_rounds:
                chunk = min(chunk, max_rounds - rounds)
                draws = cfg.grid_size * self.rng.uniform(index[pending], 2 * chunk).reshape(len(pending), chunk, 2)
                gaps = np.linalg.norm(positions[pending, None, :k] - draws[:, :, None, :], axis=-1)  # (P, chunk, k)
                fits = ~(gaps < cfg.collision_distance).any(axis=-1)
                placed, first = fits.any(axis=-1), fits.argmax(axis=-1)
                positions[pending[placed], k] = draws[placed, first[placed]]
                self.rng.unread(index[pending[placed]], 2 * (chunk - 1 - first[placed]))
                pending, rounds, chunk = pending[~placed], rounds + chunk, min(2 * chunk, 1024)
            if pending.size:
                for i in pending:
                    positions[i] = self._lattice_fallback(index[i], positions[i, :k])
                active = np.setdiff1d(active, pending)
        return positions

    def _lattice_fallback(self, env: int, placed: np.ndarray) -> np.ndarray:
        """All N positions of environment ``env`` when rejection sampling failed after the ``placed`` UAVs.

        The placed UAVs stay and the others go to distinct lattice points (:func:`placement_lattice`)
        at least d_i from them, drawn uniformly from the environment's stream; if fewer such points
        are free, all N UAVs go to distinct random lattice points (there are at least N of them).
        """
        cfg = self.config
        if self._lattice is None:
            self._lattice = placement_lattice(cfg)
        lattice, n, k = self._lattice, cfg.n_uavs, len(placed)
        gaps = np.linalg.norm(lattice[:, None, :] - placed[None, :, :], axis=-1)
        free = np.flatnonzero(~(gaps < cfg.collision_distance).any(axis=-1))
        env_index = np.array([env])
        if free.size >= n - k:
            order = np.argsort(self.rng.uniform(env_index, free.size)[0], kind="stable")
            return np.concatenate([placed, lattice[free[order[: n - k]]]])
        order = np.argsort(self.rng.uniform(env_index, len(lattice))[0], kind="stable")
        return lattice[order[:n]].copy()

    # ------------------------------------------------------------------ stepping
    def validate_actions(self, actions) -> np.ndarray:
        """Return ``actions`` as an int64 ``(B, N)`` array, or raise a ``ValueError`` saying what is wrong."""
        arr = np.asarray(actions)
        expected = (self.num_envs, self.config.n_uavs)
        if arr.shape != expected:
            raise ValueError(f"actions must have shape {expected} (environments, UAVs), got {arr.shape}")
        if not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"actions must be integers in 0..7, got dtype {arr.dtype}")
        bad = (arr < 0) | (arr >= self.config.n_actions)
        if bad.any():
            raise ValueError(f"actions must be integers in 0..7, got {arr[bad].ravel()[:8].tolist()}")
        return arr.astype(np.int64, copy=False)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Move every UAV and the target one slot.

        :param actions: ``(B, N)`` integers in 0..7 (see :data:`ACTION_VECTORS`)
        :return: team reward ``(B,)``, done ``(B,)`` (the episode has played its ``episode_length``
            slots: a truncation, or a termination with ``time_feature``; :meth:`episode_ends` tells
            which), and the per-slot URLLC metrics (:data:`METRIC_KEYS`, each an array of shape ``(B,)``)
            with ``"agent_rewards"``, each UAV's part of the reward ``(B, N)`` (:func:`agent_rewards`)
        """
        actions = self.validate_actions(actions)
        if self.needs_reset.any():
            raise RuntimeError(
                f"environments {np.flatnonzero(self.needs_reset).tolist()} need reset() before step(): "
                "their episode has ended (or never started)"
            )
        cfg = self.config
        index = np.arange(self.num_envs)
        self.prev_positions[:] = self.positions
        self.prev_target[:] = self.target
        np.clip(self.positions + self._action_steps[actions], 0.0, cfg.grid_size, out=self.positions)
        self.t += 1
        if cfg.target_motion == "random_waypoint":
            self._move_to_waypoint()
        else:
            self.target[:] = self._target_at(index, self.t)

        d_target = np.linalg.norm(self.target[:, None, :] - self.positions, axis=-1)  # (B, N)
        d_prev = np.linalg.norm(self.prev_target[:, None, :] - self.prev_positions, axis=-1)
        d_pairs = self._pair_distances(self.positions)
        per_agent = agent_rewards(cfg, d_target, d_prev, d_pairs, self.urllc_range)
        reward = per_agent.sum(axis=-1)

        metrics = self._urllc_metrics(d_target)
        metrics["agent_rewards"] = per_agent
        metrics["n_in_range"] = (d_target < self.urllc_range).sum(axis=-1)
        metrics["collisions"] = np.triu(d_pairs < cfg.collision_distance, k=1).sum(axis=(1, 2))
        done = self.t >= cfg.episode_length
        self.needs_reset |= done
        self._update_observation(index, first=False, d_pairs=d_pairs)
        return reward, done, metrics

    def episode_ends(self, done: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Split the ``done`` flags of :meth:`step` into Gymnasium's ``(terminated, truncated)``.

        Without ``time_feature`` the end of an episode is a time limit (``truncated``); with it the
        observation tells the time left, so the end is a terminal state (``terminated``)
        (``config.time_limit_is_terminal``; ``docs/task.rst``, section Time feature).

        :param done: ``(B,)`` bools
        :return: ``terminated`` and ``truncated``, new ``(B,)`` bool arrays, one of them all false
        """
        done = np.asarray(done, dtype=bool)
        never = np.zeros_like(done)
        return (done.copy(), never) if self.config.time_limit_is_terminal else (never, done.copy())

    def remaining_time(self) -> np.ndarray:
        """The time feature (T - t) / T of every environment, float64 ``(B,)``: 1 at reset, 0 after the last slot.

        t is the number of slots played and T = ``episode_length``; observations carry it with ``time_feature``.
        """
        length = self.config.episode_length
        return (length - self.t) / length

    def _move_to_waypoint(self) -> None:
        step = self.config.target_step
        offset = self._waypoint - self.target
        distance = np.linalg.norm(offset, axis=-1)
        arrived = distance <= step
        safe = np.where(arrived, 1.0, distance)
        self.target[:] = np.where(arrived[:, None], self._waypoint, self.target + offset * (step / safe)[:, None])
        if arrived.any():
            index = np.flatnonzero(arrived)
            self._waypoint[index] = self._disc_points(index)

    def _urllc_metrics(self, d_target: np.ndarray) -> dict[str, np.ndarray]:
        cfg = self.config
        serving = np.argmin(d_target, axis=-1)  # nearest UAV = highest SNR; ties go to the lowest index
        distance = np.take_along_axis(d_target, serving[:, None], axis=-1)[:, 0]
        g = channel.db_to_linear(channel.snr_db(distance, **cfg.snr_kwargs))
        log10_eps = channel.log10_error_rate(g, cfg.required_channel_uses, cfg.payload_bits)
        n_min = channel.min_channel_uses(g, cfg.target_error_rate, cfg.payload_bits, cfg.max_channel_uses)
        return {
            "latency_s": n_min / cfg.bandwidth_hz,
            "log10_error_rate": log10_eps,
            "error_rate": np.power(10.0, log10_eps),
            "serving_uav": serving,
            "latency_ok": n_min <= cfg.required_channel_uses * (1 + 1e-12),
            "reliability_ok": log10_eps <= np.log10(cfg.target_error_rate),
        }

    # ------------------------------------------------------------------ observations
    @staticmethod
    def _pair_distances(positions: np.ndarray) -> np.ndarray:
        return np.linalg.norm(positions[:, None, :, :] - positions[:, :, None, :], axis=-1)

    def _update_observation(self, index: np.ndarray, first: bool, d_pairs: np.ndarray | None = None) -> None:
        """Recompute the flat observations o^n_t of the environments in ``index``
        (``docs/task.rst``, section Observations and actions)."""
        n = self.config.n_uavs
        pos, prev_pos = self.positions[index], self.prev_positions[index]
        to_target = self.target[index, None, :] - pos
        prev_to_target = self.prev_target[index, None, :] - prev_pos
        own = [pos, to_target, np.linalg.norm(to_target, axis=-1, keepdims=True)]
        own += [prev_pos, prev_to_target, np.linalg.norm(prev_to_target, axis=-1, keepdims=True)]
        if self.config.time_feature:
            own.append(np.broadcast_to(self.remaining_time()[index, None, None], (len(index), n, 1)))
        # For agent n and its j-th other agent m: l^{n,m} = l^m - l^n, d^{n,m} and e^{n,m}.
        rel = pos[:, self.others_index, :] - pos[:, :, None, :]
        d_pairs = self._pair_distances(pos) if d_pairs is None else d_pairs[index]
        dist = d_pairs[:, np.arange(n)[:, None], self.others_index]
        observable = (dist <= self.config.observation_radius).astype(np.float64)
        pairs = np.concatenate([rel, dist[..., None]], axis=-1) * observable[..., None]
        flat = flatten_agent_observation(np.concatenate(own, axis=-1), pairs, observable) * self._feature_scale
        self._prev_flat[index] = flat if first else self._flat[index]
        self._flat[index] = flat

    def flat_observation(self) -> np.ndarray:
        """The per-agent observations o^n_t, float32 ``(B, N, D)`` (D = ``config.flat_obs_dim``, 23 for N = 4)."""
        return self._flat.astype(np.float32)

    def global_state(self) -> np.ndarray:
        """s_t = [o^1_t .. o^N_t, l^c_t, o^1_{t-1} .. o^N_{t-1}, l^c_{t-1}], float32 ``(B, S)``.

        With ``time_feature`` the o^n appear without their time feature, and s_t ends with it once:
        [..., l^c_{t-1}, (T - t) / T]; S = ``config.state_dim``.
        """
        b = self.num_envs
        flat, prev_flat = self._flat, self._prev_flat
        if self.config.time_feature:
            flat, prev_flat = flat[..., self._state_columns], prev_flat[..., self._state_columns]
        parts = [flat.reshape(b, -1), self.target * self._scale]
        parts += [prev_flat.reshape(b, -1), self.prev_target * self._scale]
        if self.config.time_feature:
            parts.append(self.remaining_time()[:, None])
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def joint_observation(self) -> dict[str, np.ndarray]:
        """The joint observation, batched: ``own``, ``others``, ``observable``, ``state``
        (``docs/algorithm.rst``, section Observation contract)."""
        cfg = self.config
        own, others, observable = split_agent_observation(self.flat_observation(), cfg.own_dim, cfg.pair_dim)
        return {"own": own, "others": others, "observable": observable, "state": self.global_state()}
