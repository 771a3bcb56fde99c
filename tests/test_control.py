import control
import numpy as np
import pytest
import torch

import tvad_mini as tv
from tvad_mini.control import LQR, MPC, is_stabilisable, latent_lqr, lqr_actions, mpc_actions, mpc_problem


def model(A, B, box=None):
    """A real moving-block model whose (A, B) are set by hand; its box is the world's [-3, 3]^2
    unless `box` is given (then LQR/MPC get it as arguments, see box_of)."""
    m = tv.make_model("ae", tv.make_env("moving_block"), hidden=8, latent_dim=np.shape(A)[0])
    with torch.no_grad():
        m.dynamics.A.copy_(torch.as_tensor(np.asarray(A, dtype=np.float32)))
        m.dynamics.B = torch.nn.Parameter(torch.as_tensor(np.asarray(B, dtype=np.float32)))
    m.box = box
    return m


def box_of(m) -> dict:
    return {} if m.box is None else {"action_low": -m.box, "action_high": m.box}


RNG = np.random.default_rng(0)
A_RANDOM = np.eye(2) + 0.1 * RNG.standard_normal((2, 2))
B_RANDOM = np.eye(2) + 0.3 * RNG.standard_normal((2, 2))


def test_lqr_gain_is_the_dare_solution():
    Q, R = np.diag([1.0, 2.0]), 0.5 * np.eye(2)
    K, S = latent_lqr(A_RANDOM, B_RANDOM, Q, R)
    np.testing.assert_allclose(K, control.dlqr(A_RANDOM, B_RANDOM, Q, R)[0])
    lqr = LQR(model(A_RANDOM, B_RANDOM), Q=Q, R=R)                          # the wrapper takes (A, B) from a model
    np.testing.assert_allclose(lqr.K, latent_lqr(lqr.A, lqr.B, Q, R)[0])
    # S solves the DARE
    A, B = A_RANDOM, B_RANDOM
    residual = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A) + Q
    np.testing.assert_allclose(residual, 0, atol=1e-9)


def test_lqr_act_is_clipped_feedback():
    lqr = LQR(model(A_RANDOM, B_RANDOM))                                     # the world's box, [-3, 3]^2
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
    with pytest.raises(ValueError, match=match):
        latent_lqr(A_RANDOM, B_RANDOM, kwargs.get("Q", np.eye(2)), kwargs.get("R", np.eye(2)))


def test_bad_action_box():
    with pytest.raises(ValueError, match="action_low must be <= action_high"):
        LQR(model(A_RANDOM, B_RANDOM), action_low=1.0, action_high=-1.0)
    with pytest.raises(ValueError, match="action_high must be finite"):
        MPC(model(A_RANDOM, B_RANDOM), action_high=[np.nan, 1.0])
    with pytest.raises(ValueError, match="solver"):
        MPC(model(A_RANDOM, B_RANDOM), solver="NOPE")


def test_not_stabilisable():
    A = np.diag([1.5, 0.5])
    B = np.array([[0.0], [1.0]])                                   # the unstable mode is not actuated
    assert not is_stabilisable(A, B)
    assert is_stabilisable(A, np.array([[1.0], [0.0]]))
    with pytest.raises(ValueError, match="not stabilisable"):
        latent_lqr(A, B, np.eye(2), np.eye(1))


def test_bad_latents():
    lqr = LQR(model(A_RANDOM, B_RANDOM))
    with pytest.raises(ValueError, match=r"z must have shape \(n, 2\)"):
        lqr.act(np.zeros(2), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="z_goal must be"):
        lqr.act(np.zeros((1, 2)), np.full((1, 2), np.nan))
    with pytest.raises(ValueError, match="same number"):
        lqr.act(np.zeros((3, 2)), np.zeros((2, 2)))


@pytest.mark.parametrize("A, goal", [(A_RANDOM, np.zeros((5, 2))), (np.eye(2), RNG.standard_normal((5, 2)))])
def test_mpc_equals_lqr_when_the_box_is_inactive(A, goal):
    """With the DARE's cost-to-go as terminal cost, unconstrained MPC is LQR (when A z_g = z_g)."""
    m = model(A, B_RANDOM, box=100.0)
    z = RNG.standard_normal((5, 2))
    np.testing.assert_allclose(MPC(m, horizon=5, **box_of(m)).act(z, goal), LQR(m, **box_of(m)).act(z, goal), atol=1e-3)
    K, S = latent_lqr(A, B_RANDOM, np.eye(2), 0.1 * np.eye(2))                  # the array core, the same numbers
    problem = mpc_problem(A, B_RANDOM, np.eye(2), 0.1 * np.eye(2), S, 5, -100.0, 100.0, n=5)
    np.testing.assert_allclose(mpc_actions(problem, z, goal), lqr_actions(K, z, goal, -100.0, 100.0), atol=1e-3)


