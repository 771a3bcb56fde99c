import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import tvad_mini as tv  # noqa: E402
from tvad_mini import aliasing, viz, widgets  # noqa: E402


def test_show_aliasing_finds_every_alias():
    env = tv.make_env("moving_block")
    fig, others = widgets.show_aliasing(env, 6, 3)
    plt.close(fig)
    assert others.tolist() == [[6, 2], [6, 4], [6, 5], [6, 6]]
    fig, others = widgets.show_aliasing(env, 6, 0)
    plt.close(fig)
    assert len(others) == 0


def test_figure_view_shows_an_opaque_png_per_redraw(capsys):
    """JupyterLab's inline backend makes figures transparent ((1, 1, 1, 0)): the explorers'
    PNGs are opaque anyway, and each redraw replaces the image with the new figure."""
    import io
    env, view = tv.make_env("moving_block"), widgets.FigureView()
    with matplotlib.rc_context({"figure.facecolor": (1, 1, 1, 0), "axes.facecolor": (1, 1, 1, 0)}):
        view.redraw(lambda: print("drawn") or env.draw([1, 1]).figure)
        first = view.image.value
        view.redraw(lambda: env.draw([2, 1]).figure)
    pixels = plt.imread(io.BytesIO(view.image.value))
    assert pixels.shape[2] == 4 and np.all(pixels[..., 3] == 1.0)
    assert first != view.image.value and view.image.format == "png"
    assert "drawn" in capsys.readouterr().out and plt.get_fignums() == []


def test_explorer_redraws_on_slider_change(capsys):
    env = tv.make_env("moving_block")
    box = widgets.aliasing_explorer(env)
    x_slider, y_slider = box.children[0].children
    assert (x_slider.max, y_slider.max) == (17, 8)
    x_slider.value, y_slider.value = 0, 4   # the callbacks run without error
    assert "35 other state(s) look the same" in capsys.readouterr().out  # outside a kernel Output prints
    plt.close("all")


def test_aliased_with_excludes_itself():
    env = tv.make_env("moving_block")
    states = aliasing.aliased_with(env, np.array([0, 0]))
    assert len(states) == 35 and not (states == [0, 0]).all(axis=1).any()


def test_control_explorer_callbacks(capsys):
    env = tv.make_env("moving_block")
    model = tv.make_model("vad", env, hidden=32)
    tv.train(model, tv.collect(env, 20, 6, seed=0), seed=0, progress=False, steps=20)
    trial = widgets.controlled_trial(env, model, (15, 5), (5, 0), q1=2.0, q2=0.5, r=0.1, controller="mpc", steps=3)
    assert trial["states"].shape == (1, 4, 2) and trial["error"] == env.pose_error(trial["states"][:, -1], [[5, 0]])[0]
    fig = viz.plot_controlled_step(env, model, trial, step=3, goal=(5, 0))
    assert len(fig.axes) == 2
    plt.close(fig)
    box = widgets.control_explorer(env, model)
    step_slider = box.children[2].children[1]
    step_slider.value = 4
    assert "final pose error after 10 steps" in capsys.readouterr().out
    plt.close("all")


def test_tracking_explorer_callbacks():
    env = tv.make_env("moving_block")
    data = tv.collect(env, 20, 6, seed=0)
    model = tv.make_model("ad", env, hidden=32)
    tv.train(model, data, seed=0, progress=False, steps=20)
    track = widgets.tracked_trajectory(model, data, index=3, tracker=tv.TrackerConfig(n_candidates=8))
    assert track["candidates"].shape == (7, 8, 2) and track["chosen"].shape == (7, 2)
    assert track["predicted"].shape == (6, 8, 12)
    for t in (0, 6):
        plt.close(viz.plot_tracking_step(env, model, track, t))
    box = widgets.tracking_explorer(env, model, data, index=1)
    box.children[0].value = 2
    plt.close("all")


