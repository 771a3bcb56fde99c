"""The rod-grasping world: its pymunk oracle, imprints, dynamics, pose error and aliasing."""
import numpy as np
import pymunk
import pytest
import matplotlib.pyplot as plt

import tvad_mini as tv
from tvad_mini.aliasing import axis_aliasing, matching, scan_line
from tvad_mini.envs.rod import SENSORS, collar_of

SENSOR_NAMES = list(SENSORS)


@pytest.fixture(scope="module", params=SENSOR_NAMES)
def rod(request):
    return tv.make_env("rod", sensor=request.param)


def test_conventions(rod):
    assert (rod.state_dim, rod.action_dim) == (3, 3)
    assert rod.obs_shape == {"bubbles": (2, 25, 20), "gelslim": (2, 20, 20)}[rod.sensor.name]
    np.testing.assert_allclose(rod.action_high, [6, 5, 0.09 * np.pi])
    np.testing.assert_allclose(rod.action_low, -rod.action_high)
    np.testing.assert_allclose(rod.goal_state, [0, 45, 0])
    assert rod.settings == {"sensor": rod.sensor.name, "rod_diameter_mm": 20.0, "handle": "plain"}
    assert tv.make_env("rod", **rod.settings).settings == rod.settings


@pytest.mark.parametrize("sensor", SENSOR_NAMES)
@pytest.mark.parametrize("diameter", [20.0, 15.0, 30.0])
def test_numpy_renderer_agrees_with_pymunk_point_queries(sensor, diameter):
    env = tv.make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
    states = np.concatenate([env.sample_states(6, 3), [env.goal_state, [0, 50, 0], [-20, -20, -np.pi / 2]]])
    reference = env.reference_penetration(states)
    assert reference.max() > 0.5 * env.sensor.depth          # the rod is pressed in somewhere
    np.testing.assert_allclose(env.penetration(states), reference, rtol=0, atol=1e-9)


def test_penetration_of_the_capsule_by_hand():
    env = tv.make_env("rod", sensor="bubbles")       # R = 10 mm, delta = 4 mm
    # theta = 0, pad centre on the axis: a pixel at u across the axis is pressed in by
    # sqrt(R^2 - u^2) - (R - delta) where that is positive
    pen = env.penetration([[0.0, 0.0, 0.0]])[0]
    u = env.sensor.pixel_coords()[0, :, 0]
    expected = np.maximum(np.sqrt(np.maximum(100 - u ** 2, 0)) - 6, 0)
    np.testing.assert_allclose(pen[12], expected, atol=1e-12)
    assert pen.max() < 4.0 and np.allclose(pen[:, 0], 0)
    # beyond the tip (y = 60) nothing is pressed: the pad centre 50 mm up sees the round cap end
    tip = env.penetration([[0.0, 50.0, 0.0]])[0]
    v = env.sensor.pixel_coords()[:, 0, 1]
    assert tip[v > 10.5].sum() == 0 and tip[np.abs(v - 0) < 2].max() > 3.5


def test_observation_channels_mirror_and_range(rod):
    obs = rod.observe(rod.sample_states(50, 1))
    assert obs.shape == (50, *rod.obs_shape) and obs.dtype == np.float32
    assert obs.min() >= 0 and obs.max() <= 1 and obs.max() > 0.3
    np.testing.assert_array_equal(obs[:, 0], obs[:, 1, :, ::-1])


def test_observation_follows_the_sensor_model():
    env = tv.make_env("rod", sensor="gelslim")
    from scipy.ndimage import gaussian_filter
    state = np.array([[3.0, 20.0, 0.3]])
    h = gaussian_filter(env.penetration(state)[0], 0.5, mode="constant")
    grad = np.hypot(*np.gradient(h, 2.0))
    expected = np.clip(0.5 * h / 1.5 + 0.5 * grad / 0.6, 0, 1)
    np.testing.assert_allclose(env.observe(state)[0, 1], expected, atol=1e-6)


def test_regrasp_is_linear_inside_the_box_and_clipped_at_its_bounds(rod):
    rng = np.random.default_rng(0)
    states = rod.sample_states(200, rng)
    actions = rod.sample_actions_in_bounds(states, rng)
    np.testing.assert_allclose(rod.step(states, actions), states + actions, atol=1e-12)
    assert np.all(np.abs(actions) <= rod.action_high)
    big = np.array([[100.0, -100.0, 10.0]])
    np.testing.assert_allclose(rod.applied_actions(big), [[6, -5, 0.09 * np.pi]])
    np.testing.assert_allclose(rod.step([[18.0, -18.0, 1.5]], big), [[20, -20, np.pi / 2]])


def test_pose_error_uses_the_radius_of_gyration():
    env = tv.make_env("rod", sensor="bubbles")
    assert env.radius_of_gyration == pytest.approx(35.0)
    assert tv.make_env("rod", rod_diameter_mm=30.0).radius_of_gyration == pytest.approx(np.sqrt(1200 + 56.25))
    states, goals = np.array([[3.0, 44.0, 0.1]]), np.array([[0.0, 40.0, 0.0]])
    assert env.pose_error(states, goals)[0] == pytest.approx(np.sqrt(9 + 16 + 3.5 ** 2))
    assert env.pose_score(states, goals)[0] == pytest.approx(9 + 16 + 35.0 * 0.01)
    assert env.pose_error(goals, goals)[0] == 0


