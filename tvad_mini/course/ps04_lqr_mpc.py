"""Problem set 04, LQR and MPC: the DARE by fixed-point iteration, the LQR step, box-constrained MPC.

Each check compares a student's function with the library's reference and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import control
import numpy as np

from ..control import latent_lqr, mpc_actions, mpc_problem
from .grading import check_against_reference, describe_difference


def random_system(rng: np.random.Generator, n: int = 2, m: int = 2):
    """A stabilisable (A, B) near an integrator and SPD costs Q, R."""
    A = np.eye(n) + 0.15 * rng.standard_normal((n, n))
    B = np.eye(n, m) + 0.3 * rng.standard_normal((n, m))
    q, r = rng.standard_normal((n, n)), rng.standard_normal((m, m))
    return A, B, q @ q.T + 0.5 * np.eye(n), 0.1 * (r @ r.T) + 0.1 * np.eye(m)


def check_dare_iteration(dare_iteration, seed: int = 0) -> None:
    """dare_iteration(A, B, Q, R) -> S must match control.dare's X."""
    rng = np.random.default_rng(seed)
    cases = [random_system(rng) for _ in range(4)] + [random_system(rng, 3, 1)]
    check_against_reference(dare_iteration, lambda A, B, Q, R: control.dare(A, B, Q, R)[0], cases,
                            "dare_iteration", hint="start from S = Q and repeat S <- Q + A'SA - A'SB "
                            "(R + B'SB)^-1 B'SA until it stops changing (a few hundred iterations).",
                            difference=lambda got, want: describe_difference(got, want, atol=1e-6, rtol=1e-6))


def check_lqr_step(lqr_step, seed: int = 0) -> None:
    """lqr_step(K, z, z_goal, low, high) -> clip(-K (z - z_goal)) row by row."""
    rng = np.random.default_rng(seed)
    cases = []
    for scale in (0.1, 1.0, 10.0, 10.0):
        A, B, Q, R = random_system(rng)
        K, _ = latent_lqr(A, B, Q, R)
        cases.append((K, scale * rng.standard_normal((6, 2)), scale * rng.standard_normal((6, 2)), -np.full(2, 3.0),
                      np.full(2, 3.0)))
    check_against_reference(
        lqr_step, lambda K, z, g, lo, hi: np.clip(-(z - g) @ K.T, lo, hi), cases, "lqr_step",
        hint="z and z_goal are batches of rows, so the feedback is -(z - z_goal) @ K.T; then clip to [low, high].")


def check_mpc_action(mpc_action, seed: int = 0) -> None:
    """mpc_action(A, B, Q, R, S, z0, z_goal, horizon, low, high) -> the first optimal action (n_u,)."""
    rng = np.random.default_rng(seed)
    cases = []
    for scale in (0.3, 5.0, 20.0):
        A, B, Q, R = random_system(rng)
        cases.append((A, B, Q, R, control.dare(A, B, Q, R)[0], scale * rng.standard_normal(2), np.zeros(2), 6,
                      -np.full(2, 1.0), np.full(2, 1.0)))

    def reference(A, B, Q, R, S, z0, goal, horizon, low, high):
        return mpc_actions(mpc_problem(A, B, Q, R, S, horizon, low, high), z0[None], goal[None])[0]

    check_against_reference(mpc_action, reference, cases, "mpc_action",
                            hint="cost: sum over t=1..H-1 of (z_t - z_g)'Q(z_t - z_g), plus u_t'Ru_t for "
                                 "t=0..H-1, plus the terminal (z_H - z_g)'S(z_H - z_g); constraints: the "
                                 "dynamics from z_0 and low <= u_t <= high.",
                            difference=lambda got, want: describe_difference(got, want, atol=2e-3, rtol=1e-3))
