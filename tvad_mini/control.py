"""Controllers in the latent space of a model with linear dynamics z' = A z + B u.

The cores are plain functions on arrays, in python-control's style: `K, S = latent_lqr(A, B,
Q, R)`, and a box-constrained MPC problem built once with cvxpy Parameters
(`mpc_problem`) and re-solved warm (`mpc_actions`). `LQR(model, ...)` and `MPC(model, ...)`
are thin wrappers that take (A, B) and the action box from a model; LQR clips its action to
the box, as the paper does.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import cvxpy as cp
import numpy as np

from .arrays import as_array
from .settings import check_count


def is_stabilisable(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> bool:
    """PBH test: every eigenvalue |lambda| >= 1 of A has rank [A - lambda I, B] = n."""
    n = len(A)
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1 - tol and np.linalg.matrix_rank(np.hstack([A - lam * np.eye(n), B]), tol=1e-8) < n:
            return False
    return True


def system(A, B) -> tuple[np.ndarray, np.ndarray]:
    """Validated (A (n_z, n_z), B (n_z, n_u)) float64; ValueError if not stabilisable."""
    B = as_array(B, "B", ("n_z", "n_u"))
    A = as_array(A, "A", (B.shape[0], B.shape[0]))
    if not is_stabilisable(A, B):
        raise ValueError("(A, B) is not stabilisable: some unstable mode of A cannot be "
                         "reached by B, so no controller can drive the latent to the goal")
    return A, B


def cost_matrix(value, name: str, size: int, definite: bool) -> np.ndarray:
    """A validated cost matrix: (size, size), symmetric, positive (semi)definite; symmetrised."""
    value = as_array(value, name, (size, size))
    if not np.allclose(value, value.T, atol=1e-10):
        raise ValueError(f"{name} must be symmetric")
    value = (value + value.T) / 2
    smallest = np.linalg.eigvalsh(value).min()
    if (definite and smallest <= 0) or smallest < -1e-10:
        raise ValueError(f"{name} must be positive {'definite' if definite else 'semidefinite'}, "
                         f"its smallest eigenvalue is {smallest:.3g}")
    return value


def action_box(low, high, n_u: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high), each (n_u,) float64 (scalars broadcast), with low <= high."""
    low, high = (as_array(np.broadcast_to(value, (n_u,)) if np.ndim(value) == 0 else value, name, (n_u,)).copy()
                 for value, name in ((low, "action_low"), (high, "action_high")))
    if np.any(low > high):
        raise ValueError(f"action_low must be <= action_high in every entry, got {low} and {high}")
    return low, high


# Every protocol's latent LQR and MPC (Tables 1-3, the collar rod) weigh by spread_weights with
# this r: one rule for every model and world, where Q = I, R = r I moves with the latent's
# arbitrary scale. Chosen by issue 32's sweep (benchmarks/bench_lqr_weights.py, docs/models.md).
PROTOCOL_R = 0.01
WEIGHTS_NOTE = (f"latent LQR weighted by the training latents' spread (control.spread_weights, r = {PROTOCOL_R:g}: "
                "Q their inverse covariance / n_z, R in units of the action box)")


def unpack_weights(weights) -> tuple:
    """(Q, R) of `weights`: None (each left to the controller's default) or a pair (Q, R)."""
    if weights is None:
        return None, None
    if not (isinstance(weights, (tuple, list)) and len(weights) == 2):
        raise ValueError(f"weights must be None or a pair (Q, R) of cost matrices, got {type(weights).__name__}")
    return tuple(weights)