def test_mpc_respects_the_box_and_reuses_its_problem():
    m = model(A_RANDOM, B_RANDOM, box=1.0)
    mpc = MPC(m, horizon=8, **box_of(m))
    z = 20 * RNG.standard_normal((4, 2))
    u = mpc.act(z, np.zeros((4, 2)))
    assert np.all(np.abs(u) <= 1.0 + 1e-9)
    problem = mpc.problem(4).problem
    mpc.act(z + 1, np.zeros((4, 2)))
    assert mpc.problem(4).problem is problem and problem.is_dpp()
    with pytest.raises(ValueError, match="horizon"):
        MPC(model(A_RANDOM, B_RANDOM), horizon=0)


def test_spread_weights_make_the_lqr_independent_of_the_latents_scale():
    from tvad_mini.control import spread_weights
    rng = np.random.default_rng(0)
    A, B = np.eye(3) + 0.05 * rng.standard_normal((3, 3)), rng.standard_normal((3, 2))
    latents, low, high = rng.standard_normal((200, 3)) * [1.0, 5.0, 0.1], np.array([-6.0, -0.3]), np.array([6.0, 0.3])
    z, goal = rng.standard_normal((4, 3)), np.zeros((1, 3))
    K, _ = latent_lqr(A, B, *spread_weights(latents, low, high, r=0.5))
    M = rng.standard_normal((3, 3)) + 3 * np.eye(3)                 # any invertible change of chart
    K2, _ = latent_lqr(M @ A @ np.linalg.inv(M), M @ B, *spread_weights(latents @ M.T, low, high, r=0.5))
    assert np.allclose(K2 @ M, K, atol=1e-8)                        # the same actions -K (z - goal)
    unit = np.array([1.0, 1000.0])                                  # the second action in mrad
    K3, _ = latent_lqr(A, B / unit, *spread_weights(latents, low * unit, high * unit, r=0.5))
    assert np.allclose(K3 / unit[:, None], K, atol=1e-8)
    with pytest.raises(ValueError, match="latents must hold more than n_z"):
        spread_weights(latents[:3], low, high)
    with pytest.raises(ValueError, match="covariance is singular"):
        spread_weights(np.column_stack([latents[:, :2], np.zeros(200)]), low, high)
    with pytest.raises(ValueError, match="positive width"):
        spread_weights(latents, [-1.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="r must be"):
        spread_weights(latents, low, high, r=0.0)


@pytest.mark.parametrize("kind", ["ae", "vad"])
def test_the_protocols_weigh_by_the_spread_of_the_models_own_training_latents(kind, monkeypatch):
    from tvad_mini.analysis.latents import training_latents
    from tvad_mini.control import PROTOCOL_R, spread_weights
    from tvad_mini.protocols import moving_block
    from tvad_mini.recipes import pretrained, recipe_part, recipe_weights
    model = pretrained("moving_block", kind)
    Q, R = recipe_weights("moving_block", model)
    want = spread_weights(training_latents(model, recipe_part("moving_block", "train")), model.action_low,
                          model.action_high, PROTOCOL_R)
    np.testing.assert_allclose(Q, want[0])
    np.testing.assert_allclose(R, want[1])
    assert not np.allclose(Q, np.eye(len(Q)) * Q[0, 0])      # the spread, not a multiple of I
    built = []
    monkeypatch.setattr(moving_block, "control_trials", lambda env, model, ctrl, *args: built.append(ctrl))
    for name in ("lqr", "mpc"):
        moving_block.lqr_trials(None, model, name, weights=(Q, R))
    assert all(np.allclose(c.Q, Q) and np.allclose(c.R, R) for c in built) and len(built) == 2
    with pytest.raises(ValueError, match="not recipe 'rod_bubbles'"):
        recipe_weights("rod_bubbles", model)
    with pytest.raises(ValueError, match="weights must be None or a pair"):
        moving_block.lqr_trials(None, model, weights=Q)
