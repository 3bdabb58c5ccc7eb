"""Every parameter of the UAV URLLC task, validated at construction."""

from __future__ import annotations

import dataclasses
import math
import numbers
from functools import cached_property

import numpy as np

from uav_urllc import channel

INITS = ("corners", "perimeter", "random")
TARGET_MOTIONS = ("circle", "static", "random_waypoint")

#: Largest supported ``n_uavs``. Observations, the state and the pair distances grow as N^2 per
#: environment (the state has 2 (N (4 N + 6) + 2) entries: 526 348 floats for N = 256), so a batch of
#: a few environments at this size still fits in tens of MB.
MAX_UAVS = 256

#: The spacing of the ``init="random"`` fallback lattice exceeds ``collision_distance`` by this
#: relative margin, so that rounding never brings two lattice points closer than ``collision_distance``.
_LATTICE_MARGIN = 1e-6
# Row and column counts are clamped here before rounding, so that a tiny collision_distance cannot
# overflow them (capacities that large exceed MAX_UAVS anyway).
_LATTICE_MAX_COUNT = 2**40


def lattice_shape(grid_size: float, collision_distance: float) -> tuple[float, float, int, int, int]:
    """The triangular lattice of the ``init="random"`` fallback, in the grid ``[0, L]^2``.

    Row r (r = 0, 1, ...) lies at y = r h, h = s sqrt(3) / 2; even rows hold the points x = 0, s, 2 s,
    ...; odd rows x = s / 2, 3 s / 2, ...; every coordinate is at most L. Neighbouring points are s
    apart, with s = ``collision_distance`` (1 + 1e-6).

    :param grid_size: side L of the grid (> 0)
    :param collision_distance: the minimum distance between points (> 0)
    :return: spacing s, row step h, number of rows, points in an even row, points in an odd row
    """
    if not (grid_size > 0 and collision_distance > 0):
        raise ValueError(
            f"lattice_shape needs grid_size > 0 and collision_distance > 0, got {grid_size!r} and {collision_distance!r}"
        )
    spacing = collision_distance * (1 + _LATTICE_MARGIN)
    row_step = spacing * math.sqrt(3) / 2

    def count(ratio: float) -> int:
        return math.floor(min(ratio, _LATTICE_MAX_COUNT)) + 1 if ratio >= 0 else 0

    return spacing, row_step, count(grid_size / row_step), count(grid_size / spacing), count(grid_size / spacing - 0.5)


def random_init_capacity(grid_size: float, collision_distance: float) -> int:
    """The most UAVs ``init="random"`` places on a grid of side ``grid_size``, ``collision_distance`` apart.

    It is the number of points of the fallback lattice (:func:`lattice_shape`): placement cannot fail
    up to it, since the lattice alone holds that many UAVs at least ``collision_distance`` apart.
    56 with the defaults (:data:`RANDOM_INIT_CAPACITY`).
    """
    _, _, rows, even, odd = lattice_shape(grid_size, collision_distance)
    return (rows + 1) // 2 * even + rows // 2 * odd


