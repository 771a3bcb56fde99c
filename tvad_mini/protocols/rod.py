"""The rod world's protocol (paper section 5.3, Tables 2 and 6): latent LQR (R = r I) from the
tracker's latent for 20 steps, from random starts to the goal pose, given only as its imprint;
the pose error in mm and the final imprint's error."""
from __future__ import annotations

import numpy as np

from ..control import LQR
from ..ideal import alike, ideal_control_trials
from ..trials import Trials, control_trials

TABLE2 = {"n_trials": 50, "steps": 20, "r": 0.1, "seed": 0}
TOLERANCE_MM = 5.0                  # a trial that ends within this of the goal reached it


def lqr_trials(env, model, n_trials: int = TABLE2["n_trials"], steps: int = TABLE2["steps"], r: float = TABLE2["r"],
               seed: int = TABLE2["seed"], starts=None) -> Trials:
    """Table 2's trials of `model` on the rod world `env` (any sensor and rod, the model
    trained for that sensor): from random starts, or the given `starts` (m, 3)."""
    return control_trials(env, model, LQR(model, r=r), n_trials, steps, seed, starts)


def imprint_errors(env, trials: Trials) -> np.ndarray:
    """Table 6: per trial the per-pixel MSE of the final imprint to the goal's, (n,) float64."""
    final, goal = trials.trajectory["obs"][:, -1], env.observe(env.goal_state[None])
    return ((final - goal) ** 2).reshape(len(final), -1).mean(axis=1, dtype=np.float64)


KNOWS = ("state", "observation", "history")       # what the ideal controllers may know here


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = TABLE2["n_trials"],
                 seed: int = TABLE2["seed"]) -> Trials:
    """Table 2's trials with an ideal controller (tvad_mini.ideal)."""
    return ideal_control_trials(env, knows, n_trials, TABLE2["steps"], seed, representative)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that end within TOLERANCE_MM of the goal."""
    return trials.within(TOLERANCE_MM)


def two_sided(env, states) -> np.ndarray:
    """(n,) bool: which poses (n, 3) share their imprint with poses on both sides of the goal
    along the rod (y above and below the goal's y, each at least `distinct` from the pose):
    the poses whose side of the goal no imprint tells."""
    states = env.check_states(states)
    candidates = env.class_candidates(states)
    members = alike(env, states, candidates)
    far = np.abs(candidates[..., 1] - states[:, None, 1]) >= env.distinct[1]
    side = candidates[..., 1] - env.goal_state[1]
    return np.any(members & far & (side > 0), axis=1) & np.any(members & far & (side < 0), axis=1)
