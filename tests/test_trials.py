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