@dataclasses.dataclass(frozen=True)
class UAVURLLCConfig:
    """Parameters of the UAV URLLC task (``docs/task.rst``, section Parameters); lengths in m, times in s.

    Fields marked *choice* are ours where the paper is silent or contradicts itself; the README
    explains each. The URLLC range ``urllc_range`` is derived from the link budget (938.35 m with
    the defaults), not set directly.

    :param n_uavs: number of UAVs N, at most :data:`MAX_UAVS` = 256 (paper: 4)
    :param grid_size: side L of the square grid [0, L]^2 (paper: 3750)
    :param altitude: UAV altitude h (*choice*: 220, the calibration that gives the paper's 938 m range)
    :param uav_speed: UAV speed (paper: 45 km/h)
    :param target_speed: ground user speed (paper: 36 km/h)
    :param slot_duration: time slot, one environment step (*choice*: 10 s)
    :param episode_length: steps per episode before truncation (paper: 20)
    :param collision_distance: inter-UAV distance d_i below which a pair collides (paper: 563)
    :param observation_radius: UAVs observe each other within this distance (*choice*: L / 2)
    :param init: initial UAV positions: ``"corners"`` (N <= 4, the grid's corners; default),
        ``"perimeter"`` (N points evenly spaced along the boundary from (0, 0)) or ``"random"``
        (uniform, every pair at least ``collision_distance`` apart) (*choice*). ``"random"`` places
        at most :func:`random_init_capacity` UAVs (:data:`RANDOM_INIT_CAPACITY` = 56 on the default
        3750 m grid with 563 m collision distance): it draws one UAV at a time by rejection sampling,
        and should 10 000 draws of a UAV all collide, it puts the remaining UAVs on randomly chosen
        free points of a triangular lattice of spacing ``collision_distance`` (or, if too few are
        free, all UAVs on the lattice), so a reset never fails.
    :param target_motion: ``"circle"`` (orbit of ``target_orbit_radius`` around the centre, random
        phase and direction per episode; default), ``"static"`` (at the centre) or
        ``"random_waypoint"`` (straight legs between waypoints uniform in the orbit disc) (*choice*)
    :param target_orbit_radius: radius R of the target's orbit or waypoint disc (*choice*: 500)
    :param carrier_hz: carrier frequency f_c (paper: 2 GHz)
    :param bandwidth_hz: bandwidth W (paper: 20 MHz)
    :param payload_bits: payload L_B (paper: 576 bit)
    :param tx_power_dbm: transmit power P_t (paper: 46 dBm)
    :param noise_power_dbm: noise power P_n over W (paper: -99 dBm)
    :param excess_loss_db: calibration term Delta subtracted from the SNR (*choice*: 30 dB)
    :param los_a: Al-Hourani urban a (9.61)
    :param los_b: Al-Hourani urban b (0.16)
    :param eta_los_db: excess loss in line of sight (paper: 1 dB)
    :param eta_nlos_db: excess loss without line of sight (paper: 20 dB)
    :param speed_of_light: in m/s (299 792 458; 3e8 gives d_c = 938.77 m)
    :param target_error_rate: URLLC error rate epsilon_0 (paper: 1e-7)
    :param latency_budget_s: URLLC latency budget T_req (paper: 39 us)
    :param max_channel_uses: latency cap in channel uses; beyond it latency is +inf (*choice*: 20 000 = 1 ms)
    :param normalize_obs: divide positions, vectors and distances in observations by L
    :param reward_in_range: r^{n,c} inside the URLLC range (paper: 1)
    :param reward_approach: r^{n,c} outside the range but closer than one slot earlier (paper: 0.05)
    :param reward_otherwise: r^{n,c} otherwise (paper: -0.01)
    :param collision_penalty: r^{i,n,m} per ordered colliding pair (paper: -0.5, so -1 per pair)
    :param time_feature: make the task an explicit finite-horizon one (default; beyond the paper: Pardo
        et al. 2018, "Time Limits in Reinforcement Learning"): every UAV's own features and the global
        state end with the remaining fraction of the episode (T - t) / T, and the last slot is a
        termination instead of a truncation (``docs/task.rst``, section Time feature). Rewards,
        dynamics and random streams do not change. The constructors' default learning rule needs it
        (``docs/algorithm.rst``, section Defaults); ``False`` gives the paper's observation
    :param shaping_separation: weight w of the separation term of the task's shaping potential
        (:class:`uav_urllc.shaping.DistancePotential`; beyond the paper): a hint offered to learners
        that shape their training reward, never part of the reward, the observations or the dynamics
        (default 5, the weight the recommended rule was tuned with; 0: the distance term alone)
    """

    n_uavs: int = 4
    grid_size: float = 3750.0
    altitude: float = 220.0
    uav_speed: float = 12.5
    target_speed: float = 10.0
    slot_duration: float = 10.0
    episode_length: int = 20
    collision_distance: float = 563.0
    observation_radius: float = 1875.0
    init: str = "corners"
    target_motion: str = "circle"
    target_orbit_radius: float = 500.0
    carrier_hz: float = 2e9
    bandwidth_hz: float = 20e6
    payload_bits: int = 576
    tx_power_dbm: float = 46.0
    noise_power_dbm: float = -99.0
    excess_loss_db: float = 30.0
    los_a: float = 9.61
    los_b: float = 0.16
    eta_los_db: float = 1.0
    eta_nlos_db: float = 20.0
    speed_of_light: float = channel.SPEED_OF_LIGHT
    target_error_rate: float = 1e-7
    latency_budget_s: float = 39e-6
    max_channel_uses: int = 20_000
    normalize_obs: bool = True
    reward_in_range: float = 1.0
    reward_approach: float = 0.05
    reward_otherwise: float = -0.01
    collision_penalty: float = -0.5
    time_feature: bool = True
    shaping_separation: float = 5.0

    def __post_init__(self) -> None:
        self._convert_numpy_scalars()

        def require(ok: bool, field: str, expected: str) -> None:
            if not ok:
                raise ValueError(f"{field} must be {expected}, got {getattr(self, field)!r}")

        def is_int(value) -> bool:
            return isinstance(value, int) and not isinstance(value, bool)

        def is_real(value) -> bool:
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                return False
            try:
                return math.isfinite(value)
            except OverflowError:  # an int too large for a float
                return False

        require(is_int(self.n_uavs) and self.n_uavs >= 1, "n_uavs", "an integer >= 1")
        require(self.n_uavs <= MAX_UAVS, "n_uavs", f"at most MAX_UAVS = {MAX_UAVS}")
        require(is_int(self.episode_length) and self.episode_length >= 1, "episode_length", "an integer >= 1")
        require(is_int(self.payload_bits) and self.payload_bits >= 1, "payload_bits", "an integer >= 1")
        require(is_int(self.max_channel_uses) and self.max_channel_uses >= 1, "max_channel_uses", "an integer >= 1")
        for name in (
            "grid_size",
            "altitude",
            "uav_speed",
            "target_speed",
            "slot_duration",
            "carrier_hz",
            "bandwidth_hz",
            "latency_budget_s",
            "speed_of_light",
        ):
            require(is_real(getattr(self, name)) and getattr(self, name) > 0, name, "a finite number > 0")
        for name in ("collision_distance", "observation_radius", "target_orbit_radius"):
            require(is_real(getattr(self, name)) and getattr(self, name) >= 0, name, "a finite number >= 0")
        for name in (
            "tx_power_dbm",
            "noise_power_dbm",
            "excess_loss_db",
            "los_a",
            "los_b",
            "eta_los_db",
            "eta_nlos_db",
            "reward_in_range",
            "reward_approach",
            "reward_otherwise",
            "collision_penalty",
        ):
            require(is_real(getattr(self, name)), name, "a finite number")
        require(is_real(self.target_error_rate) and 0 < self.target_error_rate < 1, "target_error_rate", "in (0, 1)")
        require(isinstance(self.normalize_obs, bool), "normalize_obs", "a bool")
        require(isinstance(self.time_feature, bool), "time_feature", "a bool")
        require(
            is_real(self.shaping_separation) and self.shaping_separation >= 0, "shaping_separation", "a finite number >= 0"
        )
        require(self.init in INITS, "init", f"one of {INITS}")
        require(self.target_motion in TARGET_MOTIONS, "target_motion", f"one of {TARGET_MOTIONS}")
        require(
            2 * self.target_orbit_radius <= self.grid_size,
            "target_orbit_radius",
            f"at most grid_size / 2 = {self.grid_size / 2} so that the target stays on the grid",
        )
        if self.init == "corners" and self.n_uavs > 4:
            raise ValueError(
                f"init='corners' places at most 4 UAVs, got n_uavs={self.n_uavs}; use init='perimeter' or init='random'"
            )
        if self.init == "random" and self.n_uavs > 1 and self.collision_distance > 0:
            capacity = random_init_capacity(self.grid_size, self.collision_distance)
            if self.n_uavs > capacity:
                raise ValueError(
                    f"init='random' cannot place n_uavs={self.n_uavs} UAVs at least collision_distance="
                    f"{self.collision_distance} m apart on a {self.grid_size} m grid (at most {capacity})"
                )

    def _convert_numpy_scalars(self) -> None:
        """Turn numbers of other types (numpy scalars, fractions) into plain ``int``, ``float`` and ``bool``.

        Integral numbers become ``int`` (in a float field too, as a Python int stays), other real
        numbers ``float`` (an int field then rejects them); bools (Python or numpy) are left alone in
        numeric fields, so that validation rejects them.
        """
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if type(value) in (int, float, bool, str):
                continue
            if field.type in ("int", "float") and isinstance(value, numbers.Integral) and not isinstance(value, bool):
                value = int(value)
            elif field.type in ("int", "float") and isinstance(value, numbers.Real) and not isinstance(value, bool):
                value = float(value)
            elif field.type == "bool" and isinstance(value, np.bool_):
                value = bool(value)
            elif field.type == "str" and isinstance(value, str):
                value = str(value)
            else:
                continue
            object.__setattr__(self, field.name, value)

    # ---- derived quantities (computed once per config) ----
    @property
    def n_actions(self) -> int:
        return 8

    @property
    def uav_step(self) -> float:
        """Distance a UAV flies in one slot."""
        return self.uav_speed * self.slot_duration

    @property
    def target_step(self) -> float:
        """Distance the ground user moves in one slot."""
        return self.target_speed * self.slot_duration

    @property
    def required_channel_uses(self) -> float:
        """n_req = W T_req, the channel uses available within the latency budget (780 by default)."""
        return self.bandwidth_hz * self.latency_budget_s

    @property
    def snr_kwargs(self) -> dict:
        """Keyword arguments of :func:`uav_urllc.channel.snr_db` for this link."""
        return {
            "tx_power_dbm": self.tx_power_dbm,
            "noise_power_dbm": self.noise_power_dbm,
            "excess_loss_db": self.excess_loss_db,
            "altitude": self.altitude,
            "carrier_hz": self.carrier_hz,
            "a": self.los_a,
            "b": self.los_b,
            "eta_los_db": self.eta_los_db,
            "eta_nlos_db": self.eta_nlos_db,
            "speed_of_light": self.speed_of_light,
        }

    @cached_property
    def urllc_range(self) -> float:
        """URLLC range d_c [m], by root finding on the error rate at the latency budget."""
        return channel.urllc_range(
            target_error_rate=self.target_error_rate,
            latency_budget_s=self.latency_budget_s,
            bandwidth_hz=self.bandwidth_hz,
            payload_bits=self.payload_bits,
            **self.snr_kwargs,
        )

    @property
    def kinematic_dim(self) -> int:
        """Own features of a UAV about positions (10): position, vector to the user and its length, at t and t - 1."""
        return 10

    @property
    def time_dim(self) -> int:
        """Entries of the time feature (T - t) / T: 1 with ``time_feature``, else 0."""
        return 1 if self.time_feature else 0

    @property
    def own_dim(self) -> int:
        """Own features of a UAV: the kinematic ones, then the time feature if any (10, or 11 with ``time_feature``)."""
        return self.kinematic_dim + self.time_dim

    @property
    def pair_dim(self) -> int:
        return 3

    @property
    def flat_obs_dim(self) -> int:
        """Length of the paper's per-agent observation o^n_t (22 for N = 4; 23 with ``time_feature``)."""
        return self.own_dim + (self.pair_dim + 1) * (self.n_uavs - 1)

    @property
    def state_dim(self) -> int:
        """Length of the global state s_t (180 for N = 4; 181 with ``time_feature``).

        The state holds every o^n_t and o^n_{t-1} without its time feature, and the time feature
        once at the end.
        """
        return 2 * (self.n_uavs * (self.flat_obs_dim - self.time_dim) + 2) + self.time_dim

    @property
    def time_limit_is_terminal(self) -> bool:
        """Whether the end of an episode is a termination (``time_feature``) rather than a truncation."""
        return self.time_feature

    def replace(self, **changes) -> UAVURLLCConfig:
        """A copy with ``changes`` applied (and validated)."""
        return dataclasses.replace(self, **changes)


#: The most UAVs ``init="random"`` places with the default ``grid_size`` and ``collision_distance`` (56).
RANDOM_INIT_CAPACITY = random_init_capacity(UAVURLLCConfig.grid_size, UAVURLLCConfig.collision_distance)
