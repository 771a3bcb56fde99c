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
