"""The ladder: what the parts of the latent pipeline cost control, found by giving a controller
the truth in place of one learned part at a time.

Below the ideal controllers (tvad_mini.ideal), which know the true dynamics, sits LQR acting on
the true pose with a linear model of it, s' = A s + B u, fitted by least squares to the training
transitions, as a latent model's (A, B) is fitted to its latents. It needs no chart, no search
and no tracker, so it measures what a linear model and the LQR's weights cost by themselves:
- in the world's units (mm and rad), the weights Q = I, R = r I put a 10 mm error far above a
  10 mm move;
- in the standardised pose (each coordinate over its spread in the training data, the scale of a
  learned latent) the same weights make a coordinate of wide spread, like y along the rod, cheap
  to leave wrong.
"""
from __future__ import annotations

import numpy as np

from .control import latent_lqr, lqr_actions
from .data import Trajectories
from .settings import check_count, check_real
from .trials import Trials, starts_and_goals


def pose_scale(train: Trajectories, standardised: bool) -> np.ndarray:
    """(state_dim,): the training poses' standard deviation per coordinate, or ones."""
    states = train.states.reshape(-1, train.states.shape[-1])
    return states.std(axis=0) if standardised else np.ones(states.shape[1])


def pose_model(train: Trajectories, scale) -> tuple[np.ndarray, np.ndarray]:
    """(A (ds, ds), B (ds, du)): least squares s'/scale = A s/scale + B u over every training
    transition (N * T of them)."""
    s = train.states / np.asarray(scale, dtype=np.float64)
    inputs = np.concatenate([s[:, :-1], train.actions], axis=2).reshape(-1, s.shape[2] + train.actions.shape[2])
    fit, *_ = np.linalg.lstsq(inputs, s[:, 1:].reshape(-1, s.shape[2]), rcond=None)
    return fit[:s.shape[2]].T, fit[s.shape[2]:].T


def pose_lqr_closed_loop(env, train: Trajectories, start_states, goal_states, steps: int,
                         standardised: bool = False, r: float = 0.1) -> Trials:
    """LQR (Q = I, R = r I) on pose_model(train) acting on the true pose, in the world's units or
    standardised (pose_scale), from each start (n, ds) towards its goal for `steps` steps, all
    trials at once. Trials' trajectory: states (n, T+1, ds), actions (n, T, du) as applied."""
    check_count("steps", steps)
    check_real("r", r, 0.0, strict=True)
    starts, goals = env.check_states(start_states, "start_states"), env.check_states(goal_states, "goal_states")
    if starts.shape != goals.shape:
        raise ValueError(f"start_states and goal_states must have the same shape, got {starts.shape} and {goals.shape}")
    scale = pose_scale(train, standardised)
    A, B = pose_model(train, scale)
    K, _ = latent_lqr(A, B, np.eye(len(A)), r * np.eye(B.shape[1]))
    states, actions = [starts], []
    for _ in range(steps):
        u = env.applied_actions(lqr_actions(K, states[-1] / scale, goals / scale, env.action_low, env.action_high))
        states.append(env.step(states[-1], u))
        actions.append(u)
    n = len(starts)
    return Trials(states[-1], env.pose_error(states[-1], goals), np.full(n, steps), [None] * n, steps,
                  {"states": np.stack(states, 1), "actions": np.stack(actions, 1)})


def pose_lqr_trials(env, train: Trajectories, n_trials: int, steps: int, seed: int = 0,
                    standardised: bool = False, r: float = 0.1) -> Trials:
    """A world's control protocol (starts_and_goals(env, n_trials, seed)) with pose_lqr_closed_loop."""
    return pose_lqr_closed_loop(env, train, *starts_and_goals(env, n_trials, seed), steps, standardised, r)
