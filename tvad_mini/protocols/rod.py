"""The rod world's protocol (paper section 5.3, Tables 2 and 6): latent LQR (R = r I) from the
tracker's latent for 20 steps, from random starts to the goal pose, given only as its imprint;
the pose error in mm and the final imprint's error."""
from __future__ import annotations

import numpy as np

from ..control import LQR
from ..trials import Trials, control_trials

TABLE2 = {"n_trials": 50, "steps": 20, "r": 0.1, "seed": 0}


def lqr_trials(env, model, n_trials: int = TABLE2["n_trials"], steps: int = TABLE2["steps"], r: float = TABLE2["r"],
               seed: int = TABLE2["seed"], starts=None) -> Trials:
    """Table 2's trials of `model` on the rod world `env` (any sensor and rod, the model
    trained for that sensor): from random starts, or the given `starts` (m, 3)."""
    return control_trials(env, model, LQR(model, r=r), n_trials, steps, seed, starts)


def imprint_errors(env, trials: Trials) -> np.ndarray:
    """Table 6: per trial the per-pixel MSE of the final imprint to the goal's, (n,) float64."""
    final, goal = trials.trajectory["obs"][:, -1], env.observe(env.goal_state[None])
    return ((final - goal) ** 2).reshape(len(final), -1).mean(axis=1, dtype=np.float64)
