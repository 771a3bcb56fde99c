import numpy as np
import pytest

import tvad_mini as tv


def test_shapes_and_consistency(env):
    data = tv.collect(env, n_traj=30, horizon=7, seed=0)
    assert data.states.shape == (30, 8, 2)
    assert data.obs.shape == (30, 8, 8, 12)
    assert data.actions.shape == (30, 7, 2)
    np.testing.assert_array_equal(data.obs[:, 3], env.observe(data.states[:, 3]))
    np.testing.assert_array_equal(data.states[:, 4], env.step(data.states[:, 3], data.actions[:, 3]))
    assert set(np.unique(data.actions)) <= set(range(-3, 4))


def test_seeded(env):
    a, b, c = (tv.collect(env, 20, 5, seed=s) for s in (1, 1, 2))
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, c.states)


def test_actions_cover_the_box(env):
    data = tv.collect(env, 200, 10, seed=0)
    assert set(np.unique(data.actions)) == set(range(-3, 4))


def test_split_is_disjoint_and_seeded(env):
    data = tv.collect(env, 50, 4, seed=0)
    train, test = data.split(0.2, seed=3)
    assert (train.n_traj, test.n_traj) == (40, 10)
    rows = {r.tobytes() for r in data.states}
    assert {r.tobytes() for r in train.states} | {r.tobytes() for r in test.states} <= rows
    np.testing.assert_array_equal(test.states, data.split(0.2, seed=3)[1].states)
    with pytest.raises(ValueError, match="test_fraction"):
        data.split(1.5)


def test_save_load_round_trip(env, tmp_path):
    data = tv.collect(env, 10, 5, seed=0)
    path = tmp_path / "d.npz"
    data.save(path)
    back = tv.Trajectories.load(path)
    for name in ("states", "obs", "actions"):
        np.testing.assert_array_equal(getattr(back, name), getattr(data, name))
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]   # no temporary file left


def test_load_rejects_foreign_files(tmp_path):
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match="missing"):
        tv.Trajectories.load(other)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable Trajectories file"):
        tv.Trajectories.load(junk)


def test_load_names_a_file_damaged_mid_file(env, tmp_path):
    """64 random bytes anywhere (the header, compressed data, the zip directory): a ValueError
    naming the file, never the parser's own error (the header tokenizer's TokenError, zlib's
    error). 300 such damages gave BadZipFile 173, zlib.error 119, UnicodeDecodeError 4, TokenError 4."""
    clean = tmp_path / "d.npz"
    tv.collect(env, 10, 5, seed=0).save(clean)
    rng, path = np.random.default_rng(0), tmp_path / "damaged.npz"
    for _ in range(100):
        raw = bytearray(clean.read_bytes())
        at = int(rng.integers(0, len(raw) - 64))
        raw[at:at + 64] = rng.bytes(64)
        path.write_bytes(bytes(raw))
        with pytest.raises(ValueError, match=f"{path} is not a readable Trajectories file"):
            tv.Trajectories.load(path)


def test_mismatched_arrays_are_refused():
    with pytest.raises(ValueError, match="Trajectories needs"):
        tv.Trajectories(np.zeros((2, 5, 2)), np.zeros((2, 5, 8, 12)), np.zeros((2, 5, 2)))


def test_bad_sizes(env):
    with pytest.raises(ValueError, match="n_traj"):
        tv.collect(env, 0, 5)


def test_policies(env):
    inside = tv.collect(env, 200, 10, seed=0)                       # "in_bounds" by default
    clipped = tv.collect(env, 200, 10, seed=0, policy="uniform")
    moved = lambda d: d.states[:, 1:] - d.states[:, :-1]           # noqa: E731
    np.testing.assert_array_equal(moved(inside), inside.actions)    # no move is stopped by a wall
    assert np.mean(np.any(moved(clipped) != clipped.actions, axis=-1)) > 0.2
    np.testing.assert_array_equal(tv.collect(env, 20, 5, seed=3).actions, tv.collect(env, 20, 5, seed=3).actions)
    with pytest.raises(ValueError, match="policy"):
        tv.collect(env, 5, 5, policy="random")
    with pytest.raises(ValueError, match="n_traj"):
        tv.collect(env, 2.5, 5)


def test_interrupted_save_keeps_the_previous_file_and_no_temporary(tmp_path, monkeypatch, usual_mode, ctrl_c):
    data = tv.collect(tv.make_env("moving_block"), 3, 2, seed=0)
    data.save(tmp_path / "d.npz")
    assert (tmp_path / "d.npz").stat().st_mode & 0o777 == usual_mode
    before = (tmp_path / "d.npz").read_bytes()
    monkeypatch.setattr(np, "savez_compressed", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        tv.collect(tv.make_env("moving_block"), 4, 2, seed=1).save(tmp_path / "d.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"] and (tmp_path / "d.npz").read_bytes() == before
