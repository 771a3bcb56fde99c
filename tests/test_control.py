from types import SimpleNamespace

import control
import numpy as np
import pytest
import torch

from tvad_mini.control import LQR, MPC, is_stabilisable


def model(A, B, box=3.0):
    A, B = np.asarray(A, float), np.asarray(B, float)
    return SimpleNamespace(A=torch.tensor(A), B=torch.tensor(B), action_low=-box * np.ones(B.shape[1]),
                           action_high=box * np.ones(B.shape[1]))


RNG = np.random.default_rng(0)
A_RANDOM = np.eye(2) + 0.1 * RNG.standard_normal((2, 2))
B_RANDOM = np.eye(2) + 0.3 * RNG.standard_normal((2, 2))


def test_lqr_gain_is_the_dare_solution():
    Q, R = np.diag([1.0, 2.0]), 0.5 * np.eye(2)
    lqr = LQR(model(A_RANDOM, B_RANDOM), Q=Q, R=R)
    K, S, _ = control.dlqr(A_RANDOM, B_RANDOM, Q, R)
    np.testing.assert_allclose(lqr.K, K)
    # S solves the DARE
    A, B = A_RANDOM, B_RANDOM
    residual = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A) + Q
    np.testing.assert_allclose(residual, 0, atol=1e-9)


def test_lqr_act_is_clipped_feedback():
    lqr = LQR(model(A_RANDOM, B_RANDOM))
    z, goal = np.array([[0.1, -0.2], [50.0, -50.0]]), np.array([[0.0, 0.0], [0.0, 0.0]])
    u = lqr.act(z, goal)
    np.testing.assert_allclose(u[0], -lqr.K @ z[0])
    assert np.all(np.abs(u[1]) <= 3) and np.any(np.abs(u[1]) == 3)
    closed = A_RANDOM - B_RANDOM @ lqr.K                     # stable closed loop
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1


def test_lqr_drives_the_latent_to_the_goal():
    """With A = I every goal is an equilibrium, so the clipped LQR reaches it exactly."""
    lqr = LQR(model(np.eye(2), B_RANDOM))
    z, goal = np.array([[8.0, -5.0]]), np.array([[1.0, 2.0]])
    for _ in range(60):
        z = z + lqr.act(z, goal) @ B_RANDOM.T
    np.testing.assert_allclose(z, goal, atol=1e-6)


@pytest.mark.parametrize("kwargs, match", [
    (dict(Q=np.array([[1.0, 0.5], [0.0, 1.0]])), "Q must be symmetric"),
    (dict(Q=-np.eye(2)), "Q must be positive semidefinite"),
    (dict(R=np.zeros((2, 2))), "R must be positive definite"),
    (dict(R=np.eye(3)), r"R must have shape \(2, 2\)"),
])
def test_bad_costs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LQR(model(A_RANDOM, B_RANDOM), **kwargs)


def test_not_stabilisable():
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])                                   # the unstable mode is not actuated
    assert not is_stabilisable(A, B)
    assert is_stabilisable(A, np.array([[1.0], [0.0]]))
    with pytest.raises(ValueError, match="not stabilisable"):
        LQR(model(A, B))


def test_bad_latents():
    lqr = LQR(model(A_RANDOM, B_RANDOM))
    with pytest.raises(ValueError, match=r"z must be a finite array of shape \(n, 2\)"):
        lqr.act(np.zeros(2), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="z_goal must be"):
        lqr.act(np.zeros((1, 2)), np.full((1, 2), np.nan))


@pytest.mark.parametrize("A, goal", [(A_RANDOM, np.zeros((5, 2))), (np.eye(2), RNG.standard_normal((5, 2)))])
def test_mpc_equals_lqr_when_the_box_is_inactive(A, goal):
    """With the DARE's cost-to-go as terminal cost, unconstrained MPC is LQR (when A z_g = z_g)."""
    m = model(A, B_RANDOM, box=100.0)
    z = RNG.standard_normal((5, 2))
    np.testing.assert_allclose(MPC(m, horizon=5).act(z, goal), LQR(m).act(z, goal), atol=1e-3)


def test_mpc_respects_the_box_and_reuses_its_problem():
    mpc = MPC(model(A_RANDOM, B_RANDOM, box=1.0), horizon=8)
    z = 20 * RNG.standard_normal((4, 2))
    u = mpc.act(z, np.zeros((4, 2)))
    assert np.all(np.abs(u) <= 1.0 + 1e-9)
    problem = mpc._problems[4][0]
    mpc.act(z + 1, np.zeros((4, 2)))
    assert mpc._problems[4][0] is problem and problem.is_dpp()
    with pytest.raises(ValueError, match="horizon"):
        MPC(model(A_RANDOM, B_RANDOM), horizon=0)