def test_goal_is_unaliased_with_a_margin(rod):
    own = rod.observe(rod.goal_state[None]).reshape(-1)
    for axis in range(3):
        line = scan_line(rod, axis)
        moved = np.repeat(rod.goal_state[None], len(line), axis=0)
        moved[:, axis] = line
        far = np.abs(line - rod.goal_state[axis]) >= rod.distinct[axis]
        gap = np.abs(rod.observe(moved[far]).reshape(far.sum(), -1) - own).max(axis=1).min()
        assert gap > 5 * tv.aliasing.ALIAS_EPS, (axis, gap)


def test_aliasing_lies_along_the_axis(rod):
    states = rod.sample_states(120, 7)
    along = [axis_aliasing(rod, states, axis).mean() for axis in range(3)]
    assert along[0] == 0 and along[2] == 0
    assert 0.4 < along[1] < 0.85
    # mid-rod the imprint is the same 10 mm further along the axis; at the goal the tip shows
    middle = np.array([[0.0, 0.0, 0.0]])
    assert axis_aliasing(rod, middle, 1)[0] and not axis_aliasing(rod, rod.goal_state[None], 1)[0]
    assert matching(rod, middle[0], [[0.0, 10.0, 0.0], [0.0, 45.0, 0.0]]).tolist() == [True, False]


def test_pymunk_scene():
    env = tv.make_env("rod", sensor="gelslim", rod_diameter_mm=15.0)
    space, gripper, rod_shape = env.scene([1.0, 2.0, 0.5])
    assert collar_of(space) is None
    assert isinstance(rod_shape, pymunk.Segment) and rod_shape.body.body_type == pymunk.Body.STATIC
    assert rod_shape.radius == 7.5 and tuple(rod_shape.a) == (0, -52.5) and tuple(rod_shape.b) == (0, 52.5)
    assert gripper.body_type == pymunk.Body.KINEMATIC and len(gripper.shapes) == 2
    assert tuple(gripper.position) == (1.0, 2.0) and gripper.angle == 0.5
    # a point query at the pad centre agrees with the capsule's geometry: distance r - R
    assert rod_shape.point_query(gripper.position).distance == pytest.approx(1.0 - 7.5)


@pytest.mark.parametrize("options, word", [
    ({"sensor": "digit"}, "sensor"), ({"rod_diameter_mm": 5.0}, "rod_diameter_mm"),
    ({"rod_diameter_mm": float("nan")}, "rod_diameter_mm"), ({"rod_diameter_mm": "20"}, "rod_diameter_mm"),
    ({"handle": "knob"}, "handle"), ({"handle": None}, "handle")])
def test_bad_options_are_refused(options, word):
    with pytest.raises(ValueError, match=word):
        tv.make_env("rod", **options)


@pytest.mark.parametrize("states, word", [
    ([[0.0, 0.0]], "shape"), ([[0.0, np.nan, 0.0]], "finite"), ([[0.0, 60.0, 0.0]], "box"),
    ([[0.0, 0.0, 2.0]], "box"), ("pose", "numeric")])
def test_bad_states_are_refused(states, word):
    env = tv.make_env("rod")
    for method in (env.observe, env.penetration, lambda s: env.step(s, [[0, 0, 0]])):
        with pytest.raises(ValueError, match=word):
            method(states)


def test_collect_is_deterministic_and_stays_in_bounds(rod):
    a, b = tv.collect(rod, 20, 10, seed=3), tv.collect(rod, 20, 10, seed=3)
    np.testing.assert_array_equal(a.obs, b.obs)
    assert a.obs.shape == (20, 11, *rod.obs_shape)
    np.testing.assert_allclose(a.states[:, 1:], a.states[:, :-1] + a.actions, atol=1e-12)


# The rod with a collar: where aliasing costs control.

@pytest.fixture(scope="module", params=SENSOR_NAMES)
def collar(request):
    return tv.make_env("rod", sensor=request.param, handle="collar")


def test_collar_conventions(collar):
    np.testing.assert_allclose(collar.goal_state, [0, 0, 0])
    np.testing.assert_allclose(collar.state_low, [-20, -60, -np.pi / 2])
    np.testing.assert_allclose(collar.state_high, [20, 60, np.pi / 2])
    assert collar.axis_end == 140.0 and collar.settings["handle"] == "collar"
    assert tv.make_env("rod", **collar.settings).settings == collar.settings
    # the radius: 12 mm on the collar, 10 mm off it, 11 mm at mid-ramp (the collar is 10 mm long there)
    np.testing.assert_allclose(collar.handle.radius(np.array([0.0, 3.5, -5.0, 6.5, 40.0]), 10.0), [12, 12, 11, 10, 10])
    # the plain rod is unchanged
    plain = tv.make_env("rod", sensor=collar.sensor.name)
    np.testing.assert_allclose(plain.state_high, [20, 50, np.pi / 2])
    np.testing.assert_allclose(plain.goal_state, [0, 45, 0])


