"""The moving block's protocol (paper Table 1): from random starts to unaliased goals, given to
the controller only as their observation, for 10 steps; the pose error in cells."""
from __future__ import annotations

from ..control import LQR, MPC
from ..ideal import ideal_control_trials
from ..trials import Trials, control_trials

TABLE1 = {"n_trials": 100, "steps": 10, "r": 0.1, "mpc_horizon": 10, "seed": 0}


def controller(model, name: str, r: float = TABLE1["r"], horizon: int = TABLE1["mpc_horizon"], Q=None):
    """The Table 1 controller `name` ("lqr": clipped LQR, "mpc": box-constrained MPC over
    `horizon` steps) of a model, with R = r I and Q (default I)."""
    if name not in ("lqr", "mpc"):
        raise ValueError(f"controller must be 'lqr' or 'mpc', got {name!r}")
    return LQR(model, Q=Q, r=r) if name == "lqr" else MPC(model, horizon=horizon, Q=Q, r=r)


def lqr_trials(env, model, name: str = "lqr", n_trials: int = TABLE1["n_trials"], steps: int = TABLE1["steps"],
               seed: int = TABLE1["seed"]) -> Trials:
    """Table 1's trials of `model` with the controller `name` ("lqr" or "mpc") on `env`."""
    return control_trials(env, model, controller(model, name), n_trials, steps, seed)


KNOWS = ("state", "observation", "history")       # what the ideal controllers may know here


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = TABLE1["n_trials"],
                 seed: int = TABLE1["seed"]) -> Trials:
    """Table 1's trials with an ideal controller (tvad_mini.ideal)."""
    return ideal_control_trials(env, knows, n_trials, TABLE1["steps"], seed, representative)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that end exactly on the goal."""
    return trials.within(0.0)