def spread_weights(latents, action_low, action_high, r: float = PROTOCOL_R) -> tuple[np.ndarray, np.ndarray]:
    """Q, R that do not depend on the latent's arbitrary scale (Bryson's rule, in the latent's
    own metric): Q = Sigma^-1 / n_z with Sigma the covariance of the training latents
    (C, n_z), and R = r diag(2 / (high - low))^2 / n_u, each action in units of its box's
    half-width. Mapping the latent by any invertible M (z -> M z, so A -> M A M^-1, B -> M B,
    Sigma -> M Sigma M^T) or changing an action's unit leaves the LQR's actions unchanged."""
    latents = as_array(latents, "latents", ("C", "n_z"))
    if len(latents) <= latents.shape[1]:
        raise ValueError(f"latents must hold more than n_z = {latents.shape[1]} rows for a covariance, got {len(latents)}")
    n_z = latents.shape[1]
    low, high = action_box(action_low, action_high, np.size(action_low))
    if np.any(high <= low):
        raise ValueError(f"every action must have a box of positive width, got low {low} and high {high}")
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"r must be a finite number > 0, got {r!r}")
    spread = np.cov(latents, rowvar=False).reshape(n_z, n_z)
    if np.linalg.matrix_rank(spread) < n_z:
        raise ValueError("the latents' covariance is singular: some latent direction never varies")
    Q = np.linalg.inv(spread) / n_z
    return (Q + Q.T) / 2, r * np.diag((2.0 / (high - low)) ** 2) / len(low)


def latent_lqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """K, S = latent_lqr(A, B, Q, R): the infinite-horizon discrete LQR gain and cost-to-go.

    Parameters
    ----------
    A : (n_z, n_z) latent transition matrix; B : (n_z, n_u) latent input matrix
    Q : (n_z, n_z) symmetric positive semidefinite state cost
    R : (n_u, n_u) symmetric positive definite input cost

    Returns K (n_u, n_z), with u = -K (z - z_goal), and S (n_z, n_z), the DARE's solution.
    """
    A, B = system(A, B)
    return dlqr(A, B, cost_matrix(Q, "Q", len(A), definite=False), cost_matrix(R, "R", B.shape[1], definite=True))


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """latent_lqr for arrays already checked (system, cost_matrix): control.dlqr's K and S."""
    K, S, _ = control.dlqr(A, B, Q, R)
    return K, S