def test_noise_explorer_callbacks():
    env = tv.make_env("moving_block")
    data = tv.collect(env, 20, 6, seed=0)
    models = {}
    for kind in ("ad", "vad"):
        models[kind] = tv.make_model(kind, env, hidden=32)
        tv.train(models[kind], data, seed=0, progress=False, steps=10)
    result = tv.analysis.noise_sensitivity(models, levels=[0.05, 0.5], n_entries=20)
    fig = viz.plot_noise_inference(result, 1)
    assert len(fig.axes) == 2 and result["vad"]["_inferred"][1].shape == (20, 2)
    plt.close(fig)
    box = widgets.noise_explorer(models, n_entries=20)
    box.children[0].value = 0.5
    plt.close("all")


def test_rod_pose_explorer_counts_the_poses_alike(capsys):
    worlds = {sensor: tv.make_env("rod", sensor=sensor) for sensor in ("bubbles", "gelslim")}
    fig, others = widgets.rod_pose(worlds, "bubbles", 0.0, 20.0, 0.0)
    plt.close(fig)
    assert len(others) > 50 and np.all(others[:, 1] <= 18.5)       # the stretch below, tip out of view
    box = widgets.rod_pose_explorer(worlds)
    x, y, theta = box.children[0].children
    y.value = 45.0                                                   # the goal: nothing alike
    assert "0 other pose(s)" in capsys.readouterr().out
    box.children[1].value = "gelslim"
    assert "other pose(s)" in capsys.readouterr().out
    plt.close("all")


def test_rod_control_explorer_callbacks(capsys):
    env = tv.make_env("rod", sensor="gelslim")
    model = tv.make_model("ae", env, hidden=32)
    tv.train(model, tv.collect(env, 10, 4, seed=0), seed=0, progress=False, steps=5)
    trial = widgets.rod_trial({"gelslim": model}, "gelslim", 15.0, (5.0, 0.0, 0.2), steps=3)
    assert trial["states"].shape == (1, 4, 3) and trial["error"] >= 0 and trial["env"].rod_diameter_mm == 15.0
    box = widgets.rod_control_explorer({"gelslim": model})
    assert "final pose error after 20 steps" in capsys.readouterr().out
    box.children[1].children[1].value = 30.0                         # another rod
    assert "final pose error" in capsys.readouterr().out
    plt.close("all")


