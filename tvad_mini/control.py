"""Controllers in the latent space of a model with linear dynamics z' = A z + B u.

`LQR` solves the discrete algebraic Riccati equation once (control.dlqr) and clips its action to
the world's box, as the paper does; `MPC` solves a box-constrained finite-horizon problem with
cvxpy each step, built once with parameters and re-solved warm.
"""
from __future__ import annotations

import warnings

import control
import cvxpy as cp
import numpy as np

from .envs import make_env


def _matrix(value, name: str) -> np.ndarray:
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    value = np.asarray(value, dtype=np.float64)
    if value.ndim != 2 or not np.all(np.isfinite(value)):
        raise ValueError(f"{name} must be a finite 2-D matrix, got shape {value.shape}")
    return value


def _cost_matrix(value, name: str, size: int, default: np.ndarray, definite: bool) -> np.ndarray:
    """Validate a cost matrix: (size, size), symmetric, positive (semi)definite; symmetrised."""
    value = default if value is None else _matrix(value, name)
    if value.shape != (size, size):
        raise ValueError(f"{name} must have shape ({size}, {size}), got {value.shape}")
    if not np.allclose(value, value.T, atol=1e-10):
        raise ValueError(f"{name} must be symmetric")
    value = (value + value.T) / 2
    smallest = np.linalg.eigvalsh(value).min()
    if (definite and smallest <= 0) or smallest < -1e-10:
        raise ValueError(f"{name} must be positive {'definite' if definite else 'semidefinite'}, "
                         f"its smallest eigenvalue is {smallest:.3g}")
    return value


