"""The moving block (paper appendix B.2): a 3x12 block on a 20x20 grid seen through a 12x8 window.

State (x, y) is the column and row of the block's top-left cell. The window covers columns
4-15 and rows 6-13, so the observation is an (8, 12) binary mask. Many states share an
observation: this is the geometric aliasing the course is about. With window="full" the
sensor sees the whole (20, 20) grid and no two states look alike: the ablation that shows
what aliasing alone costs.
"""
from __future__ import annotations

import numpy as np

from ..arrays import as_array
from .base import Env, as_rng, sampler


class MovingBlock(Env):
    name = "moving_block"
    discrete = True
    grid = 20                      # cells per side
    block_width, block_height = 3, 12
    WINDOWS = {"centre": ((6, 14), (4, 16)), "full": ((0, 20), (0, 20))}   # [start, stop) rows, columns
    state_dim = 2
    action_dim = 2
    action_low = np.array([-3.0, -3.0])
    action_high = np.array([3.0, 3.0])
    state_low = np.array([0, 0])
    state_high = np.array([grid - block_width, grid - block_height])      # (17, 8)
    state_labels = ("x [cells]", "y [cells]")
    error_unit = "cells"
    distinct = np.array([1, 1])                # states a cell apart are different
    scan_step = np.array([1, 1])               # the aliasing scan visits every cell
    goal_state = np.array([5, 0])              # one unaliased goal (Table 1 draws its goals among the unaliased)

    def __init__(self, window: str = "centre"):
        if not isinstance(window, str) or window not in self.WINDOWS:
            raise ValueError(f"window must be one of {list(self.WINDOWS)}, got {window!r}")
        self.window = window
        self.window_rows, self.window_cols = self.WINDOWS[window]
        self.obs_shape = (self.window_rows[1] - self.window_rows[0], self.window_cols[1] - self.window_cols[0])

    @property
    def settings(self) -> dict:
        return {"window": self.window}

    def all_states(self) -> np.ndarray:
        """The 18 x 9 = 162 states, (162, 2) int64, ordered by x then y."""
        xs, ys = np.meshgrid(np.arange(self.state_high[0] + 1), np.arange(self.state_high[1] + 1),
                             indexing="ij")
        return np.stack([xs.ravel(), ys.ravel()], axis=1).astype(np.int64)

    def sample_states(self, n: int, rng) -> np.ndarray:
        """n states drawn uniformly with replacement, (n, 2) int64."""
        n, rng = sampler(n, rng)
        return rng.integers(0, self.state_high + 1, size=(n, 2)).astype(np.int64)

    def unaliased_states(self) -> np.ndarray:
        """The states whose observation no other state shares, (m, 2) int64, in all_states' order."""
        states = self.all_states()
        _, inverse, counts = np.unique(self.observe(states).reshape(len(states), -1), axis=0,
                                       return_inverse=True, return_counts=True)
        return states[counts[inverse.ravel()] == 1]

    def goal_states(self, n: int, rng) -> np.ndarray:
        """The Table 1 protocol's goals: n states drawn uniformly among the unaliased ones
        (an observation no other state shares), (n, 2) int64."""
        n, rng = sampler(n, rng)
        unaliased = self.unaliased_states()
        return unaliased[rng.integers(0, len(unaliased), n)]

    def sample_actions(self, n: int, rng) -> np.ndarray:
        """n integer actions uniform in [-3, 3]^2, (n, 2) float64."""
        n, rng = sampler(n, rng)
        return rng.integers(-3, 4, size=(n, 2)).astype(np.float64)

    def sample_actions_in_bounds(self, states, rng) -> np.ndarray:
        """Per state, an integer action uniform among those of [-3, 3]^2 that keep the block
        on the grid (each axis independently), (n, 2) float64."""
        states, rng = self.check_states(states), as_rng(rng)
        low = np.maximum(self.action_low, -states)
        high = np.minimum(self.action_high, self.state_high - states)
        return rng.integers(low, high + 1).astype(np.float64)

    def check_states(self, states, name: str = "states") -> np.ndarray:
        """Validate grid states: integer (n, 2) with 0 <= x <= 17 and 0 <= y <= 8."""
        states = as_array(states, name, (None, 2))
        if not np.all(states == np.round(states)):
            raise ValueError(f"{name} must hold integer cells (x, y), got non-integer values")
        states = states.astype(np.int64)
        if np.any(states < 0) or np.any(states > self.state_high):
            raise ValueError(f"{name} must lie in the grid: 0 <= x <= {self.state_high[0]}, "
                             f"0 <= y <= {self.state_high[1]}")
        return states

    def render(self, states) -> np.ndarray:
        """The full grid with the block drawn, (n, 20, 20) bool; rows are y, columns x."""
        states = self.check_states(states)
        cells = np.arange(self.grid)
        x, y = states[:, :1], states[:, 1:]
        in_cols = (cells >= x) & (cells < x + self.block_width)      # (n, 20) over columns
        in_rows = (cells >= y) & (cells < y + self.block_height)     # (n, 20) over rows
        return in_rows[:, :, None] & in_cols[:, None, :]

    def observe(self, states) -> np.ndarray:
        """The sensed window of each state, (n, *obs_shape) float32 binary mask: (n, 8, 12), or
        (n, 20, 20) with window="full"."""
        (r0, r1), (c0, c1) = self.window_rows, self.window_cols
        return self.render(states)[:, r0:r1, c0:c1].astype(np.float32)

    def applied_actions(self, actions) -> np.ndarray:
        """Actions clipped to [-3, 3] and rounded to whole cells (half to even), (n, 2) float64."""
        return np.rint(super().applied_actions(actions))

    def step(self, states, actions) -> np.ndarray:
        """Move by the applied actions; the block stops at the grid's edges.
        (n, 2), (n, 2) -> (n, 2) int64."""
        states = self.check_states(states)
        actions = self.applied_actions(actions).astype(np.int64)
        if len(actions) != len(states):
            raise ValueError(f"actions must have one row per state: got {len(actions)} actions "
                             f"for {len(states)} states")
        return np.clip(states + actions, 0, self.state_high)

    def pose_error(self, states, goals) -> np.ndarray:
        """Manhattan distance in cells, (n,) float64."""
        states = self.check_states(states)
        goals = self.check_states(goals, "goals")
        if len(goals) != len(states):
            raise ValueError(f"goals must have one row per state: got {len(goals)} for {len(states)}")
        return np.abs(states - goals).sum(axis=1).astype(np.float64)

    def draw(self, state, ax=None, others=(), title: str | None = None):
        """The full 20x20 grid with the block at `state` (x, y), the sensed window outlined in
        blue and, dashed, any `others` states (e.g. the states aliased with this one)."""
        import matplotlib.pyplot as plt
        from matplotlib.patches import Rectangle
        ax = plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax
        state = self.check_states(np.reshape(state, (1, 2)), "state")[0]
        ax.imshow(self.render(state[None])[0], cmap="Oranges", vmin=0, vmax=1.6, extent=(0, self.grid, self.grid, 0))
        for other in np.asarray(others, dtype=float).reshape(-1, 2):
            ax.add_patch(Rectangle(other, self.block_width, self.block_height, fill=False, ec="0.35", ls="--", lw=0.8))
        (r0, r1), (c0, c1) = self.window_rows, self.window_cols
        ax.add_patch(Rectangle((c0, r0), c1 - c0, r1 - r0, fill=False, ec="tab:blue", lw=2))
        ax.set(xticks=range(0, self.grid + 1, 5), yticks=range(0, self.grid + 1, 5),
               title=title if title is not None else f"state ({state[0]}, {state[1]})")
        return ax


