"""Ideal controllers: the bounds on what aliasing lets any controller do."""
import numpy as np
import pytest

import tvad_mini as tv
from tvad_mini.ideal import IdealController, alike, ideal_closed_loop
from tvad_mini.protocols import cartpole as cartpole_protocol, moving_block
from tvad_mini.trials import Trials, starts_and_goals


@pytest.fixture(scope="module")
def block():
    return tv.make_env("moving_block")


def bound(env, knows, representative="nearest", n=40, steps=20, seed=0):
    return ideal_closed_loop(env, knows, *starts_and_goals(env, n, seed), steps, seed, representative)


def test_moving_block_bounds(block):
    """The oracle and the perfect filter land on every goal; the perfect encoder misses some:
    what the observation lacks."""
    state, encoder, filtered = (moving_block.ideal_trials(block, knows) for knows in ("state", "observation", "history"))
    assert isinstance(encoder, Trials) and encoder.horizon == 10
    assert moving_block.reached(state) == moving_block.reached(filtered) == 1.0
    assert 0.7 <= moving_block.reached(encoder) <= 0.95
    assert encoder.trajectory["sizes"].max() > 1 and state.trajectory["sizes"].max() == 1


@pytest.mark.parametrize("sensor", ["bubbles", "gelslim"])
def test_plain_rod_costs_no_encoder_anything_and_the_collar_does(sensor):
    plain = tv.make_env("rod", sensor=sensor)
    assert bound(plain, "observation").within(2.0) == 1.0
    collar = tv.make_env("rod", sensor=sensor, handle="collar")
    encoder, filtered, mean = bound(collar, "observation"), bound(collar, "history"), bound(collar, "history", "mean")
    assert filtered.within(2.0) == 1.0
    assert encoder.within(2.0) <= 0.9
    assert mean.within(2.0) <= 0.9          # a two-sided belief's mean sits on the goal: no move along the rod


def test_beliefs_hold_the_true_state(block):
    """The class of the observation and the filter's set both contain the true state, and the
    filter's set only shrinks (it never holds more states than the class of the start)."""
    collar = tv.make_env("rod", sensor="gelslim", handle="collar")
    for env in (block, collar):
        for knows in ("observation", "history"):
            trials = bound(env, knows, n=12, steps=6)
            sets, states = trials.trajectory["sets"], trials.trajectory["states"][:, :-1]
            gap = np.nanmin(np.abs(sets - states[:, :, None]).sum(-1), axis=2)
            assert np.all(gap < 1e-9), (env.name, knows)
            if knows == "history":
                assert np.all(np.diff(trials.trajectory["sizes"], axis=1) <= 0)


def test_the_representatives(block):
    """Nearest: the member nearest the goal; mean: the members' mean, ties broken by the seed."""
    agent = IdealController(block, "observation", "nearest", seed=0)
    start, goal = np.array([[0.0, 0.0]]), np.array([[10.0, 4.0]])
    agent.reset(start, goal)
    members = agent.candidates[0][agent.members[0]]
    assert len(members) > 1 and np.all(alike(block, start, members[None]))
    errors = block.pose_error(members, np.repeat(goal, len(members), 0))
    assert block.pose_error(agent.believed(), goal)[0] == errors.min()
    agent = IdealController(block, "observation", "mean")
    agent.reset(start, goal)
    np.testing.assert_allclose(agent.believed()[0], members.mean(0))
    np.testing.assert_allclose(agent.act(), goal - members.mean(0, keepdims=True))


def test_the_cartpole_bounds():
    env = tv.make_env("cartpole", handle="collar")
    for knows in ("state", "observation"):
        trials = cartpole_protocol.ideal_trials(env, knows, n_trials=2, max_steps=5)
        assert cartpole_protocol.reached(trials) == 1.0
    with pytest.raises(ValueError, match="history"):
        cartpole_protocol.cartpole_trials(env, IdealController(env, "history"), 2, 5)


def test_deterministic(block):
    first, second = bound(block, "observation", n=30, seed=3), bound(block, "observation", n=30, seed=3)
    np.testing.assert_array_equal(first.final_states, second.final_states)


@pytest.mark.parametrize("call, name", [
    (lambda env: IdealController(env, "belief"), "knows"),
    (lambda env: IdealController(env, "state", "median"), "representative"),
    (lambda env: IdealController(env, "state", seed=-1), "seed"),
    (lambda env: ideal_closed_loop(env, "state", [[0, 0]], [[0, 0], [1, 1]]), "same shape"),
    (lambda env: ideal_closed_loop(env, "state", np.zeros((0, 2)), np.zeros((0, 2))), "at least one"),
    (lambda env: ideal_closed_loop(env, "state", [[0, 0]], [[1, 1]], steps=2.5), "steps"),
    (lambda env: ideal_closed_loop(env, "state", [[0, 30]], [[1, 1]]), "states"),
    (lambda env: IdealController(env).act(), "reset"),
])
def test_bad_input_is_refused_by_name(block, call, name):
    with pytest.raises((ValueError, RuntimeError), match=name):
        call(block)
