"""Pictures of the task (matplotlib, Agg backend): one frame, or a whole episode's trajectories."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uav_urllc.config import UAVURLLCConfig

if TYPE_CHECKING:
    from uav_urllc.core import UAVURLLCCore

_COLOURS = plt.get_cmap("tab10").colors


def _draw_scene(ax, config: UAVURLLCConfig, positions: np.ndarray, target: np.ndarray) -> None:
    """Grid, target with its URLLC range, and UAVs with half the collision distance around each
    (two UAVs collide exactly when their circles overlap)."""
    side = config.grid_size
    ax.set_xlim(-0.03 * side, 1.03 * side)
    ax.set_ylim(-0.03 * side, 1.03 * side)
    ax.set_aspect("equal")
    ax.add_patch(plt.Rectangle((0, 0), side, side, fill=False, color="0.4", lw=1))
    ax.add_patch(plt.Circle(tuple(target), config.urllc_range, fill=False, ls=":", color="tab:green", lw=1.5))
    ax.plot(*target, marker="*", ms=14, color="tab:green", label="ground user")
    for n, p in enumerate(positions):
        colour = _COLOURS[n % len(_COLOURS)]
        ax.add_patch(plt.Circle(tuple(p), config.collision_distance / 2, color=colour, alpha=0.15))
        ax.plot(*p, marker="^", ms=9, color=colour)


def render_frame(core: UAVURLLCCore, index: int = 0, size_px: int = 400) -> np.ndarray:
    """The current scene of environment ``index`` of ``core`` as an ``(H, W, 3)`` uint8 image."""
    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.92))
    _draw_scene(ax, core.config, core.positions[index], core.target[index])
    ax.set_title(f"t = {int(core.t[index])}", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def plot_trajectories(
    positions: np.ndarray,
    target: np.ndarray,
    config: UAVURLLCConfig | None = None,
    path: str | os.PathLike | None = None,
    ax=None,
    title: str | None = None,
):
    """Draw one episode: UAV paths ``positions (T+1, N, 2)``, the target path ``target (T+1, 2)``,
    the URLLC range and collision circles at the end, and a red cross where a pair collided.

    Saves a PNG to ``path`` when given; returns the matplotlib ``Axes``.
    """
    config = config or UAVURLLCConfig()
    positions, target = np.asarray(positions, dtype=float), np.asarray(target, dtype=float)
    if positions.ndim != 3 or positions.shape[-1] != 2 or target.shape != (positions.shape[0], 2):
        raise ValueError(f"expected positions (T+1, N, 2) and target (T+1, 2), got {positions.shape} and {target.shape}")
    fig = None
    if ax is None:
        fig = Figure(figsize=(5, 5), dpi=100)
        ax = fig.add_subplot()
    _draw_scene(ax, config, positions[-1], target[-1])
    ax.plot(target[:, 0], target[:, 1], ls="--", color="tab:green", lw=1)
    for n in range(positions.shape[1]):
        colour = _COLOURS[n % len(_COLOURS)]
        ax.plot(positions[:, n, 0], positions[:, n, 1], color=colour, lw=2, label=f"UAV {n}")
        ax.plot(*positions[0, n], marker="o", ms=5, color=colour)
    gaps = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    t_idx, i_idx, j_idx = np.nonzero(np.triu(gaps < config.collision_distance, k=1))
    if t_idx.size:
        midpoints = (positions[t_idx, i_idx] + positions[t_idx, j_idx]) / 2
        ax.plot(midpoints[:, 0], midpoints[:, 1], "x", color="red", ms=8, mew=2, label="collision")
    ax.set_title(title or f"{positions.shape[0] - 1} slots, {t_idx.size} colliding pair-slots", fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
    if path is not None:
        (fig or ax.figure).savefig(path)
    return ax


def record_episode(env, policy, seed: int | None = None, deterministic: bool = True) -> dict[str, Any]:
    """Run one episode of a joint UAV env (``gym.make("UAVURLLC-v0")``) with ``policy.predict``.

    :return: ``positions (T+1, N, 2)``, ``target (T+1, 2)``, ``actions (T, N)``, ``rewards (T,)`` and
        the step ``infos``; ``plot_trajectories(**{k: ep[k] for k in ("positions", "target")})`` draws it.
    """
    core = env.unwrapped.core
    obs, _ = env.reset(seed=seed)
    positions, target = [core.positions[0].copy()], [core.target[0].copy()]
    actions, rewards, infos = [], [], []
    state, episode_start = None, np.ones(1, dtype=bool)
    done = False
    while not done:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        positions.append(core.positions[0].copy())
        target.append(core.target[0].copy())
        actions.append(np.asarray(action))
        rewards.append(reward)
        infos.append(info)
    return {
        "positions": np.array(positions),
        "target": np.array(target),
        "actions": np.array(actions),
        "rewards": np.array(rewards),
        "infos": infos,
    }
