"""Air-to-ground channel and finite-blocklength URLLC model (pure, vectorised numpy).

Every function broadcasts over array arguments and has the task's defaults as keyword defaults, so
``snr_db(900.0)`` is the SNR of the default link at 900 m. The model, with d the horizontal
distance between a UAV at altitude h and the ground user:

* Al-Hourani mean air-to-ground path loss with the elevation angle in degrees::

    theta = degrees(atan2(h, d));  P_LoS = 1 / (1 + a exp(-b (theta - a)))
    PL    = 10 log10(h^2 + d^2) + 20 log10(4 pi f_c / c) + eta_NLoS + (eta_LoS - eta_NLoS) P_LoS

* SNR_dB = P_t - P_n - PL - excess_loss_db (a calibration term; see the package README);
* normal approximation of the finite-blocklength error rate (Polyanskiy, Poor, Verdu 2010) for n
  complex channel uses carrying ``payload_bits`` bits, in nats::

    eps(g, n) = Q((n C(g) - L_B ln 2) / sqrt(n V(g))),  C = ln(1 + g),  V = 1 - (1 + g)^-2

The error rate is computed in the log domain: in float64 it underflows to 0 below about 600 m.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special, stats

SPEED_OF_LIGHT = 299_792_458.0  # m/s

LN10 = math.log(10.0)
LN2 = math.log(2.0)


def path_loss_db(
    distance,
    altitude: float = 220.0,
    carrier_hz: float = 2e9,
    a: float = 9.61,
    b: float = 0.16,
    eta_los_db: float = 1.0,
    eta_nlos_db: float = 20.0,
    speed_of_light: float = SPEED_OF_LIGHT,
):
    """Mean air-to-ground path loss [dB] at horizontal ``distance`` [m] (strictly increasing in distance)."""
    d = np.asarray(distance, dtype=np.float64)
    theta_deg = np.degrees(np.arctan2(altitude, d))
    p_los = 1.0 / (1.0 + a * np.exp(-b * (theta_deg - a)))
    free_space = 10.0 * np.log10(altitude**2 + d**2) + 20.0 * math.log10(4.0 * math.pi * carrier_hz / speed_of_light)
    return free_space + eta_nlos_db + (eta_los_db - eta_nlos_db) * p_los


def snr_db(
    distance,
    tx_power_dbm: float = 46.0,
    noise_power_dbm: float = -99.0,
    excess_loss_db: float = 30.0,
    **path_loss_kwargs,
):
    """Received SNR [dB] at horizontal ``distance`` [m]; ``path_loss_kwargs`` go to :func:`path_loss_db`."""
    return tx_power_dbm - noise_power_dbm - path_loss_db(distance, **path_loss_kwargs) - excess_loss_db


def db_to_linear(value_db):
    return np.power(10.0, np.asarray(value_db, dtype=np.float64) / 10.0)


def _capacity_dispersion(snr_linear):
    g = np.asarray(snr_linear, dtype=np.float64)
    capacity = np.log1p(g)
    dispersion = -np.expm1(-2.0 * np.log1p(g))  # 1 - (1 + g)^-2, accurate for small g
    return capacity, dispersion


def _normalized_margin(snr_linear, n_uses, payload_bits):
    """The argument of Q in eps(g, n): (n C - L_B ln2) / sqrt(n V)."""
    capacity, dispersion = _capacity_dispersion(snr_linear)
    n = np.asarray(n_uses, dtype=np.float64)
    return (n * capacity - payload_bits * LN2) / np.sqrt(n * dispersion)


def log10_error_rate(snr_linear, n_uses, payload_bits: int = 576):
    """log10 of the finite-blocklength error rate for ``n_uses`` channel uses (exact far below 1e-300)."""
    return stats.norm.logsf(_normalized_margin(snr_linear, n_uses, payload_bits)) / LN10


def error_rate(snr_linear, n_uses, payload_bits: int = 576):
    """The finite-blocklength error rate (underflows to 0 at high SNR; use :func:`log10_error_rate`)."""
    return np.power(10.0, log10_error_rate(snr_linear, n_uses, payload_bits))


def min_channel_uses(snr_linear, target_error_rate: float = 1e-7, payload_bits: int = 576, max_uses: int = 20_000):
    """Smallest whole number of channel uses n with eps(g, n) <= target, as float64; +inf above ``max_uses``.

    Closed form in x = sqrt(n): C x^2 - sqrt(V) q x - L_B ln2 = 0 with q = Q^-1(target), then one
    integer correction step each way where floating-point rounding lands on the wrong side.
    """
    capacity, dispersion = _capacity_dispersion(snr_linear)
    q = -special.ndtri(target_error_rate)  # Q^-1(eps) = -Phi^-1(eps), accurate in the tail
    k = payload_bits * LN2
    sqrt_v = np.sqrt(dispersion)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        n_star = ((sqrt_v * q + np.sqrt(dispersion * q * q + 4.0 * capacity * k)) / (2.0 * capacity)) ** 2
    n_star = np.where(np.isfinite(n_star), np.minimum(n_star, 4.0 * max_uses), 4.0 * max_uses)
    n = np.maximum(np.ceil(n_star), 1.0)

    def meets(n_uses):
        return (n_uses * capacity - k) >= q * np.sqrt(n_uses * dispersion)

    n = np.where(meets(n), n, n + 1.0)
    n = np.where((n > 1.0) & meets(n - 1.0), n - 1.0, n)
    return np.where(n > max_uses, np.inf, n)


def latency_s(snr_linear, bandwidth_hz: float = 20e6, **min_uses_kwargs):
    """Transmission latency [s] of the payload at the target error rate (``inf`` when infeasible)."""
    return min_channel_uses(snr_linear, **min_uses_kwargs) / bandwidth_hz


def urllc_range(
    target_error_rate: float = 1e-7,
    latency_budget_s: float = 39e-6,
    bandwidth_hz: float = 20e6,
    payload_bits: int = 576,
    **snr_kwargs,
) -> float:
    """URLLC range d_c [m]: the distance where eps(SNR(d), W T_req) equals the target error rate.

    ``snr_kwargs`` go to :func:`snr_db`. Returns 0.0 when even d = 0 misses the target.
    """
    n_req = bandwidth_hz * latency_budget_s
    log10_target = math.log10(target_error_rate)

    def gap(d: float) -> float:
        g = db_to_linear(snr_db(d, **snr_kwargs))
        return float(log10_error_rate(g, n_req, payload_bits)) - log10_target

    if gap(0.0) > 0.0:
        return 0.0
    return float(optimize.brentq(gap, 0.0, 1e8, xtol=1e-9, rtol=1e-12, maxiter=500))
