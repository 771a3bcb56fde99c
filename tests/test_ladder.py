"""The ladder's pose rungs: a least-squares linear pose model and LQR on the true pose."""
import numpy as np
import pytest

import tvad_mini as tv
from tvad_mini import ladder
from tvad_mini.protocols import rod


@pytest.fixture(scope="module")
def collar():
    return tv.make_env("rod", sensor="bubbles", handle="collar")


@pytest.fixture(scope="module")
def train(collar):
    return tv.collect(collar, 60, 10, seed=1)


def test_the_pose_model_of_the_rod_is_the_identity_in_the_worlds_units_and_scaled_when_standardised(train):
    A, B = ladder.pose_model(train, ladder.pose_scale(train, False))
    assert np.allclose(A, np.eye(3), atol=0.02) and np.allclose(B, np.eye(3), atol=0.05)
    scale = ladder.pose_scale(train, True)
    A, B = ladder.pose_model(train, scale)
    assert np.allclose(A, np.eye(3), atol=0.02) and np.allclose(B, np.diag(1 / scale), atol=0.05 / scale.min())


def test_standardising_the_pose_under_the_latent_weights_loses_trials_that_the_worlds_units_win(collar, train):
    """The issue's ladder: with the true pose, LQR in mm and rad reaches every goal; in the
    standardised pose the same Q = I, R = 0.1 I leaves y, of wide spread, short of it."""
    world_units = ladder.pose_lqr_trials(collar, train, 40, 20, seed=3)
    standardised = ladder.pose_lqr_trials(collar, train, 40, 20, seed=3, standardised=True)
    assert rod.reached(world_units) == 1.0 and world_units.errors.max() < 0.5
    assert rod.reached(standardised) < 0.8
    weaker = np.abs(standardised.final_states - collar.goal_state)[:, 1].mean()
    assert weaker > 5 * np.abs(world_units.final_states - collar.goal_state)[:, 1].mean() + 1.0   # the error is in y
    assert rod.reached(ladder.pose_lqr_trials(collar, train, 40, 20, seed=3, standardised=True, r=0.01)) == 1.0


def test_bad_arguments_are_refused_before_any_step(collar, train):
    starts, goals = tv.starts_and_goals(collar, 3, 0)
    with pytest.raises(ValueError, match="r must be > 0"):
        ladder.pose_lqr_closed_loop(collar, train, starts, goals, 5, r=0.0)
    with pytest.raises(ValueError, match="steps"):
        ladder.pose_lqr_closed_loop(collar, train, starts, goals, 0)
    with pytest.raises(ValueError, match="same shape"):
        ladder.pose_lqr_closed_loop(collar, train, starts, goals[:2], 5)