def is_stabilisable(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> bool:
    """PBH test: every eigenvalue |lambda| >= 1 of A has rank [A - lambda I, B] = n."""
    n = len(A)
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1 - tol and np.linalg.matrix_rank(np.hstack([A - lam * np.eye(n), B]), tol=1e-8) < n:
            return False
    return True


def _as_latents(z, name: str, n_z: int) -> np.ndarray:
    if hasattr(z, "detach"):
        z = z.detach().cpu().numpy()
    z = np.asarray(z, dtype=np.float64)
    if z.ndim != 2 or z.shape[1] != n_z or not np.all(np.isfinite(z)):
        raise ValueError(f"{name} must be a finite array of shape (n, {n_z}), got {z.shape}")
    return z


def world_box(model) -> tuple[np.ndarray, np.ndarray]:
    """The action box of the world a model was made for: (low, high), each (n_u,)."""
    if hasattr(model, "action_low"):
        return model.action_low, model.action_high
    if hasattr(model, "env_name"):
        env = make_env(model.env_name)
        return env.action_low, env.action_high
    raise ValueError("action_low and action_high are needed: pass them or use a model made for a world")


class LatentController:
    """Shared set-up: the model's (A, B), cost matrices and the action box."""

    def __init__(self, model, Q=None, R=None, r: float = 0.1, action_low=None, action_high=None):
        self.A, self.B = _matrix(model.A, "model.A"), _matrix(model.B, "model.B")
        n_z, n_u = self.B.shape
        if self.A.shape != (n_z, n_z):
            raise ValueError(f"model.A must be ({n_z}, {n_z}) to match model.B {self.B.shape}, got {self.A.shape}")
        if not is_stabilisable(self.A, self.B):
            raise ValueError("the model's (A, B) is not stabilisable: some unstable mode of A cannot be "
                             "reached by B, so no controller can drive the latent to the goal")
        self.Q = _cost_matrix(Q, "Q", n_z, np.eye(n_z), definite=False)
        self.R = _cost_matrix(R, "R", n_u, r * np.eye(n_u), definite=True)
        low, high = action_low, action_high
        if low is None or high is None:
            box = world_box(model)
            low, high = box[0] if low is None else low, box[1] if high is None else high
        self.action_low = np.broadcast_to(np.asarray(low, dtype=np.float64), (n_u,)).copy()
        self.action_high = np.broadcast_to(np.asarray(high, dtype=np.float64), (n_u,)).copy()
        self.K, self.S, _ = control.dlqr(self.A, self.B, self.Q, self.R)   # u = -K (z - z_goal)

    def act(self, z, z_goal) -> np.ndarray:
        raise NotImplementedError


class LQR(LatentController):
    """Infinite-horizon discrete LQR on the latent dynamics: u = clip(-K (z - z_goal)).

    Q defaults to I (n_z, n_z), R to r I (n_u, n_u); K (n_u, n_z) comes from the DARE.
    """

    def act(self, z, z_goal) -> np.ndarray:
        """z, z_goal: (n, n_z) -> actions (n, n_u) clipped to the action box."""
        n_z = self.A.shape[0]
        z, z_goal = _as_latents(z, "z", n_z), _as_latents(z_goal, "z_goal", n_z)
        u = -(z - z_goal) @ self.K.T
        return np.clip(u, self.action_low, self.action_high)


class MPC(LatentController):
    """Box-constrained linear MPC over `horizon` steps with the LQR cost-to-go S as terminal cost.

    min  sum_{t=1..H} (z_t - z_g)' Q (z_t - z_g) + sum_{t=0..H-1} u_t' R u_t  (+ terminal S)
    s.t. z_{t+1} = A z_t + B u_t,  action_low <= u_t <= action_high.
    One cvxpy problem per batch size, built once with Parameters (DPP), re-solved warm.
    """

    def __init__(self, model, horizon: int = 10, Q=None, R=None, r: float = 0.1,
                 action_low=None, action_high=None, solver: str = "OSQP"):
        super().__init__(model, Q, R, r, action_low, action_high)
        if int(horizon) < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.horizon, self.solver = int(horizon), solver
        self._problems: dict[int, tuple] = {}

    def _problem(self, n: int):
        """The problem for n trials at once: (problem, z0, z_goal, u) with z0, z_goal Parameters."""
        if n not in self._problems:
            n_z, n_u = self.B.shape
            H = self.horizon
            z0, goal = cp.Parameter((n, n_z)), cp.Parameter((n, n_z))
            z, u = cp.Variable((n, n_z * (H + 1))), cp.Variable((n, n_u * H))
            zs = [z[:, t * n_z:(t + 1) * n_z] for t in range(H + 1)]
            us = [u[:, t * n_u:(t + 1) * n_u] for t in range(H)]
            Lq, Lr, Ls = (np.linalg.cholesky(M + 1e-12 * np.eye(len(M))).T for M in (self.Q, self.R, self.S))
            cost = sum(cp.sum_squares((zs[t] - goal) @ Lq.T) + cp.sum_squares(us[t - 1] @ Lr.T)
                       for t in range(1, H)) + cp.sum_squares(us[H - 1] @ Lr.T)
            cost += cp.sum_squares((zs[H] - goal) @ Ls.T)
            constraints = [zs[0] == z0]
            constraints += [zs[t + 1] == zs[t] @ self.A.T + us[t] @ self.B.T for t in range(H)]
            constraints += [u >= np.tile(self.action_low, H), u <= np.tile(self.action_high, H)]
            problem = cp.Problem(cp.Minimize(cost), constraints)
            assert problem.is_dpp()
            self._problems[n] = (problem, z0, goal, u)
        return self._problems[n]

    def act(self, z, z_goal) -> np.ndarray:
        """z, z_goal: (n, n_z) -> the first action of each optimal plan, (n, n_u)."""
        n_z, n_u = self.B.shape
        z, z_goal = _as_latents(z, "z", n_z), _as_latents(z_goal, "z_goal", n_z)
        problem, z0, goal, u = self._problem(len(z))
        z0.value, goal.value = z, z_goal
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)   # cvxpy's "solution may be inaccurate"
            problem.solve(solver=self.solver, warm_start=True)
        if problem.status not in ("optimal", "optimal_inaccurate"):
            raise RuntimeError(f"MPC solve failed with status {problem.status!r}")
        return np.clip(u.value[:, :n_u], self.action_low, self.action_high)  # only solver round-off is clipped