def test_cartpole_trial_explorer_follows_the_slider_and_the_method(capsys):
    env = tv.make_env("cartpole")
    results = {"none": tv.cartpole_trials(env, "none", n_trials=1, max_steps=40, seed=0),
               "oracle": tv.cartpole_trials(env, "oracle", n_trials=1, max_steps=12, seed=0)}
    box = widgets.cartpole_trial_explorer(env, results)
    method, step = box.children[:2]
    assert step.min == 1 and step.max == results["none"].steps[0]
    step.value = 4                                                      # the fourth step: index 3
    printed = capsys.readouterr().out
    assert "step 4: the pose in the hand x " in printed and "mm, theta" in printed
    assert not re.search(r"\[\s*-?\d", re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", printed))   # no numpy array printed
    assert f"pole angle {results['none'].trajectory['tilts'][0, 3]:+.3f} rad" in printed
    method.value = "oracle"
    assert step.max == 12 and "the pose in the hand" in capsys.readouterr().out
    plt.close("all")


def test_belief_explorer_shows_every_belief_along_the_trial():
    from tvad_mini.protocols.rod import lqr_trials
    env = tv.make_env("rod", sensor="gelslim", handle="collar")
    data = tv.collect(env, 10, 4, seed=0)
    models = {kind: tv.make_model(kind, env, hidden=16) for kind in ("vad", "ae")}
    for model in models.values():
        tv.train(model, data, seed=0, progress=False, steps=3)
    trials = lqr_trials(env, models["vad"], n_trials=2, steps=4, starts=[[0.0, 45.0, 0.0], [0.0, 2.0, 0.0]])
    guesses = widgets.placed_guesses(env, models["vad"], models["ae"], trials, 0)
    assert [g.shape for g in guesses.values()] == [(5, 32, 3), (5, 1, 3)]
    box = widgets.belief_explorer(env, models["vad"], models["ae"], trials, trial=0)
    step, out = box.children
    step.value = 4
    assert step.max == 4 and not plt.get_fignums()          # each redraw shows its figure and closes it
    with pytest.raises(ValueError, match="trial"):
        widgets.belief_explorer(env, models["vad"], models["ae"], trials, trial=2)
    plt.close("all")


def test_beliefs_are_drawn_where_they_are():
    from tvad_mini.ideal import beliefs_along, ideal_closed_loop
    env = tv.make_env("rod", sensor="bubbles", handle="collar")
    trials = ideal_closed_loop(env, "history", [[0.0, 45.0, 0.0]], [env.goal_state], steps=6)
    sets = beliefs_along(env, trials.trajectory["states"], trials.trajectory["actions"])
    np.testing.assert_array_equal(np.isfinite(sets["filter"][0, :-1, :, 0]).sum(1), trials.trajectory["sizes"][0])
    ax = viz.plot_beliefs_along(env, trials.trajectory["states"][0], {"class": sets["class"][0]})
    points = ax.collections[0].get_offsets()
    assert len(points) == np.isfinite(sets["class"][0, :, :, 1]).sum() and points[:, 1].max() > 30
    plt.close("all")


def test_survival_curves_are_the_fraction_alive():
    env = tv.make_env("cartpole")
    result = tv.cartpole_trials(env, "none", n_trials=4, max_steps=30, seed=2)
    ax = viz.plot_survival({"none": result})
    x, y = ax.lines[0].get_data()
    assert y[0] == 1.0 and y[-1] == np.mean(result.steps >= 30)
    assert "mean" in ax.get_legend().get_texts()[0].get_text()
    plt.close("all")


def test_explorers_refuse_bad_arguments_before_drawing():
    from tvad_mini.protocols.cartpole import cartpole_trials
    rod, cartpole = tv.make_env("rod"), tv.make_env("cartpole")
    model = tv.make_model("ae", rod, hidden=8)
    data = tv.collect(tv.make_env("moving_block"), 3, 2, seed=0)
    block_model = tv.make_model("ad", tv.make_env("moving_block"), hidden=8)
    tv.train(block_model, data, steps=2, progress=False)
    results = {"none": cartpole_trials(cartpole, "none", n_trials=2, max_steps=3, seed=0)}
    cases = [(lambda: widgets.rod_pose_explorer({}), "worlds"), (lambda: widgets.rod_control_explorer({}), "models"),
             (lambda: widgets.rod_control_explorer({"bubbles": model}, start=(0, 10)), "start"),
             (lambda: widgets.noise_explorer({}), "models"),
             (lambda: widgets.noise_explorer({"ad": block_model}, n_entries=2.5), "n_entries"),
             (lambda: widgets.tracked_trajectory(block_model, data, index=100), "index"),
             (lambda: widgets.tracked_trajectory(block_model, {"obs": data.obs}, index=0), "data must be a tv.Trajectories"),
             (lambda: widgets.rod_pose({"bubbles": tv.make_env("moving_block")}, "bubbles", 0, 20, 0),
              r"worlds\['bubbles'\] must be a rod world .*got the moving_block world"),
             (lambda: widgets.rod_pose({"bubbles": rod}, "gelslim", 0, 20, 0), "sensor must be one of"),
             (lambda: widgets.aliasing_explorer(rod), "env"),
             (lambda: widgets.cartpole_trial_explorer(cartpole, results, trial=99), "trial"),
             (lambda: widgets.cartpole_trial_explorer(rod, results), "env"),
             (lambda: widgets.cartpole_trial_explorer(cartpole, {}), "results"),
             (lambda: widgets.controlled_trial(tv.make_env("moving_block"), block_model, (0, 0), (1, 1),
                                               controller="pid"), "controller")]
    for call, name in cases:
        with pytest.raises(ValueError, match=name):
            call()
