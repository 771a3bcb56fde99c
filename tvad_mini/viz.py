"""Plots of worlds, observations and aliasing figures (matplotlib)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from .envs.moving_block import MovingBlock


def _axes(ax):
    return plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax


def draw_block_world(env: MovingBlock, state, ax=None, others=(), title: str | None = None):
    """The full 20x20 grid with the block at `state` (x, y), the sensed window outlined in blue
    and, hatched, any `others` states (e.g. the states aliased with this one)."""
    ax = _axes(ax)
    ax.imshow(env.render(np.atleast_2d(state))[0], cmap="Oranges", vmin=0, vmax=1.6,
              extent=(0, env.grid, env.grid, 0))
    for other in np.atleast_2d(np.asarray(others, dtype=float).reshape(-1, 2)):
        ax.add_patch(Rectangle(other, env.block_width, env.block_height, fill=False,
                               ec="0.35", ls="--", lw=0.8))
    (r0, r1), (c0, c1) = env.window_rows, env.window_cols
    ax.add_patch(Rectangle((c0, r0), c1 - c0, r1 - r0, fill=False, ec="tab:blue", lw=2))
    ax.set(xticks=range(0, env.grid + 1, 5), yticks=range(0, env.grid + 1, 5),
           title=title if title is not None else f"state {tuple(int(v) for v in np.ravel(state))}")
    return ax


def draw_observation(obs, ax=None, title: str = "observation", cmap="Blues"):
    """An observation mask (8, 12), or decoded probabilities, as an image with values in [0, 1]."""
    ax = _axes(ax)
    ax.imshow(np.asarray(obs), cmap=cmap, vmin=0, vmax=1)
    ax.set(xticks=[], yticks=[], title=title)
    return ax


def plot_encoder_floor(floors, ax=None):
    """The encoder floor (per-pixel MSE) against the history length 1..k."""
    ax = _axes(ax)
    floors = np.asarray(floors)
    ax.plot(np.arange(1, len(floors) + 1), floors, "o-")
    ax.set(xlabel="history length k (observations and actions seen)",
           ylabel="smallest possible 1-step MSE", title="encoder floor", xticks=range(1, len(floors) + 1))
    return ax


def plot_diverging_pair(env: MovingBlock, pair, action):
    """Two aliased states, their identical observation and their different observations after
    the same action (the paper's Fig. 4). Returns the figure."""
    pair, action = np.asarray(pair), np.asarray(action, dtype=float)
    after = env.step(pair, np.stack([action, action]))
    fig, axes = plt.subplots(2, 3, figsize=(9, 6))
    for row, (s, s_next) in enumerate(zip(pair, after)):
        draw_block_world(env, s, ax=axes[row, 0], title=f"s{row + 1} = {tuple(int(v) for v in s)}")
        draw_observation(env.observe(s[None])[0], ax=axes[row, 1], title=f"x{row + 1}: the same imprint")
        draw_observation(env.observe(s_next[None])[0], ax=axes[row, 2],
                         title=f"after u = {tuple(int(v) for v in action)}: different")
    fig.tight_layout()
    return fig


def state_colours(states, env: MovingBlock) -> np.ndarray:
    """An RGB colour per state (n, 2) -> (n, 3): red grows with x, blue with y."""
    s = np.asarray(states, dtype=float) / env.state_high
    return np.stack([s[:, 0], 0.35 * np.ones(len(s)), s[:, 1]], axis=1)


def plot_latent_space(latents, states, env: MovingBlock, ax=None, title: str = "latent space", **scatter):
    """Latents (n, 2) coloured by their true states (n, 2): red = x, blue = y."""
    ax = _axes(ax)
    latents = np.asarray(latents)
    ax.scatter(latents[:, 0], latents[:, 1], c=state_colours(states, env), s=scatter.pop("s", 6), **scatter)
    ax.set(title=title, xlabel="$z_1$", ylabel="$z_2$")
    return ax


def plot_controlled_trajectory(env: MovingBlock, trajectory: dict, trial: int = 0, goal=None, ax=None, title: str = ""):
    """The block's path (x, y) in one closed-loop trial, from `trajectory` of tv.closed_loop."""
    ax = _axes(ax)
    path = trajectory["states"][trial]
    ax.plot(path[:, 0], path[:, 1], "o-", color="tab:orange", ms=4, label="block (x, y)")
    ax.plot(*path[0], "s", color="0.3", label="start")
    if goal is not None:
        ax.plot(*np.asarray(goal), "*", color="tab:green", ms=14, label="goal")
    ax.set(xlim=(-0.5, env.state_high[0] + 0.5), ylim=(env.state_high[1] + 0.5, -0.5), xlabel="x", ylabel="y",
           title=title, aspect="equal")
    return ax
