"""The tactile cartpole: its pymunk scene, the friction grasp, one step's phases, failures,
and the Table 3 trials."""
import numpy as np
import pymunk
import pytest

import tvad_mini as tv
from tvad_mini.envs import cartpole as cp
from tvad_mini.protocols.cartpole import CartpolePolicy, mean_angles


@pytest.fixture(scope="module")
def world():
    return tv.make_env("cartpole", sensor="bubbles")


def test_a_trial_starts_upright_and_held_at_the_goal(world):
    trial = world.trial(0)
    np.testing.assert_allclose(trial.pose, world.goal_state, atol=1e-9)
    assert trial.pole_angle == 0 and trial.cart_position == 0 and trial.failure() is None
    assert world.obs_shape == tv.make_env("rod").obs_shape
    np.testing.assert_array_equal(world.observe(trial.pose[None]), world.observe(world.goal_state[None]))


def test_the_relative_pose_is_the_gripper_in_the_pole_frame():
    pole, gripper = pymunk.Body(), pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    pole.position, pole.angle = (10.0, 100.0), 0.3
    gripper.position, gripper.angle = pole.local_to_world((2.0, 40.0)), 0.3 - 0.2 + 2 * np.pi
    np.testing.assert_allclose(cp.relative_pose(gripper, pole), [2.0, 40.0, -0.2], atol=1e-9)


def test_the_grasp_holds_the_pole_at_rest(world):
    trial = world.trial(0)
    trial.run(2.0)
    np.testing.assert_allclose(trial.pose, world.goal_state, atol=1e-3)
    assert abs(trial.pole_angle) < 1e-4


def test_a_cart_move_makes_the_grasp_slip_at_its_force_limits(world):
    trial = world.trial(0)
    speed = np.pi * 25.0 / (2 * cp.PERTURB_S) * np.sin(np.pi * trial.midpoints(cp.PERTURB_S) / cp.PERTURB_S)
    counts = trial.saturation(cp.PERTURB_S, driver_velocities=[(v, 0.0) for v in speed])
    assert counts[0] > 40 and counts[1] > 80          # of 100 substeps: the grasp really slips
    assert trial.cart_position == pytest.approx(25.0, abs=0.5)
    assert np.abs(trial.pose - world.goal_state).max() > 0.1


def test_regrasp_sets_the_pose_and_makes_new_friction_joints(world):
    trial = world.trial(1)
    trial.perturb()
    old = trial.grasp
    trial.regrasp([1.0, 35.0, 0.1])
    np.testing.assert_allclose(trial.pose, [1.0, 35.0, 0.1], atol=1e-9)
    assert all(joint not in trial.space.constraints for joint in old)
    assert all(joint in trial.space.constraints and joint.max_bias == 0 for joint in trial.grasp)
    assert [joint.max_force for joint in trial.grasp] == [cp.GRASP_FORCE, cp.GRASP_TORQUE]


def test_a_correct_low_level_lets_the_high_level_stand_the_pole_up(world):
    trial = world.trial(2)
    trial.perturb()
    tilted = abs(trial.pole_angle)
    trial.regrasp(world.goal_state)
    trial.turn()
    assert tilted > 0.01 and abs(trial.pole_angle) < 0.02 * tilted


def test_failures_are_named(world):
    slip = world.trial(0)
    slip.regrasp([0.0, 50.0, 0.0])
    slip.gripper.position += (0.0, 1.0)               # a pose past the state box's y = 50 mm
    assert slip.failure() == cp.SLIP
    drop = world.trial(0)
    drop.pole.angle = 1.0                             # tilted past pi/4, still held at the goal pose
    drop.regrasp(world.goal_state)
    assert drop.failure() == cp.DROP
    ground = world.trial(0)
    ground.space.remove(*ground.grasp)
    ground.pole.angular_velocity = 0.1
    assert not ground.on_ground
    ground.run(1.5)                                   # let go: the pole falls about its hinge onto the ground
    assert ground.on_ground and abs(ground.pole_angle) > np.pi / 2


