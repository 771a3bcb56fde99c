import numpy as np
import pytest

import tvad_mini as tv
from tvad_mini import aliasing


def test_moving_block_counts(env):
    obs = env.observe(env.all_states())
    classes = aliasing.aliasing_classes(obs)
    assert len(classes) == 71
    assert aliasing.aliased_mask(obs).sum() == 106
    assert aliasing.aliased_fraction(obs) == pytest.approx(106 / 162)
    assert sorted(np.concatenate(classes).tolist()) == list(range(162))
    for members in classes:                       # every class is one observation ...
        assert (obs[members] == obs[members[0]]).all()
    firsts = np.array([obs[c[0]] for c in classes])  # ... and classes are distinct
    assert len(np.unique(firsts.reshape(71, -1), axis=0)) == 71


def test_classes_by_first_appearance():
    obs = np.array([[1.0], [0.0], [1.0], [2.0], [0.0]])
    assert [c.tolist() for c in aliasing.aliasing_classes(obs)] == [[0, 2], [1, 4], [3]]
    np.testing.assert_array_equal(aliasing.aliased_mask(obs), [True, True, True, False, True])


def test_negative_zero_is_zero():
    assert len(aliasing.aliasing_classes(np.array([[0.0], [-0.0]]))) == 1


def brute_force_floor(data, history):
    """Reference by dictionaries, one transition at a time."""
    groups = {}
    for n in range(data.n_traj):
        for t in range(history - 1, data.horizon):
            key = (data.obs[n, t - history + 1:t + 1].tobytes(), data.actions[n, t - history + 1:t + 1].tobytes())
            groups.setdefault(key, []).append(data.obs[n, t + 1].ravel())
    errors = [((np.array(g) - np.mean(g, axis=0)) ** 2).mean(axis=1) for g in groups.values()]
    return np.concatenate(errors).mean()


@pytest.mark.parametrize("history", [1, 2, 3])
def test_encoder_floor_matches_brute_force(env, history):
    data = tv.collect(env, 60, 8, seed=history)
    assert aliasing.encoder_floor(data, history) == pytest.approx(brute_force_floor(data, history))


def test_encoder_floor_falls_with_history(env):
    floors = aliasing.encoder_floor_curve(tv.collect(env, 500, 20, seed=0), max_history=5)
    assert floors.shape == (5,)
    assert floors[0] > 0
    assert np.all(np.diff(floors) <= 0) and floors[1] < floors[0]


def test_encoder_floor_is_zero_without_aliasing(env):
    """Starting and staying where every state is unaliased, the future is determined."""
    data = tv.collect(env, 40, 5, seed=0)
    still = tv.Trajectories(np.repeat(data.states[:, :1], 6, axis=1), np.repeat(data.obs[:, :1], 6, axis=1),
                            np.zeros_like(data.actions))
    assert aliasing.encoder_floor(still, 1) == 0.0


def test_encoder_floor_arguments(env):
    data = tv.collect(env, 5, 4, seed=0)
    with pytest.raises(ValueError, match="history"):
        aliasing.encoder_floor(data, 0)
    with pytest.raises(ValueError, match="first_step"):
        aliasing.encoder_floor(data, 2, first_step=0)


def test_diverging_pair(env):
    pair, u = aliasing.diverging_pair(env)
    assert not np.array_equal(pair[0], pair[1])
    assert np.array_equal(env.observe(pair[:1]), env.observe(pair[1:]))
    assert env.observe(pair[:1]).any()                                      # the shared imprint shows contact
    after_states = env.step(pair, np.stack([u, u]))
    np.testing.assert_array_equal(after_states, pair + u)                    # no wall stops either
    after = env.observe(after_states)
    assert not np.array_equal(after[0], after[1])
    with pytest.raises(ValueError, match="no aliased pair"):
        aliasing.diverging_pair(env, actions=np.zeros((1, 2)))


def test_history_oracle(env):
    data = tv.collect(env, 200, 6, seed=4)
    start_aliased = aliasing.aliased_in_world(env, data.obs[:, 0])
    # the world is deterministic: from a state no other shares, the true dynamics predict exactly
    clear = np.flatnonzero(~start_aliased)
    assert aliasing.history_oracle_hits(env, data, clear, n_actions=3).all()
    # from aliased starts the history does not always settle it, but it helps a lot
    hidden = np.flatnonzero(start_aliased)
    with_history = aliasing.history_oracle_hits(env, data, hidden, n_actions=3).mean()
    without = aliasing.history_oracle_hits(env, data, hidden, n_actions=0).mean()
    assert 0.5 < with_history <= 1 and without < with_history


def test_aliased_in_world_compares_with_the_world_not_the_sample(env):
    one_each = env.observe(np.array([[6, 3], [9, 0]]))      # (6, 3) shares its observation with (6, 2)...
    np.testing.assert_array_equal(aliasing.aliased_in_world(env, one_each), [True, False])
    assert not aliasing.aliased_mask(one_each).any()        # ...which the two items alone cannot show
