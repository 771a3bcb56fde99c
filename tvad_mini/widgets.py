"""Interactive explorers. Each widget's callback is a plain function tests can call."""
from __future__ import annotations

import ipywidgets as W
from IPython.display import display
import matplotlib.pyplot as plt
import numpy as np

from . import aliasing, viz
from .envs.moving_block import MovingBlock


def aliased_with(env: MovingBlock, state) -> np.ndarray:
    """Every other state of `env` whose observation equals that of `state`, (m, 2)."""
    states = env.all_states()
    same = np.all(env.observe(states) == env.observe(np.atleast_2d(state)), axis=(1, 2))
    same &= np.any(states != np.asarray(state), axis=1)
    return states[same]


def show_aliasing(env: MovingBlock, x: int, y: int):
    """Draw the state (x, y), the sensed window, its observation and every state aliased with it.
    Returns (figure, aliased states (m, 2))."""
    state = np.array([x, y])
    others = aliased_with(env, state)
    fig, (left, right) = plt.subplots(1, 2, figsize=(7, 3.4), width_ratios=(1, 1.2))
    viz.draw_block_world(env, state, ax=left, others=others)
    viz.draw_observation(env.observe(state[None])[0], ax=right,
                         title=f"observation: shared by {len(others) + 1} state(s)")
    fig.tight_layout()
    return fig, others


def aliasing_explorer(env: MovingBlock) -> W.Widget:
    """Sliders for x and y; shows the grid, the window, the observation and its aliases."""
    x = W.IntSlider(0, 0, int(env.state_high[0]), description="x (column)")
    y = W.IntSlider(0, 0, int(env.state_high[1]), description="y (row)")
    out = W.Output()
    n_classes = len(aliasing.aliasing_classes(env.observe(env.all_states())))

    def redraw(_=None):
        with out:
            out.clear_output(wait=True)
            fig, others = show_aliasing(env, x.value, y.value)
            display(fig)
            plt.close(fig)
            print(f"{len(others)} other state(s) look the same; the world has {n_classes} distinct observations")

    x.observe(redraw, "value")
    y.observe(redraw, "value")
    redraw()
    return W.VBox([W.HBox([x, y]), out])
