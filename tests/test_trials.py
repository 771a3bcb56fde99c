"""The closed loop on the moving block, with small models trained for a few steps."""
import numpy as np
import pytest

import tvad_mini as tv
from tvad_mini import aliasing
from tvad_mini.trials import starts_and_goals as control_trials


@pytest.fixture(scope="module")
def models(env):
    data = tv.collect(env, 40, 10, seed=0)
    out = {}
    for kind in ("ae", "vad"):
        out[kind] = tv.make_model(kind, env, hidden=32)
        tv.train(out[kind], data, seed=0, progress=False, steps=30)
    return out


def test_protocol_goals_are_unaliased(env):
    starts, goals = control_trials(env, 50, seed=0)
    assert starts.shape == goals.shape == (50, 2)
    obs = env.observe(env.all_states())
    aliased_states = env.all_states()[aliasing.aliased_mask(obs)]
    assert not any((aliased_states == g).all(axis=1).any() for g in goals)
    np.testing.assert_array_equal(control_trials(env, 50, seed=0)[1], goals)


@pytest.mark.parametrize("kind", ["ae", "vad"])
def test_closed_loop_shapes_and_determinism(env, models, kind):
    model = models[kind]
    starts, goals = control_trials(env, 6, seed=1)
    ctrl = tv.LQR(model)
    a = tv.closed_loop(env, model, ctrl, starts, goals, steps=4, seed=0,
                      tracker=tv.TrackerConfig(n_candidates=8))
    b = tv.closed_loop(env, model, ctrl, starts, goals, steps=4, seed=0, tracker=tv.TrackerConfig(n_candidates=8))
    traj = a.trajectory
    assert traj["states"].shape == (6, 5, 2) and traj["obs"].shape == (6, 5, 8, 12)
    assert traj["actions"].shape == (6, 4, 2) and traj["latents"].shape == (6, 5, 2)
    assert traj["candidates"].shape[:2] == (6, 5) and traj["goal_latents"].shape == (6, 2)
    np.testing.assert_array_equal(a.final_states, traj["states"][:, -1])
    np.testing.assert_array_equal(a.errors, env.pose_error(a.final_states, goals))
    np.testing.assert_array_equal(a.final_states, b.final_states)
    # the world applied whole-cell actions inside the box, and the states follow them
    assert np.all(np.abs(traj["actions"]) <= 3) and np.all(traj["actions"] == np.round(traj["actions"]))
    np.testing.assert_array_equal(traj["states"][:, 1], env.step(starts, traj["actions"][:, 0]))
    assert 0 <= a.within(0) <= 1 and a.within(np.inf) == 1 and np.all(a.steps == 4) and a.reasons == [None] * 6


def test_closed_loop_with_mpc(env, models):
    starts, goals = control_trials(env, 3, seed=2)
    result = tv.closed_loop(env, models["ae"], tv.MPC(models["ae"], horizon=5), starts, goals, steps=2)
    assert result.trajectory["actions"].shape == (3, 2, 2)


def test_closed_loop_arguments(env, models):
    starts, goals = control_trials(env, 3, seed=2)
    with pytest.raises(ValueError, match="same shape"):
        tv.closed_loop(env, models["ae"], tv.LQR(models["ae"]), starts, goals[:2], steps=2)
    for steps in (0, 2.5):
        with pytest.raises(ValueError, match="steps"):
            tv.closed_loop(env, models["ae"], tv.LQR(models["ae"]), starts, goals, steps=steps)


def test_executed_actions_are_cut_short_by_the_state_box(env):
    """Every world reports the move carried out: the applied action, less where the state box
    stopped it."""
    rod = tv.make_env("rod", handle="collar")
    states = np.array([[0.0, 58.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(rod.executed_actions(states, np.array([[1.0, 9.0, 0.0], [1.0, -4.0, 0.1]])),
                               [[1.0, 2.0, 0.0], [1.0, -4.0, 0.1]])
    np.testing.assert_array_equal(env.executed_actions(np.array([[0, 5]]), np.array([[-2.6, 1.2]])), [[0, 1]])
    cartpole = tv.make_env("cartpole")
    u = cartpole.sample_actions(3, 0)
    np.testing.assert_allclose(cartpole.executed_actions(np.zeros((3, 3)), u), cartpole.applied_actions(u))


class IntoTheCorner:
    """A controller that always pushes the block towards cell (0, 0)."""

    def act(self, z, z_goal):
        return np.full((len(z), 2), -3.0)


def test_closed_loop_tells_a_walls_tracker_the_moves_carried_out(env, models):
    """From the grid's corner every move into it is stopped: a walls tracker's candidates then
    sit at the codebook's range end in both action units, a plain tracker's do not."""
    model = models["vad"]
    starts = np.zeros((2, 2), dtype=np.int64)
    goals = np.repeat(env.goal_states(1, 0), 2, axis=0)
    to_units = np.linalg.pinv(model.B.detach().numpy())
    low = (model.codebook.mean.detach().numpy() @ to_units.T).min(0)
    for walls in (False, True):
        trials = tv.closed_loop(env, model, IntoTheCorner(), starts, goals, steps=2, seed=0,
                                tracker=tv.TrackerConfig(n_candidates=8, walls=walls, update_steps=0))
        np.testing.assert_array_equal(trials.trajectory["states"][:, -1], starts)
        units = trials.trajectory["candidates"][:, -1] @ to_units.T          # (2, 8, 2)
        assert np.allclose(units, low, atol=1e-4) == walls


def test_goal_steps_search_the_goal_latent_that_long_without_an_early_stop(env, models, monkeypatch):
    """With goal_steps the goal's tracker runs exactly that many search steps (tol 0); the
    trials' tracker keeps the start search's settings."""
    searched = []
    real = tv.tracking.LatentTracker.reset

    def reset(self, obs):
        searched.append((self.config.start_steps, self.config.start_tol))
        return real(self, obs)
    monkeypatch.setattr(tv.tracking.LatentTracker, "reset", reset)
    starts, goals = control_trials(env, 3, 0)
    tracker = tv.TrackerConfig(n_candidates=4, start_steps=3, start_tol=0.01, goal_steps=7)
    trials = tv.closed_loop(env, models["vad"], tv.LQR(models["vad"]), starts, goals, steps=1, seed=0, tracker=tracker)
    assert searched == [(7, 0.0), (3, 0.01)] and trials.trajectory["goal_latents"].shape[0] == 3
    assert tv.TrackerConfig().for_goal() == tv.TrackerConfig()
    with pytest.raises(ValueError, match="goal_steps"):
        tv.TrackerConfig(goal_steps=-1)