def lqr_actions(K: np.ndarray, z, z_goal, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """clip(-K (z - z_goal), low, high) row by row: z, z_goal (n, n_z) -> (n, n_u)."""
    z, z_goal = latent_pair(z, z_goal, K.shape[1])
    return np.clip(-(z - z_goal) @ K.T, low, high)


def latent_pair(z, z_goal, n_z: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated latents and goals, both (n, n_z) with the same n >= 1."""
    z, z_goal = as_array(z, "z", ("n", n_z)), as_array(z_goal, "z_goal", ("n", n_z))
    if len(z) != len(z_goal) or len(z) == 0:
        raise ValueError(f"z and z_goal must have the same number n >= 1 of rows, got {len(z)} and {len(z_goal)}")
    return z, z_goal


@dataclass(frozen=True)
class MPCProblem:
    """A compiled box-constrained MPC problem for n trials: set z0 and goal, then solve."""

    problem: cp.Problem
    z0: cp.Parameter        # (n, n_z)
    goal: cp.Parameter      # (n, n_z)
    u: cp.Variable          # (n, n_u * horizon), u_0 first
    low: np.ndarray         # (n_u,) the action box
    high: np.ndarray


def mpc_problem(A, B, Q, R, S, horizon: int, low, high, n: int = 1) -> MPCProblem:
    """min  sum_{t=1..H-1} (z_t - z_g)' Q (z_t - z_g) + sum_{t=0..H-1} u_t' R u_t
            + (z_H - z_g)' S (z_H - z_g)
    s.t. z_0 = z0, z_{t+1} = A z_t + B u_t, low <= u_t <= high; for n trials at once, built
    once with Parameters (DPP) so that re-solving only sets values."""
    check_count("horizon", horizon)
    check_count("n", n)
    A, B = system(A, B)
    n_z, n_u = B.shape
    Q = cost_matrix(Q, "Q", n_z, definite=False)
    R = cost_matrix(R, "R", n_u, definite=True)
    S = cost_matrix(S, "S", n_z, definite=False)
    low, high = action_box(low, high, n_u)
    H = int(horizon)
    z0, goal = cp.Parameter((n, n_z)), cp.Parameter((n, n_z))
    z, u = cp.Variable((n, n_z * (H + 1))), cp.Variable((n, n_u * H))
    zs = [z[:, t * n_z:(t + 1) * n_z] for t in range(H + 1)]
    us = [u[:, t * n_u:(t + 1) * n_u] for t in range(H)]
    Lq, Lr, Ls = (np.linalg.cholesky(M + 1e-12 * np.eye(len(M))).T for M in (Q, R, S))
    cost = sum(cp.sum_squares((zs[t] - goal) @ Lq.T) + cp.sum_squares(us[t - 1] @ Lr.T)
               for t in range(1, H)) + cp.sum_squares(us[H - 1] @ Lr.T)
    cost += cp.sum_squares((zs[H] - goal) @ Ls.T)
    constraints = [zs[0] == z0]
    constraints += [zs[t + 1] == zs[t] @ A.T + us[t] @ B.T for t in range(H)]
    constraints += [u >= np.tile(low, H), u <= np.tile(high, H)]
    problem = cp.Problem(cp.Minimize(cost), constraints)
    assert problem.is_dpp()
    return MPCProblem(problem, z0, goal, u, low, high)


def mpc_actions(mpc: MPCProblem, z, z_goal, solver: str = "OSQP") -> np.ndarray:
    """The first action of each optimal plan: z, z_goal (n, n_z) -> (n, n_u)."""
    n, n_z = mpc.z0.shape
    z, z_goal = latent_pair(z, z_goal, n_z)
    if len(z) != n:
        raise ValueError(f"this MPC problem was built for n = {n} trials, got {len(z)} latents")
    mpc.z0.value, mpc.goal.value = z, z_goal
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # cvxpy's "solution may be inaccurate"
        mpc.problem.solve(solver=solver, warm_start=True)
    if mpc.problem.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"MPC solve failed with status {mpc.problem.status!r}")
    return np.clip(mpc.u.value[:, :len(mpc.low)], mpc.low, mpc.high)  # only solver round-off is clipped


class LQR:
    """Clipped latent LQR for a model: u = clip(-K (z - z_goal)) with K from latent_lqr.

    Q defaults to I (n_z, n_z), R to r I (n_u, n_u); the box to the model's world's.
    """

    def __init__(self, model, Q=None, R=None, r: float = 0.1, action_low=None, action_high=None):
        self.A, self.B = system(model.A, model.B)
        n_z, n_u = self.B.shape
        self.Q = cost_matrix(np.eye(n_z) if Q is None else Q, "Q", n_z, definite=False)
        self.R = cost_matrix(r * np.eye(n_u) if R is None else R, "R", n_u, definite=True)
        self.action_low, self.action_high = action_box(model.action_low if action_low is None else action_low,
                                                       model.action_high if action_high is None else action_high, n_u)
        self.K, self.S = dlqr(self.A, self.B, self.Q, self.R)

    def act(self, z, z_goal) -> np.ndarray:
        """z, z_goal: (n, n_z) -> actions (n, n_u) clipped to the action box."""
        return lqr_actions(self.K, z, z_goal, self.action_low, self.action_high)


class MPC(LQR):
    """Box-constrained latent MPC for a model over `horizon` steps, with the LQR cost-to-go S
    as terminal cost (mpc_problem); one compiled problem per batch size, re-solved warm."""

    def __init__(self, model, horizon: int = 10, Q=None, R=None, r: float = 0.1,
                 action_low=None, action_high=None, solver: str = "OSQP"):
        super().__init__(model, Q, R, r, action_low, action_high)
        check_count("horizon", horizon)
        if solver not in cp.installed_solvers():
            raise ValueError(f"solver must be one of the installed cvxpy solvers {cp.installed_solvers()}, got {solver!r}")
        self.horizon, self.solver = int(horizon), solver
        self._problems: dict[int, MPCProblem] = {}

    def problem(self, n: int) -> MPCProblem:
        """The compiled problem for n trials at once."""
        if n not in self._problems:
            self._problems[n] = mpc_problem(self.A, self.B, self.Q, self.R, self.S, self.horizon,
                                            self.action_low, self.action_high, n)
        return self._problems[n]

    def act(self, z, z_goal) -> np.ndarray:
        """z, z_goal: (n, n_z) -> the first action of each optimal plan, (n, n_u)."""
        z, z_goal = latent_pair(z, z_goal, self.A.shape[0])
        return mpc_actions(self.problem(len(z)), z, z_goal, self.solver)
