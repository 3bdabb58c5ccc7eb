"""The channel model against the reference values of docs/task.rst (sections Channel model and Reference values)."""

import numpy as np
import pytest
from scipy import special

from uav_urllc import UAVURLLCConfig, channel

# d [m], PL [dB], SNR [dB], log10 eps at 39 us (None: ~0), n_min (None: > 20 000), latency [us]
REFERENCE = [
    (0, 86.317, 28.683, -6292.53, 67, 3.35),
    (100, 87.156, 27.844, -5900.70, 69, 3.45),
    (500, 103.719, 11.281, -794.44, 176, 8.80),
    (900, 114.621, 0.379, -12.4716, 706, 35.30),
    (938, 115.181, -0.181, -7.0403, 780, 39.00),
    (1000, 116.013, -1.013, -2.0898, 908, 45.40),
    (1500, 120.595, -5.595, None, 2272, 113.60),
    (2000, 123.448, -8.448, None, 4211, 210.55),
    (3000, 127.238, -12.238, None, 9822, 491.10),
    (5000, 131.841, -16.841, None, None, None),
]


@pytest.mark.parametrize(("d", "pl", "snr", "log10_eps", "n_min", "latency_us"), REFERENCE)
def test_reference_table(d, pl, snr, log10_eps, n_min, latency_us):
    assert channel.path_loss_db(d) == pytest.approx(pl, abs=1e-3)
    assert channel.snr_db(d) == pytest.approx(snr, abs=1e-3)
    g = channel.db_to_linear(channel.snr_db(d))
    value = channel.log10_error_rate(g, 780)
    if log10_eps is None:
        assert -1e-3 < value <= 0.0
    else:
        assert value == pytest.approx(log10_eps, rel=1e-3)
    if n_min is None:
        assert np.isinf(channel.min_channel_uses(g)) and np.isinf(channel.latency_s(g))
    else:
        assert channel.min_channel_uses(g) == n_min
        assert channel.latency_s(g) * 1e6 == pytest.approx(latency_us, abs=1e-9)


def test_q_inverse_and_required_snr():
    assert -special.ndtri(1e-7) == pytest.approx(5.199337582, abs=1e-9)
    for n_uses, snr_req_db in ((576, 1.5741), (780, -0.1864)):
        # The error rate crosses 1e-7 at the required SNR.
        below, above = channel.db_to_linear(np.array([snr_req_db - 1e-3, snr_req_db + 1e-3]))
        assert channel.log10_error_rate(below, n_uses) > -7 > channel.log10_error_rate(above, n_uses)


def test_urllc_range_reference_values():
    assert channel.urllc_range() == pytest.approx(938.35, abs=0.05)
    assert channel.urllc_range(speed_of_light=3e8) == pytest.approx(938.77, abs=0.05)
    assert channel.urllc_range(latency_budget_s=28.8e-6) == pytest.approx(828.01, abs=0.05)
    assert channel.urllc_range(excess_loss_db=0.0) == pytest.approx(22831, abs=1.0)
    assert UAVURLLCConfig().urllc_range == pytest.approx(938.35, abs=0.05)


def test_urllc_range_is_zero_when_unreachable():
    assert channel.urllc_range(excess_loss_db=200.0) == 0.0


def test_urllc_range_sensitivity():
    # About -7.5 % per dB of excess loss, about +1.4 m per m of altitude near 220 m.
    base = channel.urllc_range()
    assert (channel.urllc_range(excess_loss_db=31.0) / base - 1) == pytest.approx(-0.075, abs=0.01)
    assert channel.urllc_range(altitude=221.0) - base == pytest.approx(1.4, abs=0.3)


def test_error_rate_in_log_domain_does_not_underflow():
    g = channel.db_to_linear(channel.snr_db(np.array([0.0, 300.0, 550.0])))
    assert np.all(channel.error_rate(g, 780) == 0.0)  # float64 underflow ...
    assert np.all(np.isfinite(channel.log10_error_rate(g, 780)))  # ... but the log is exact
    assert np.all(channel.log10_error_rate(g, 780) < -300)


@pytest.mark.parametrize("snr_db", [-15, -10, -5, -1, 0, 3, 10, 20, 30])
def test_min_channel_uses_matches_brute_force(snr_db):
    expected = {-15: 18389, -10: 5941, -5: 2004, -1: 906, 0: 755, 3: 460, 10: 197, 20: 98, 30: 64}[snr_db]
    g = channel.db_to_linear(snr_db)
    n = np.arange(1, 20_001)
    brute = n[channel.log10_error_rate(g, n) <= -7][0]
    assert brute == expected
    assert channel.min_channel_uses(g) == expected


def test_min_channel_uses_vectorised_over_random_snrs():
    rng = np.random.default_rng(0)
    snrs = channel.db_to_linear(rng.uniform(-14, 35, size=40))
    n = np.arange(1, 20_001)
    brute = np.array([n[channel.log10_error_rate(g, n) <= -7][0] for g in snrs])
    np.testing.assert_array_equal(channel.min_channel_uses(snrs), brute)


def test_path_loss_strictly_increasing():
    d = np.linspace(0, 20_000, 50_001)
    assert np.all(np.diff(channel.path_loss_db(d)) > 0)
    assert np.all(np.diff(channel.path_loss_db(d, altitude=50.0)) > 0)