# The reference recipes of this world (tvad_mini.recipes: `tv.pretrained(name, kind)`): the world,
# the data (paper appendix B.2 and Table 1: 500 random trajectories of 20 steps to train on, 500
# others to test on, collected with a policy) and each model's config and training options.
DATA = {"train": {"n_traj": 500, "horizon": 20, "seed": 0}, "test": {"n_traj": 500, "horizon": 20, "seed": 1}}
# Recipes searched on in-bounds data, each model within 30 s of training on one core, and
# checked on several data seeds: the decoder-only models' fit varies with the dataset. Measured
# (reconstruction MSE; 1/5/10-step MSE; one-step exactness from unaliased x_t, the issue's >= 95%):
# AE: 1000 steps at batch 1024: rec 8.4e-3; 4000 steps at batch 256: 1.7e-3 (the paper's 2.2e-3).
# E2C: w_cons 1 keeps rec near 1e-2 whatever the steps; w_cons 0.1: rec 5.5e-3, 1-step 12e-3;
#   w_cons 0.01 lets A contract (eigenvalue 0.53) and the 5/10-step errors triple.
# AD: rollouts of 4 steps, lr 3e-3 (the earlier recipe): exact 0.79; rollouts of 8-16 worse
#   (0.52-0.68); 1-step rollouts, lr 1e-2, codebook_lr 0.1, 5500 steps: exact 0.978 on one
#   dataset, 0.78-0.79 on two others (the codebook's chart folds; more steps or batch 128 do
#   not unfold it).
# VAD: with init_log_var -1 the outcome depends on the dataset: exact 0.967 on one, 0.75 and
#   0.52-0.57 (five training seeds) on others, whose charts fold. A wide start, init_log_var 1
#   (the search sees blurred latents first and settles the chart before the variance shrinks),
#   gives 0.86-0.89 at 4500 steps and 0.92-0.95 at 6000 on three datasets; init_log_var 2:
#   0.87-0.88; w_cons 10: 0.84-0.87; 2-step rollouts: 0.88-1.00 but 40 s; batch 128 x 9000
#   steps: 0.91-0.95 in 37 s.
MODELS = {
    "ae": {"config": {}, "train": {"steps": 4000, "lr": 3e-3, "batch_size": 256}},
    "e2c": {"config": {}, "train": {"steps": 4000, "lr": 3e-3, "batch_size": 256, "w_cons": 0.1}},
    "ad": {"config": {}, "train": {"steps": 5500, "lr": 1e-2, "codebook_lr": 0.1, "w_cons": 10.0,
                                   "batch_size": 256}},
    "vad": {"config": {"init_log_var": 1.0},
            "train": {"steps": 5500, "lr": 1e-2, "codebook_lr": 0.1, "w_rec": 3.0, "w_cons": 3.0,
                      "batch_size": 256}},
}
# The full window's 20 x 20 images cost more per step: fewer steps keep each model within 30 s
# (all four still reach the goal in every trial; 4000-5500 steps fit better but take 38-48 s).
FULL_WINDOW_MODELS = {
    "ae": {"config": {}, "train": {**MODELS["ae"]["train"], "steps": 2000}},
    "e2c": {"config": {}, "train": {**MODELS["e2c"]["train"], "steps": 2000}},
    "ad": {"config": {}, "train": {**MODELS["ad"]["train"], "steps": 3500}},
    "vad": {"config": MODELS["vad"]["config"], "train": {**MODELS["vad"]["train"], "steps": 3000}},
}
RECIPES = {
    "moving_block": {"world": {"name": "moving_block", "settings": {}}, "data": {**DATA, "policy": "in_bounds"},
                     "models": MODELS},
    "moving_block_walls": {"world": {"name": "moving_block", "settings": {}}, "data": {**DATA, "policy": "uniform"},
                           "models": MODELS},
    "moving_block_full": {"world": {"name": "moving_block", "settings": {"window": "full"}},
                          "data": {**DATA, "policy": "in_bounds"}, "models": FULL_WINDOW_MODELS},
}
WORLD = MovingBlock
