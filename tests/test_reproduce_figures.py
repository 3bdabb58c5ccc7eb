"""Statistics, figures and tables of :mod:`sb3_gaxnet.reproduce` (fast: evaluations of 4 episodes)."""

import csv
import math
import struct

import gymnasium as gym
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

import uav_urllc
from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.evaluation import RandomPolicy, attention_symmetry, evaluate
from sb3_gaxnet.reproduce.figures import plot_attention, plot_learning_curves, plot_trajectories, plot_urllc_per_slot
from sb3_gaxnet.reproduce.reports import results_table, write_csv
from sb3_gaxnet.reproduce.statistics import bootstrap_ci, iqm

N_EPISODES = 4
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def results():
    # untrained, with the paper's observation and single head: on seed 0 its UAVs meet, so its evaluation has attention
    # and SRs for every pair
    paper_env = gym.make("UAVURLLC-v0", time_feature=False)
    model = GAXNetQMIX(paper_env, seed=0, device="cpu", policy_kwargs={"dueling": False})
    return {
        "GAXNet": evaluate(model.policy, n_episodes=N_EPISODES),
        "Greedy": evaluate(uav_urllc.GreedyChasePolicy(), n_episodes=N_EPISODES),
        "Random": evaluate(RandomPolicy(0), n_episodes=N_EPISODES),
    }