def test_collar_renderer_agrees_with_pymunk(collar):
    on_ramps = [[0.0, 5.0, 0.0], [3.0, -5.5, 0.3], [-8.0, 20.0, -1.2], [0.0, 30.0, 0.0]]
    states = np.concatenate([collar.sample_states(4, 5), on_ramps])
    reference = collar.reference_penetration(states)
    np.testing.assert_allclose(collar.penetration(states), reference, rtol=0, atol=1e-9)
    # the collar presses in deeper than the nominal squeeze: 2 mm more at its top
    assert reference.max() == pytest.approx(collar.sensor.depth + 2.0, abs=0.05)


def test_collar_is_in_the_scene_and_the_drawing(collar):
    space, _, rod_shape = collar.scene([0.0, 0.0, 0.0])
    shape = collar_of(space)
    assert isinstance(shape, pymunk.Poly) and shape in space.shapes and len(shape.get_vertices()) == 8
    assert max(v.x for v in shape.get_vertices()) == pytest.approx(12.0)
    ax = collar.draw([0.0, 10.0, 0.0])
    assert ax.get_ylim()[0] < -60 < 60 < ax.get_ylim()[1]
    plt.close("all")


def test_collar_aliasing_is_two_sided(collar):
    """Away from the collar the imprint hides where along the rod the pad is, on either side of
    the goal: every aliased pose shares its imprint with poses above and below the goal."""
    from tvad_mini.protocols.rod import two_sided
    states = collar.sample_states(150, 11)
    aliased = axis_aliasing(collar, states, axis=1)
    assert 0.25 <= aliased.mean() <= 0.7
    np.testing.assert_array_equal(two_sided(collar, states), aliased)
    assert not two_sided(collar, collar.goal_state[None])[0]
    plain = tv.make_env("rod", sensor=collar.sensor.name)
    assert not two_sided(plain, plain.sample_states(60, 11)).any()          # the plain rod's aliasing is one-sided


def test_first_step_beliefs_place_latents_by_the_models_chart(collar):
    """A chart that is the pose itself (codebook latents = training states): candidates above and
    below the goal are both sides, a latent 10 mm off the true y does not know it, and a first
    move along the rod counts as towards the goal only when its sign says so."""
    from types import SimpleNamespace
    import torch
    from tvad_mini.protocols.rod import chart_states, first_step_beliefs
    ys = np.linspace(-60, 60, 25)                                               # 5 mm apart
    train = SimpleNamespace(states=np.stack([np.zeros(25), ys, np.zeros(25)], axis=1)[:, None], obs=None)
    model = SimpleNamespace(decoder_only=True, codebook=SimpleNamespace(mean=torch.as_tensor(train.states[:, 0])))
    np.testing.assert_allclose(chart_states(model, train, [[0.0, 31.0, 0.1], [1.0, -59.0, 0.0]])[:, 1], [30, -60])
    starts = np.array([[0.0, 30.0, 0.0], [0.0, -30.0, 0.0], [0.0, 20.0, 0.0]])
    candidates = np.array([[[0, 30, 0], [0, -30, 0]], [[0, -30, 0], [0, -40, 0]], [[0, 30, 0], [0, 40, 0]]], dtype=float)
    latents = np.array([[0, 30, 0], [0, -20, 0], [0, 20, 0]], dtype=float)
    actions = np.array([[[0, -5, 0]], [[0, -5, 0]], [[0, 5, 0]]], dtype=float)
    trials = SimpleNamespace(trajectory={"states": starts[:, None], "candidates": candidates[:, None],
                                         "latents": latents[:, None], "actions": actions})
    beliefs = first_step_beliefs(collar, model, train, trials)
    assert beliefs["both_sides"].tolist() == [True, False, False]
    assert beliefs["knows_y"].tolist() == [True, False, True]
    assert beliefs["towards"].tolist() == [True, False, False]


def test_protocol_starts_are_no_data_start():
    """Table 2's and the bounds' starts (TABLE2's seed) are none of any rod recipe's training or
    test trajectories' first states, so the trials start where the training never was."""
    from tvad_mini.protocols.rod import BOUND_TRIALS, TABLE2
    from tvad_mini.recipes import RECIPES, recipe_env
    for name, spec in RECIPES.items():
        if spec["world"]["name"] != "rod":
            continue
        env, data = recipe_env(name), spec["data"]
        starts = tv.starts_and_goals(env, BOUND_TRIALS["n_trials"], TABLE2["seed"])[0]
        for part in ("train", "test"):
            first = tv.collect(env, data[part]["n_traj"], 1, data[part]["seed"], policy=data["policy"]).states[:, 0]
            assert not (np.abs(starts[:, None] - first[None]).max(-1) < 1e-9).any(), (name, part)