def test_trials_are_deterministic_and_seeded(world):
    a, b = (tv.cartpole_trials(world, "none", n_trials=4, max_steps=30, seed=3) for _ in range(2))
    np.testing.assert_array_equal(a.steps, b.steps)
    np.testing.assert_array_equal(a.trajectory["poses"], b.trajectory["poses"])
    c = tv.cartpole_trials(world, "none", n_trials=4, max_steps=30, seed=4)
    assert not np.array_equal(np.nan_to_num(a.trajectory["carts"]), np.nan_to_num(c.trajectory["carts"]))


def test_the_references_bracket_the_task(world):
    oracle = tv.cartpole_trials(world, "oracle", n_trials=3, max_steps=40, seed=0)
    assert list(oracle.steps) == [40] * 3 and oracle.reasons == [None] * 3
    assert np.nanmax(oracle.trajectory["angles"]) < 1e-3 and np.all(oracle.errors < 0.1)   # mm: the turn moves it a little
    none = tv.cartpole_trials(world, "none", n_trials=10, max_steps=200, seed=0)
    assert none.steps.mean() < 40 and all(reason is not None for reason in none.reasons)
    noisy = tv.cartpole_trials(world, "oracle", n_trials=3, max_steps=40, seed=0, pose_noise=[2.0, 5.0, 0.1])
    assert noisy.steps.mean() < 40


def test_result_statistics(world):
    result = tv.cartpole_trials(world, "none", n_trials=5, max_steps=60, seed=1)
    survived = np.isfinite(result.trajectory["angles"]).sum(1)
    np.testing.assert_array_equal(survived, result.steps)
    assert result.alive(0) == 1.0 and result.alive(61) == 0.0
    assert result.alive(10) == np.mean(result.steps >= 10)
    np.testing.assert_allclose(mean_angles(result)[result.steps > 0],
                               [np.mean(row[:n]) for row, n in zip(result.trajectory["angles"], result.steps) if n > 0])


def test_a_model_controls_the_cartpole(world):
    model = tv.make_model("vad", world, hidden=16)       # barely trained: only the plumbing is tested
    tv.train(model, tv.collect(world, 8, 3, seed=0), steps=2, progress=False)
    result = tv.cartpole_trials(world, model, n_trials=2, max_steps=3, seed=0, n_candidates=4)
    assert result.steps.shape == (2,) and np.all(result.steps <= 3)
    # Table 3's protocol weighs the model's latent LQR by the weights it is given, not the default
    Q, R = np.diag(np.arange(1.0, model.B.shape[0] + 1)), 0.5 * np.eye(3)
    policy = CartpolePolicy(world, model, 2, seed=0, weights=(Q, R))
    np.testing.assert_allclose(policy.agent.controller.Q, Q)
    np.testing.assert_allclose(policy.agent.controller.R, R)
    with pytest.raises(ValueError, match="weights"):
        CartpolePolicy(world, "oracle", 2, seed=0, weights=(Q, R))
    with pytest.raises(ValueError, match="R"):
        tv.cartpole_trials(world, model, n_trials=2, max_steps=3, seed=0, r=-1.0)


@pytest.mark.parametrize("call, name", [
    (lambda w: tv.cartpole_trials(w, "perfect"), "controller"),
    (lambda w: tv.cartpole_trials(w, "none", n_trials=0), "n_trials"),
    (lambda w: tv.cartpole_trials(w, "none", max_steps=2.5), "max_steps"),
    (lambda w: tv.cartpole_trials(tv.make_env("rod"), "none"), "env"),
    (lambda w: tv.cartpole_trials(w, "none", pose_noise=[1, 1, 1]), "pose_noise"),
    (lambda w: tv.cartpole_trials(w, "oracle", pose_noise=[1, -1, 1]), "pose_noise"),
    (lambda w: tv.cartpole_trials(w, "oracle", pose_noise=[1, 1]), "pose_noise"),
    (lambda w: w.trial(-1), "seed"),
    (lambda w: w.trial(0).regrasp([0.0, 1.0]), "state"),
    (lambda w: tv.make_env("cartpole", sensor="digit"), "sensor"),
])
def test_bad_input_is_refused_by_name(world, call, name):
    with pytest.raises(ValueError, match=name):
        call(world)
