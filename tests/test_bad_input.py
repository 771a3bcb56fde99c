"""Property-based tests: generated bad inputs to the public functions of every world get a
ValueError or TypeError whose message names the argument, never a silent answer or an error
from deep inside numpy, torch, zlib or cvxpy."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tvad_mini as tv
from tvad_mini.models.search import SearchConfig
from tvad_mini.tracking import LatentTracker
from tvad_mini.training import TrainConfig

WORLDS = {"moving_block": {}, "moving_block_full": {"window": "full"},
          "rod_bubbles": {"sensor": "bubbles"}, "rod_gelslim": {"sensor": "gelslim"},
          "cartpole_gelslim": {"sensor": "gelslim"}}
# tvad_mini flushes denormal floats to zero (tvad_mini.runtime), so no strategy draws subnormals.
PROPERTY = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def world(name):
    return tv.make_env(name.split("_")[0] if name.startswith(("rod", "cartpole")) else "moving_block", **WORLDS[name])


@pytest.fixture(scope="module", params=list(WORLDS))
def case(request):
    """A world with a tiny trained AE and VAD (a codebook exists), one per world."""
    env = world(request.param)
    data = tv.collect(env, 4, 3, seed=0)
    models = {kind: tv.make_model(kind, env, hidden=8) for kind in ("ae", "vad")}
    for model in models.values():
        tv.train(model, data, seed=0, progress=False, steps=2)
    return env, models


def junk():
    """Values that are not arrays of real numbers at all."""
    return st.sampled_from(["states", None, {"x": 1}, object(), [[1, 2], [3]], [[1j, 2j]], b"\x00"])


def wrong_shapes(trailing: tuple):
    """Arrays of any rank and size except (n, *trailing)."""
    shapes = st.lists(st.integers(0, 4), min_size=0, max_size=4).map(tuple)
    return shapes.filter(lambda s: not (len(s) == len(trailing) + 1 and s[1:] == trailing)).map(np.zeros)


def non_finite(trailing: tuple, fill: float = 0.0):
    """Arrays of the right shape with one NaN or inf somewhere."""
    @st.composite
    def build(draw):
        n = draw(st.integers(1, 3))
        array = np.full((n, *trailing), fill)
        index = tuple(draw(st.integers(0, d - 1)) for d in array.shape)
        array[index] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return array
    return build()


def bad_batches(trailing: tuple, fill: float = 0.0):
    return st.one_of(junk(), wrong_shapes(trailing), non_finite(trailing, fill))


def refused(call, value, name):
    with pytest.raises((ValueError, TypeError)) as info:
        call(value)
    assert name in str(info.value), f"the message does not name {name!r}: {info.value}"


def valid_states(env, n=2):
    return env.sample_states(n, 0)


@PROPERTY
@given(data=st.data())
def test_world_methods_refuse_bad_states_and_actions(case, data):
    env, _ = case
    states = data.draw(bad_batches((env.state_dim,), fill=1.0))
    refused(env.observe, states, "states")
    refused(lambda s: env.step(s, np.zeros((2, env.action_dim))), states, "states")
    refused(lambda s: env.pose_error(s, valid_states(env)), states, "states")
    refused(lambda g: env.pose_error(valid_states(env), g), states, "goals")
    refused(lambda u: env.step(valid_states(env), u), data.draw(bad_batches((env.action_dim,))), "actions")


@PROPERTY
@given(offset=st.floats(1.0, 1e6, allow_subnormal=False), axis=st.integers(0, 1), sign=st.sampled_from([-1.0, 1.0]))
def test_world_methods_refuse_states_outside_the_world(case, offset, axis, sign):
    env, _ = case
    states = valid_states(env, 1).astype(np.float64)
    states[0, axis] = (env.state_high[axis] + offset) if sign > 0 else -offset - (20.0 if env.name in ("rod", "cartpole") else 0.0)
    refused(env.observe, states, "states")


@PROPERTY
@given(n=st.one_of(st.integers(max_value=-1), st.floats(allow_nan=True, allow_subnormal=False), st.sampled_from(["3", None, True])),
       seed=st.one_of(st.integers(max_value=-1), st.floats(allow_subnormal=False), st.sampled_from(["0", None])))
def test_sampling_and_collecting_refuse_bad_counts_and_seeds(case, n, seed):
    env, _ = case
    refused(lambda v: env.sample_states(v, 0), n, "n")
    refused(lambda v: env.sample_actions(v, 0), n, "n")
    refused(lambda v: env.sample_states(2, v), seed, "rng")
    refused(lambda v: tv.collect(env, v, 3), n, "n_traj")
    refused(lambda v: tv.collect(env, 2, v), n, "horizon")
    refused(lambda v: tv.collect(env, 2, 3, seed=v), seed, "seed")


@PROPERTY
@given(data=st.data())
def test_models_refuse_bad_observations_and_latents(case, data):
    env, models = case
    for model in models.values():
        obs = data.draw(st.one_of(bad_batches(env.obs_shape), st.just(np.zeros((0, *env.obs_shape)))))
        refused(model.embed, obs, "obs")
        refused(model.decode, data.draw(bad_batches((model.latent_dim,))), "z")
    # an image in 0..255 instead of 0..1, or negative values: refused, not rescaled
    scale = data.draw(st.sampled_from([255.0, -1.0, 1.5]))
    refused(models["vad"].embed, np.full((1, *env.obs_shape), scale), "obs")


@PROPERTY
@given(option=st.sampled_from(["latent_dim", "hidden", "layers"]),
       value=st.one_of(st.integers(max_value=0), st.floats(0.1, 9.9, allow_subnormal=False).filter(lambda v: v != int(v)),
                       st.sampled_from(["2", None, True])))
def test_model_configs_refuse_bad_sizes(case, option, value):
    env, _ = case
    if option == "latent_dim" and value is None:
        return                                   # None means: the world's action_dim
    refused(lambda v: tv.make_model("vad", env, **{option: v}), value, option)


@PROPERTY
@given(option=st.sampled_from(["steps", "batch_size", "lr", "codebook_lr", "w_rec", "rollout_steps"]),
       value=st.one_of(st.integers(max_value=-1), st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=False).filter(
           lambda v: not np.isfinite(v) or v < 0), st.sampled_from(["1", [1]])))
def test_training_options_refuse_bad_values(option, value):
    refused(lambda v: TrainConfig.make(**{option: v}), value, option)


@PROPERTY
@given(option=st.sampled_from(["n_candidates", "steps", "lr", "noise", "tol"]),
       value=st.one_of(st.integers(max_value=-1), st.just(float("nan")), st.sampled_from(["4", None])))
def test_search_and_tracker_options_refuse_bad_values(case, option, value):
    _, models = case
    refused(lambda v: SearchConfig.make(**{option: v}), value, option)
    tracker_option = {"n_candidates": "n_candidates", "steps": "update_steps", "lr": "update_lr",
                      "noise": "process_noise", "tol": "update_tol"}[option]
    refused(lambda v: LatentTracker(models["vad"], seed=0, **{tracker_option: v}), value, tracker_option)


@PROPERTY
@given(data=st.data())
def test_controllers_and_the_closed_loop_refuse_bad_latents_and_starts(case, data):
    env, models = case
    model = models["ae"]
    lqr = tv.LQR(model)
    z = np.zeros((2, model.latent_dim))
    refused(lambda v: lqr.act(v, z), data.draw(bad_batches((model.latent_dim,))), "z")
    refused(lambda v: lqr.act(z, v), data.draw(st.one_of(junk(), non_finite((model.latent_dim,)),
                                                         st.just(np.zeros((3, model.latent_dim))))), "z")
    low = data.draw(st.floats(0.1, 10.0, allow_subnormal=False))
    refused(lambda v: tv.LQR(model, action_low=v, action_high=np.zeros(env.action_dim)),
            np.full(env.action_dim, low), "action")
    refused(lambda v: tv.closed_loop(env, model, lqr, v, v, steps=1), np.zeros((0, env.state_dim)), "start_states")
    refused(lambda v: tv.closed_loop(env, model, lqr, valid_states(env), valid_states(env), steps=v),
            data.draw(st.integers(max_value=0)), "steps")


@PROPERTY
@given(data=st.data())
def test_trajectories_refuse_inconsistent_arrays(data):
    n, t = data.draw(st.integers(1, 3)), data.draw(st.integers(1, 3))
    good = {"states": np.zeros((n, t + 1, 2)), "obs": np.zeros((n, t + 1, 8, 12)), "actions": np.zeros((n, t, 2))}
    part = data.draw(st.sampled_from(list(good)))
    bad = data.draw(st.one_of(wrong_shapes(good[part].shape[2:]), st.just(np.zeros(3))))
    if bad.ndim >= 2 and bad.shape[:2] == good[part].shape[:2] and (part != "obs") == (bad.ndim == 3):
        return                                   # that one is consistent after all
    with pytest.raises(ValueError, match="Trajectories needs"):
        tv.Trajectories(**{**good, part: bad})


def test_corrupt_and_foreign_files_are_refused(tmp_path):
    data = tv.collect(world("moving_block"), 3, 2, seed=0)
    path = tmp_path / "data.npz"
    data.save(path)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3: len(raw) // 3 + 40] = bytes(40)        # damage the compressed arrays
    path.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="not a readable Trajectories file"):
        tv.Trajectories.load(path)
    (tmp_path / "foreign.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="foreign.npz"):
        tv.Trajectories.load(tmp_path / "foreign.npz")
    with pytest.raises(FileNotFoundError):
        tv.Trajectories.load(tmp_path / "missing.npz")


@PROPERTY
@given(count=st.one_of(st.integers(max_value=0), st.floats(allow_subnormal=False), st.sampled_from(["3", None, True])),
       seed=st.one_of(st.integers(max_value=-1), st.floats(allow_subnormal=False), st.sampled_from(["0", None])),
       state=st.one_of(junk(), st.lists(st.floats(allow_subnormal=False), max_size=5).filter(lambda v: len(v) != 3)))
def test_cartpole_trials_refuse_bad_counts_seeds_poses_and_controllers(count, seed, state):
    env = tv.make_env("cartpole")
    refused(lambda v: tv.cartpole_trials(env, "none", n_trials=v), count, "n_trials")
    refused(lambda v: tv.cartpole_trials(env, "none", n_trials=1, max_steps=v), count, "max_steps")
    refused(env.trial, seed, "seed")
    refused(lambda v: tv.cartpole_trials(env, "none", n_trials=1, max_steps=1, seed=v), seed, "seed")
    refused(env.trial(0).regrasp, state, "state")
    refused(lambda c: tv.cartpole_trials(env, c, n_trials=1, max_steps=1), "perfect", "controller")


def test_errors_that_used_to_come_from_inside_numpy_torch_or_pymunk_name_the_argument(tmp_path):
    from tvad_mini.evaluate import prediction_errors
    rod, gelslim, block = tv.make_env("rod"), tv.make_env("rod", sensor="gelslim"), tv.make_env("moving_block")
    assert rod.reference_penetration(np.zeros((0, 3))).shape == (0, 25, 20)          # an empty batch is empty
    assert tv.make_env("cartpole").touches(np.zeros((0, 3))).shape == (0,)
    for call, name in ((lambda: tv.collect("moving_block", 4, 3), "env"),
                       (lambda: tv.make_env(["rod"]), "world"), (lambda: tv.make_env("rod", sensor=["bubbles"]), "sensor"),
                       (lambda: tv.make_env("moving_block", window=["full"]), "window"),
                       (lambda: tv.make_env("cartpole", rod_diameter_mm=80.0), "rod_diameter_mm"),
                       (lambda: tv.make_env("cartpole").trial(0).place(float("nan"), 0.0, [0.0, 40.0, 0.0]), "cart"),
                       (lambda: tv.make_env("cartpole").trial(0).place(0.0, "up", [0.0, 40.0, 0.0]), "tilt"),
                       (lambda: tv.cartpole_trials(tv.make_env("cartpole"), None), "controller")):
        refused(lambda _: call(), None, name)
    bubbles_model = tv.make_model("ae", rod, hidden=8)
    for data in (tv.collect(gelslim, 2, 3, seed=0), tv.collect(block, 2, 3, seed=0)):
        refused(lambda d: prediction_errors(bubbles_model, d, horizons=(1,)), data, "test_data")
    refused(lambda m: tv.cartpole_trials(tv.make_env("cartpole"), tv.LQR(m)), bubbles_model, "controller")
    path = tmp_path / "data.npz"
    tv.collect(block, 3, 2, seed=0).save(path)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 40] = b"\xff" * 40                             # bytes corrupted mid-file
    path.write_bytes(bytes(raw))
    refused(tv.Trajectories.load, path, str(path))
