import numpy as np
import pytest
import torch

import tvad_mini as tv


def test_conventions(env):
    assert (env.state_dim, env.action_dim, env.obs_shape) == (2, 2, (8, 12))
    np.testing.assert_array_equal(env.action_low, [-3, -3])
    np.testing.assert_array_equal(env.action_high, [3, 3])
    states = env.all_states()
    assert states.shape == (162, 2)
    assert states[:, 0].max() == 17 and states[:, 1].max() == 8 and states.min() == 0


def test_observation_is_the_window_of_the_block(env):
    obs = env.observe([[6, 3]])
    assert obs.shape == (1, 8, 12) and obs.dtype == np.float32
    expected = np.zeros((8, 12), np.float32)
    expected[:, 2:5] = 1            # block columns 6-8 are window columns 2-4; rows 3-14 cover rows 6-13
    np.testing.assert_array_equal(obs[0], expected)
    # the block at (4, 0) covers grid rows 0-11, so window rows 0-5 (grid rows 6-11), columns 0-2
    high = env.observe([[4, 0]])[0]
    assert high[:6, :3].all() and high[6:].sum() == 0 and high[:, 3:].sum() == 0
    assert env.observe([[0, 0]]).sum() == 0      # outside the window: nothing sensed


def test_step_rounds_clips_and_stops_at_edges(env):
    states = np.array([[0, 0], [17, 8], [5, 5], [5, 5]])
    actions = np.array([[-2, -1], [3, 3], [1.4, -0.6], [10, -10]])
    np.testing.assert_array_equal(env.step(states, actions), [[0, 0], [17, 8], [6, 4], [8, 2]])


def test_accepts_torch_tensors(env):
    states = torch.tensor([[3, 4], [10, 2]])
    np.testing.assert_array_equal(env.observe(states), env.observe(states.numpy()))
    np.testing.assert_array_equal(env.step(states, torch.ones(2, 2)), [[4, 5], [11, 3]])


def test_pose_error_is_manhattan(env):
    np.testing.assert_array_equal(env.pose_error([[0, 0], [3, 4]], [[2, 1], [3, 4]]), [3, 0])


def test_sample_states_is_seeded_and_in_bounds(env):
    a = env.sample_states(500, np.random.default_rng(1))
    b = env.sample_states(500, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a.min() == 0 and a[:, 0].max() == 17 and a[:, 1].max() == 8


@pytest.mark.parametrize("call, match", [
    (lambda e: e.observe([3, 4]), r"states must have shape \(n, 2\)"),
    (lambda e: e.observe([[18, 0]]), "states must lie in the grid"),
    (lambda e: e.observe([[-1, 0]]), "states must lie in the grid"),
    (lambda e: e.observe([[1.5, 0]]), "integer"),
    (lambda e: e.step([[1, 1]], [[np.nan, 0]]), "actions must be finite"),
    (lambda e: e.step([[1, 1]], [[np.inf, 0]]), "actions must be finite"),
    (lambda e: e.step([[1, 1]], [[0, 0, 0]]), r"actions must have shape \(n, 2\)"),
    (lambda e: e.step([[1, 1]], [[0, 0], [1, 1]]), "one row per state"),
    (lambda e: e.pose_error([[1, 1]], [[1, 20]]), "goals must lie in the grid"),
    (lambda e: e.observe([["a", "b"]]), "numeric"),
    (lambda e: e.sample_states(3, "seed"), "rng must be"),
])
def test_bad_input_names_the_argument(env, call, match):
    with pytest.raises(ValueError, match=match):
        call(env)


def test_unknown_world():
    with pytest.raises(ValueError, match="unknown world 'nope'"):
        tv.make_env("nope")


def test_full_window_sees_every_state_apart():
    full = tv.make_env("moving_block", window="full")
    assert full.obs_shape == (20, 20) and full.settings == {"window": "full"}
    obs = full.observe(full.all_states())
    assert obs.shape == (162, 20, 20) and len(tv.aliasing.aliasing_classes(obs)) == 162
    np.testing.assert_array_equal(obs, full.render(full.all_states()))
    with pytest.raises(ValueError, match="window"):
        tv.make_env("moving_block", window="wide")


def test_in_bounds_actions_never_hit_a_wall(env):
    states = np.repeat(env.all_states(), 20, axis=0)
    actions = env.sample_actions_in_bounds(states, np.random.default_rng(0))
    assert np.all(actions == np.round(actions)) and np.all(np.abs(actions) <= 3)
    np.testing.assert_array_equal(env.step(states, actions), states + actions)        # nothing clipped
    corner = env.sample_actions_in_bounds(np.zeros((2000, 2)), np.random.default_rng(1))
    assert set(np.unique(corner[:, 0])) == {0, 1, 2, 3}                                # every allowed move, uniformly


def test_goal_state_is_one_of_the_protocols_goals(env):
    """Like the rod's and the cartpole's: one goal of the kind the protocol draws (unaliased)."""
    assert env.goal_state.shape == (2,) and any((env.unaliased_states() == env.goal_state).all(axis=1))