def png_size(path) -> tuple[int, int]:
    """Width and height of a PNG, after checking its signature and that it is not trivially small."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert 10_000 < len(data) < 500_000, f"{path.name} has {len(data)} bytes"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


# ----------------------------------------------------------------------------------------------------------- statistics


def test_iqm_known_values():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([3, 4, 5, 6, 1, 2, 7, 1e9]) == pytest.approx(4.5)  # the outlier is in the dropped quarter
    assert iqm([1e9, 1, 2, 3, 4, 5, 6, -1e9]) == pytest.approx(3.5)  # a quarter is 2 of 8: both outliers dropped
    assert iqm([1e9, 1e9, 1, 2, 3, 4, 5, 6]) == pytest.approx(4.5)  # the two lowest and two highest go
    assert iqm([2.0]) == 2.0
    assert math.isnan(iqm([]))
    assert math.isnan(iqm([1.0, np.nan, 3.0]))


def test_bootstrap_ci_contains_point_and_is_deterministic():
    values = np.random.default_rng(1).normal(10.0, 2.0, size=10)
    point, low, high = bootstrap_ci(values)
    assert point == pytest.approx(iqm(values))
    assert low < point < high
    assert bootstrap_ci(values, seed=3) == bootstrap_ci(values, seed=3)
    assert bootstrap_ci(values, seed=3) != bootstrap_ci(values, seed=4)
    mean, mean_low, mean_high = bootstrap_ci(values, statistic=np.mean)
    assert mean == pytest.approx(values.mean())
    assert mean_low < mean < mean_high
    # a wider confidence gives a wider interval
    _, low_99, high_99 = bootstrap_ci(values, statistic=np.mean, confidence=0.99)
    assert low_99 <= mean_low and high_99 >= mean_high
    # an unknown statistic falls back to a loop and agrees with a known one
    assert bootstrap_ci(values, statistic=lambda v: float(np.mean(v))) == pytest.approx((mean, mean_low, mean_high))


def test_bootstrap_ci_degenerate_and_nan():
    assert bootstrap_ci([7.5]) == (7.5, 7.5, 7.5)
    assert bootstrap_ci([np.nan, 7.5, np.nan]) == (7.5, 7.5, 7.5)
    assert all(math.isnan(v) for v in bootstrap_ci([np.nan, np.nan]))
    assert all(math.isnan(v) for v in bootstrap_ci([]))
    assert bootstrap_ci([1.0, np.nan, 2.0, 3.0], statistic=np.mean) == bootstrap_ci([1.0, 2.0, 3.0], statistic=np.mean)
    with pytest.raises(ValueError, match="confidence must be in"):
        bootstrap_ci([1.0, 2.0], confidence=1.5)
    with pytest.raises(ValueError, match="n_resamples must be"):
        bootstrap_ci([1.0, 2.0], n_resamples=0)


# -------------------------------------------------------------------------------------------------------------- figures


def test_plot_learning_curves(tmp_path):
    rng = np.random.default_rng(0)
    x = np.arange(0, 500, 50)
    curves = {
        "GAXNet": (x, 26 * (1 - np.exp(-x / 150)) + rng.normal(0, 2, size=(5, x.size))),
        "QMIX": (x, rng.normal(4, 4, size=(1, x.size))),
    }
    path = tmp_path / "curves.png"
    fig = plot_learning_curves(curves, {"greedy": 28.2, "random": -5.0}, path)
    assert isinstance(fig, Figure)
    width, height = png_size(path)
    assert width > 500 and height > 300
    (ax,) = fig.axes
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert labels == ["GAXNet (5 seeds)", "QMIX (1 seed)", "greedy (28.2)", "random (-5.0)"]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), curves["GAXNet"][1].mean(axis=0))
    np.testing.assert_allclose(ax.lines[2].get_ydata(), [28.2, 28.2])
    assert ax.lines[2].get_linestyle() == "--"
    # a band for the 5-seed curve only, and it surrounds the mean
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1
    band_y = bands[0].get_paths()[0].vertices[:, 1]
    mean = curves["GAXNet"][1].mean(axis=0)
    assert band_y.min() < mean.min() and band_y.max() > mean.max()

    # one seed only: no band, title says nothing about bands
    one = {"QMIX": (x, curves["QMIX"][1][0])}
    fig = plot_learning_curves(one, {"random": 0.0125}, tmp_path / "one.png", value_format="{:.3f}")
    assert not [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert "band" not in fig.axes[0].get_title()
    assert fig.axes[0].get_legend().get_texts()[1].get_text() == "random (0.013)"  # the task's return format


def test_plot_learning_curves_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"curves\['GAXNet'\] has x of length 5 but y of shape \(3, 4\)"):
        plot_learning_curves({"GAXNet": (np.arange(5), np.zeros((3, 4)))}, {}, tmp_path / "bad.png")
    with pytest.raises(ValueError, match=r"references\['greedy'\] must be a finite number"):
        plot_learning_curves({"GAXNet": (np.arange(4), np.zeros((3, 4)))}, {"greedy": float("nan")}, tmp_path / "bad.png")
    with pytest.raises(ValueError, match="curves is empty"):
        plot_learning_curves({}, {}, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_plot_trajectories(tmp_path, results):
    path = tmp_path / "trajectories.png"
    fig = plot_trajectories(results, path, episode=1)
    width, height = png_size(path)
    assert width > 2 * height  # three panels in a row
    titles = [ax.get_title() for ax in fig.axes]
    assert [t.split(":")[0] for t in titles] == ["GAXNet", "Greedy", "Random"]
    assert f"return {results['Greedy'].returns[1]:.1f}" in titles[1]
    # each panel draws that episode's UAV paths
    greedy_ax = fig.axes[1]
    uav0 = next(line for line in greedy_ax.lines if line.get_label() == "UAV 0")
    np.testing.assert_allclose(uav0.get_xydata(), results["Greedy"].positions[1, :, 0])
    with pytest.raises(ValueError, match=r"episode 4 is out of range for results\['GAXNet'\] with 4 episodes"):
        plot_trajectories(results, tmp_path / "bad.png", episode=4)


def test_plot_urllc_per_slot(tmp_path, results):
    path = tmp_path / "urllc.png"
    fig = plot_urllc_per_slot(results, path)
    png_size(path)
    ax_lat, ax_err = fig.axes
    assert ax_lat.get_yscale() == "log" and ax_err.get_yscale() == "symlog"
    assert "cap" in ax_lat.get_title() and "log10 error rate" in ax_err.get_ylabel()
    config = results["Greedy"].config
    cap = config.max_channel_uses / config.bandwidth_hz
    greedy = next(line for line in ax_lat.lines if line.get_label() == "Greedy")
    np.testing.assert_allclose(greedy.get_xdata(), np.arange(1, config.episode_length + 1))
    np.testing.assert_allclose(greedy.get_ydata(), np.minimum(results["Greedy"].latency_s, cap).mean(axis=0) * 1e6)
    budget = next(line for line in ax_lat.lines if line.get_label().startswith("latency budget"))
    np.testing.assert_allclose(budget.get_ydata(), [39.0, 39.0])
    target = next(line for line in ax_err.lines if line.get_label().startswith("target error rate"))
    np.testing.assert_allclose(target.get_ydata(), [-7.0, -7.0])
    greedy_err = next(line for line in ax_err.lines if line.get_label() == "Greedy")
    np.testing.assert_allclose(greedy_err.get_ydata(), np.median(results["Greedy"].log10_error_rate, axis=0))


def test_plot_urllc_per_slot_infinite_latency_is_capped(tmp_path, results):
    result = results["Random"]
    capped = type(result)(**{**result.__dict__, "latency_s": np.full_like(result.latency_s, np.inf)})
    fig = plot_urllc_per_slot({"never feasible": capped}, tmp_path / "inf.png")
    line = next(line for line in fig.axes[0].lines if line.get_label() == "never feasible")
    cap_us = result.config.max_channel_uses / result.config.bandwidth_hz * 1e6
    np.testing.assert_allclose(line.get_ydata(), cap_us)


def test_plot_attention(tmp_path, results):
    path = tmp_path / "attention.png"
    fig = plot_attention(results, path)
    png_size(path)
    gaxnet = results["GAXNet"]
    panels = [ax for ax in fig.axes if ax.images]
    titles = [ax.get_title() for ax in panels]
    assert [t.split("\n")[0] for t in titles] == ["GAXNet: w (attention)", "GAXNet: wbar (exchanged SR)"]
    observable = gaxnet.observable[:, :-1]
    for title, weights in zip(titles, (gaxnet.attention, gaxnet.sr)):
        symmetry = attention_symmetry(weights, observable)
        assert f"MSE {symmetry['asymmetry_mse']:.4f}, max {symmetry['asymmetry_max']:.3f}" in title
    # shared colour scale, and a colourbar besides the two panels
    assert panels[0].images[0].get_clim() == panels[1].images[0].get_clim()
    assert len(fig.axes) == 3
    assert "all episodes" in fig.get_suptitle()
    # a cell is the mean weight over the slots where the pair is observable
    n, m, j = 0, 2, 1  # UAV 2 is the second "other" of UAV 0
    seen = observable[..., n, j] > 0
    shown = np.ma.getdata(panels[0].images[0].get_array())[n, m]
    assert shown == pytest.approx(gaxnet.attention[..., n, j][seen].mean())
    assert np.ma.is_masked(panels[0].images[0].get_array()[1, 1])  # the diagonal is blank

    fig = plot_attention(results, tmp_path / "slot.png", episode=0, slot=5)
    assert "episode 0, slot 5" in fig.get_suptitle()
    with pytest.raises(ValueError, match="none of the results"):
        plot_attention({"Greedy": results["Greedy"]}, tmp_path / "none.png")
    with pytest.raises(ValueError, match=r"slot 20 is out of range for results\['GAXNet'\] with 20 slots"):
        plot_attention(results, tmp_path / "bad.png", slot=20)


# --------------------------------------------------------------------------------------------------------------- tables

ROWS = [
    {"name": "GAXNet", "return": (26.04, 25.0, 27.25), "collisions": 0.5},
    {"name": "QMIX", "return": 3.0, "collisions": float("nan")},
    {"name": "a|b", "return": (float("nan"), float("nan"), float("nan"))},
]
COLUMNS = [("name", "learner", "{}"), ("return", "final return", "{:.1f}"), ("collisions", "collisions / episode", "{:.2f}")]


def test_results_table_exact_markdown():
    assert results_table(ROWS, COLUMNS) == (
        "| learner | final return | collisions / episode |\n"
        "| --- | --- | --- |\n"
        "| GAXNet | 26.0 [25.0, 27.2] | 0.50 |\n"
        "| QMIX | 3.0 | n/a |\n"
        "| a\\|b | n/a | n/a |\n"
    )
    with pytest.raises(ValueError, match="column key 'retrun' is in none of the rows"):
        results_table(ROWS, [("retrun", "final return", "{:.1f}")])


def test_write_csv_round_trip(tmp_path):
    path = write_csv(ROWS, tmp_path / "results.csv")
    with path.open(newline="") as file:
        reader = csv.DictReader(file)
        rows = list(reader)
    assert reader.fieldnames == ["name", "return", "return_low", "return_high", "collisions"]
    assert [row["name"] for row in rows] == ["GAXNet", "QMIX", "a|b"]
    assert (
        float(rows[0]["return"]) == 26.04 and float(rows[0]["return_low"]) == 25.0 and float(rows[0]["return_high"]) == 27.25
    )
    assert float(rows[1]["return"]) == 3.0 and rows[1]["return_low"] == ""
    assert math.isnan(float(rows[1]["collisions"])) and rows[2]["collisions"] == ""
    assert math.isnan(float(rows[2]["return_high"]))


def test_an_interval_without_a_value_is_n_a_in_the_table_and_empty_in_the_csv(tmp_path):
    """Time-to-target cells of runs recorded before the training seconds, or of seeds that never reached it."""
    rows = [
        {"name": "GAXNet", "seconds_to_target": (None, None, None)},
        {"name": "QMIX", "seconds_to_target": (3.0, 2.0, 4.0)},
    ]
    columns = [("name", "learner", "{}"), ("seconds_to_target", "training s to 26", "{:.0f}")]
    assert results_table(rows, columns).splitlines()[2:] == ["| GAXNet | n/a |", "| QMIX | 3 [2, 4] |"]
    with write_csv(rows, tmp_path / "results.csv").open(newline="") as file:
        first = next(csv.DictReader(file))
    assert first["seconds_to_target"] == first["seconds_to_target_low"] == first["seconds_to_target_high"] == ""
