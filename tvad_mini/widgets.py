"""Interactive explorers (ipywidgets). Each explorer's callback is a plain function that tests
can call; the figures come from tvad_mini.viz."""
from __future__ import annotations

import io

import ipywidgets as W
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg

from . import aliasing, ideal, viz
from .arrays import as_array
from .analysis import NOISE_LEVELS, noise_sensitivity
from .envs import Env, make_env
from .data import Trajectories
from .envs.moving_block import MovingBlock
from .protocols import moving_block, rod
from .protocols.cartpole import check_world
from .settings import check_count
from .tracking import TRACKER, LatentTracker, TrackerConfig
from .trials import closed_loop


def drawn(png: bytes) -> bool:
    """Whether a PNG is a drawn figure: every pixel opaque, not all of one colour."""
    pixels = plt.imread(io.BytesIO(png)).reshape(-1, 4)
    return bool(np.all(pixels[:, 3] == 1.0) and np.any(pixels[:, :3] != pixels[0, :3]))


def figure_png(fig) -> bytes:
    """The figure as an opaque PNG (white behind everything), as JupyterLab's inline backend
    would show it (100 dpi, cropped tight), rendered on a plain Agg canvas of its own. In a
    kernel a render sometimes comes back fully transparent: it is rendered again, and a
    RuntimeError says so if that fails twice, so that a blank picture is never shown."""
    FigureCanvasAgg(fig)
    for _ in range(2):
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=100, bbox_inches="tight", facecolor="white", transparent=False)
        if drawn(buffer.getvalue()):
            return buffer.getvalue()
    raise RuntimeError("matplotlib rendered this figure blank twice")


class FigureView(W.VBox):
    """An explorer's figure: an Image widget whose PNG each redraw replaces in one message (never
    a cleared output waiting for the next, never a transparent pixel), above what the drawing
    printed."""

    def __init__(self):
        self.image, self.text = W.Image(format="png"), W.Output()
        super().__init__([self.image, self.text])

    def redraw(self, draw) -> None:
        """Show the figure draw() returns (and anything it prints, or the error a drawing raised)
        instead of the last one."""
        self.text.clear_output()
        with self.text:
            fig = draw()
            try:
                self.image.value = figure_png(fig)
            finally:
                plt.close(fig)


def non_empty(value, name: str, what: str) -> dict:
    """`value` checked: a dict with at least one entry, else a ValueError naming `name`."""
    if not isinstance(value, dict) or not value:
        raise ValueError(f"{name} must be a dict with at least one {what}, got {value!r}")
    return value


def show_aliasing(env: MovingBlock, x: int, y: int):
    """The state (x, y), the sensed window, its observation and every state aliased with it.
    Returns (figure, aliased states (m, 2))."""
    state = np.array([x, y])
    others = aliasing.aliased_with(env, state)
    return viz.plot_aliasing(env, state, others), others


def aliasing_explorer(env: MovingBlock) -> W.Widget:
    """Sliders for x and y; shows the grid, the window, the observation and its aliases."""
    if not (isinstance(env, Env) and env.discrete):
        raise ValueError(f"env must be a discrete world whose states can all be listed (the moving block), got {env!r}")
    x = W.IntSlider(0, 0, int(env.state_high[0]), description="x (column)")
    y = W.IntSlider(0, 0, int(env.state_high[1]), description="y (row)")
    view = FigureView()
    n_classes = len(aliasing.aliasing_classes(env.observe(env.all_states())))

    def draw():
        fig, others = show_aliasing(env, x.value, y.value)
        print(f"{len(others)} other state(s) look the same; the world has {n_classes} distinct observations")
        return fig

    for slider in (x, y):
        slider.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([W.HBox([x, y]), view])


def controlled_trial(env: MovingBlock, model, start, goal, q1: float = 1.0, q2: float = 1.0, r: float = 0.1,
                     controller: str = "lqr", steps: int = 10, seed: int = 0) -> dict:
    """One closed-loop trial from `start` to `goal` (states (2,)) with Q = diag(q1, q2), R = r I;
    returns tv.closed_loop's trajectory plus the final pose error under "error"."""
    ctrl = moving_block.controller(model, controller, r=r, Q=np.diag([q1, q2]))
    result = closed_loop(env, model, ctrl, np.atleast_2d(start), np.atleast_2d(goal), steps, seed=seed)
    return {**result.trajectory, "error": float(result.errors[0])}


def control_explorer(env: MovingBlock, model, start=(15, 5), goal=None) -> W.Widget:
    """Pick a start and a goal (default env.goal_state), tune Q and R, and step through the
    controlled trajectory."""
    goal = env.goal_state if goal is None else goal
    high = env.state_high
    sx, sy = W.IntSlider(start[0], 0, int(high[0]), description="start x"), W.IntSlider(start[1], 0, int(high[1]), description="start y")
    gx, gy = W.IntSlider(goal[0], 0, int(high[0]), description="goal x"), W.IntSlider(goal[1], 0, int(high[1]), description="goal y")
    opts = dict(min=-2, max=2, step=0.25, continuous_update=False)
    q1, q2 = W.FloatLogSlider(1.0, description="Q[0,0]", **opts), W.FloatLogSlider(1.0, description="Q[1,1]", **opts)
    r = W.FloatLogSlider(0.1, description="R = r I", **{**opts, "min": -3, "max": 1})
    which = W.ToggleButtons(options=["lqr", "mpc"], description="controller")
    step = W.IntSlider(0, 0, 10, description="step")
    for slider in (sx, sy, gx, gy):
        slider.continuous_update = False
    view, trial = FigureView(), {}

    def draw():
        fig = viz.plot_controlled_step(env, model, trial, step.value, (gx.value, gy.value))
        print(f"final pose error after 10 steps: {trial['error']:.0f} cells")
        return fig

    def rerun(_=None):
        view.text.clear_output()
        with view.text:
            print(f"running {which.value.upper()} for 10 steps ...")   # shown while the loop runs (about 1 s)
        trial.update(controlled_trial(env, model, (sx.value, sy.value), (gx.value, gy.value), q1.value, q2.value,
                                      r.value, which.value))
        view.redraw(draw)

    for w in (sx, sy, gx, gy, q1, q2, r, which):
        w.observe(rerun, "value")
    step.observe(lambda _: view.redraw(draw), "value")
    rerun()
    return W.VBox([W.HBox([sx, sy, gx, gy]), W.HBox([q1, q2, r]), W.HBox([which, step]), view])


def tracked_trajectory(model, data, index: int, tracker: TrackerConfig = TRACKER) -> dict:
    """Track trajectory `index` of `data` with a LatentTracker (configured by `tracker`) and
    record, per time t: candidates (T+1, K, n_z), chosen latents (T+1, n_z), and the decoded
    prediction of x_{t+1} from the chosen latent and u_t, (T, *obs_shape)."""
    if not isinstance(data, Trajectories):
        raise ValueError(f"data must be a tv.Trajectories (tv.collect or tv.recipe_data), got {type(data).__name__}")
    check_count("index", index, minimum=0)
    if index >= data.n_traj:
        raise ValueError(f"index must be below the number of trajectories, {data.n_traj}, got {index}")
    tracker = LatentTracker(model, tracker)
    obs, actions = data.obs[index:index + 1], data.actions[index:index + 1]
    chosen, candidates = [tracker.reset(obs[:, 0])], [tracker.candidates]
    for t in range(data.horizon):
        chosen.append(tracker.update(actions[:, t], obs[:, t + 1]))
        candidates.append(tracker.candidates)
    chosen = torch.cat(chosen)
    with torch.no_grad():
        predicted = model.decode(model.dynamics(chosen[:-1], torch.as_tensor(actions[0], dtype=torch.float32)))
    return {"states": data.states[index], "obs": obs[0], "actions": actions[0], "chosen": chosen.numpy(),
            "candidates": torch.cat(candidates).numpy(), "predicted": predicted.numpy()}


def tracking_explorer(env: MovingBlock, model, data, index: int = 0) -> W.Widget:
    """A time slider stepping through one tracked trajectory of `data`."""
    track = tracked_trajectory(model, data, index)
    t = W.IntSlider(0, 0, data.horizon, description="time t")
    view = FigureView()
    draw = lambda: viz.plot_tracking_step(env, model, track, t.value)  # noqa: E731
    t.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([t, view])


def noise_explorer(models: dict, n_entries: int = 300, seed: int = 0) -> W.Widget:
    """A noise-level slider showing inferred against true latents of AD and VAD. Every level's
    search runs once, when the explorer is made; the slider only redraws."""
    non_empty(models, "models", "decoder-only model ({kind: model})")
    check_count("n_entries", n_entries)
    result = noise_sensitivity(models, levels=NOISE_LEVELS, n_entries=n_entries, seed=seed)
    level = W.SelectionSlider(options=list(NOISE_LEVELS), value=0.1, description="noise", continuous_update=False)
    view = FigureView()
    draw = lambda: viz.plot_noise_inference(result, NOISE_LEVELS.index(level.value))  # noqa: E731
    level.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([level, view])


def rod_world(worlds: dict, sensor: str):
    """worlds[sensor], checked: a rod world (make_env('rod', sensor=...)); else a ValueError."""
    non_empty(worlds, "worlds", "rod world ({sensor: make_env('rod', sensor=...)})")
    if sensor not in worlds:
        raise ValueError(f"sensor must be one of the worlds' keys {list(worlds)}, got {sensor!r}")
    rod.check_world(worlds[sensor], f"worlds[{sensor!r}]")
    return worlds[sensor]


def rod_pose(worlds: dict, sensor: str, x: float, y: float, theta: float):
    """The rod scene at (x, y, theta) with the poses that share its imprint outlined, and both
    fingers' imprints. Returns (figure, sharing poses (m, 3))."""
    env, state = rod_world(worlds, sensor), np.array([x, y, theta])
    others = aliasing.sharing_poses(env, state)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3.6), width_ratios=(1.3, 1, 1))
    env.draw(state, ax=axes[0], others=others)
    viz.draw_imprints(env.observe(state[None])[0], axes=axes[1:])
    fig.tight_layout()
    return fig, others


def rod_pose_explorer(worlds: dict) -> W.Widget:
    """Sliders for the pad's pose in the rod frame and a sensor toggle: the scene, both
    imprints, and how many poses along the scan lines share them. worlds: {sensor: env}."""
    non_empty(worlds, "worlds", "rod world ({sensor: make_env('rod', sensor=...)})")
    low, high = next(iter(worlds.values())).state_low, next(iter(worlds.values())).state_high
    opts = {"continuous_update": False}
    x = W.FloatSlider(0.0, min=low[0], max=high[0], step=0.5, description="x [mm]", **opts)
    y = W.FloatSlider(10.0, min=low[1], max=high[1], step=0.5, description="y [mm]", **opts)
    theta = W.FloatSlider(0.0, min=round(low[2], 2), max=round(high[2], 2), step=0.01, description="theta [rad]", **opts)
    sensor = W.ToggleButtons(options=list(worlds), description="sensor")
    view = FigureView()

    def draw():
        fig, others = rod_pose(worlds, sensor.value, x.value, y.value, theta.value)
        print(f"{len(others)} other pose(s) on the three scan lines through this one leave the same imprint "
              f"(max-abs difference below {aliasing.ALIAS_EPS})")
        return fig

    for control in (x, y, theta, sensor):
        control.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([W.HBox([x, y, theta]), sensor, view])


def rod_trial(models: dict, sensor: str, diameter: float, start, steps: int = 20, r: float = 0.1) -> dict:
    """One LQR trial of the `sensor`'s model on a rod of `diameter` mm from `start` (3,) to the
    goal pose; tv.closed_loop's trajectory plus "error" (final pose error, mm) and "env"."""
    env = make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
    trial = rod.lqr_trials(env, models[sensor], steps=steps, r=r, starts=np.atleast_2d(start))
    return {**trial.trajectory, "error": float(trial.errors[0]), "env": env}


def rod_control_explorer(models: dict, start=(-12.0, 5.0, 0.6)) -> W.Widget:
    """Pick a start pose, the sensor and the rod's diameter; one model per sensor drives the
    pad to the goal pose by LQR, and the figure shows the path and the final imprint against
    the goal's. models: {sensor: model trained on the 20 mm rod}."""
    non_empty(models, "models", "rod model ({sensor: model})")
    start = as_array(start, "start", (3,))
    opts = {"continuous_update": False}
    x = W.FloatSlider(start[0], min=-20, max=20, step=0.5, description="start x", **opts)
    y = W.FloatSlider(start[1], min=-20, max=50, step=0.5, description="start y", **opts)
    theta = W.FloatSlider(start[2], min=-1.57, max=1.57, step=0.01, description="start theta", **opts)
    sensor = W.ToggleButtons(options=list(models), description="sensor")
    diameter = W.ToggleButtons(options=[("15 mm", 15.0), ("20 mm (train)", 20.0), ("30 mm", 30.0)], value=20.0,
                               description="rod")
    view = FigureView()

    def draw():
        trial = rod_trial(models, sensor.value, diameter.value, (x.value, y.value, theta.value))
        env = trial["env"]
        print(f"final pose error after 20 steps: {trial['error']:.1f} mm")
        fig, axes = plt.subplots(1, 5, figsize=(15, 4.2), width_ratios=(2, 1, 1, 1, 1))
        viz.plot_rod_trial(env, trial, ax=axes[0], title=f"{sensor.value}, {diameter.value:g} mm rod")
        axes[0].legend(fontsize=9, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
        viz.draw_imprints(trial["obs"][0, -1], axes=axes[1:3], title="final ")
        viz.draw_imprints(env.observe(env.goal_state[None])[0], axes=axes[3:], title="goal ")
        fig.tight_layout()
        return fig

    for control in (x, y, theta, sensor, diameter):
        control.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([W.HBox([x, y, theta]), W.HBox([sensor, diameter]), view])


def cartpole_trial_explorer(env, results: dict, trial: int = 0) -> W.Widget:
    """A slider over the steps of one cartpole trial (1 to the steps it survived) and a toggle
    between methods: the scene, the imprints and the pole angle at each step. results: {method
    name: the cartpole's Trials}."""
    check_world(env)
    non_empty(results, "results", "cartpole Trials ({method: tv.cartpole_trials(...)})")
    check_count("trial", trial, minimum=0)
    if any(trial >= len(result.steps) for result in results.values()):
        raise ValueError(f"trial must be below the number of trials, {min(len(r.steps) for r in results.values())}, "
                         f"got {trial}")
    method = W.ToggleButtons(options=list(results), description="low level")
    t = W.IntSlider(1, min=1, max=max(int(results[method.value].steps[trial]), 1), description="step",
                    continuous_update=False)
    view = FigureView()

    def draw():
        result, index = results[method.value], t.value - 1
        print(f"step {t.value}: the pose in the hand {viz.pose_text(result.trajectory['poses'][trial, index])} "
              f"(goal {viz.pose_text(env.goal_state)}); pole angle {result.trajectory['tilts'][trial, index]:+.3f} rad")
        return viz.plot_cartpole_frame(env, result, trial, index)

    def new_method(_):
        step = t.value
        t.max = max(int(results[method.value].steps[trial]), 1)
        if t.value == step:             # else the slider's own observer has redrawn already
            view.redraw(draw)

    method.observe(new_method, "value")
    t.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([method, t, view])


def placed_guesses(env, model, encoder, trials, trial: int) -> dict:
    """Along trial `trial` of `model`'s closed loop (tv.closed_loop's Trials), where the model's
    tracker candidates and the `encoder` model's latent of the same imprints lie, each placed at
    the reference state whose imprint is nearest its decoding: {label: (T+1, k, ds)}."""
    states, obs = trials.trajectory["states"][trial], trials.trajectory["obs"][trial]
    with torch.no_grad():
        candidates = trials.trajectory["candidates"][trial]                                          # (T+1, K, n_z)
        candidates = model.decode(torch.as_tensor(candidates.reshape(-1, candidates.shape[-1]))).numpy()
        candidates = candidates.reshape(len(states), -1, *candidates.shape[1:])                       # (T+1, K, *obs)
        encoded = encoder.decode(encoder.embed(torch.as_tensor(obs))).numpy()                        # (T+1, *obs)
    placed = np.stack([ideal.nearest_candidates(env, np.concatenate([c, e[None]]), s)     # one reference per step
                       for c, e, s in zip(candidates, encoded, states)])                     # (T+1, K + 1, ds)
    return {f"{model.kind.upper()} tracker's candidates": placed[:, :-1], f"{encoder.kind.upper()}'s latent": placed[:, -1:]}


def belief_explorer(env, model, encoder, trials, trial: int = 0) -> W.Widget:
    """A slider over the steps of one closed-loop trial of the decoder-only `model` (trials: its
    tv.closed_loop Trials): the scene with the poses that share the imprint, and along the rod
    what was believed up to that step: the perfect encoder's class, the perfect filter's set
    (told the same actions), the model's tracker candidates and the `encoder` model's latent."""
    check_count("trial", trial, minimum=0)
    if "candidates" not in trials.trajectory or trial >= len(trials.errors):
        raise ValueError(f"trials must be tv.closed_loop's Trials of the model, trial below {len(trials.errors)}; "
                         f"got trial {trial}")
    states = trials.trajectory["states"][trial]
    beliefs = {label: sets[0] for label, sets in zip(
        ("perfect encoder's class", "perfect filter's set"),
        ideal.beliefs_along(env, states[None], trials.trajectory["actions"][trial:trial + 1]).values())}
    guesses = placed_guesses(env, model, encoder, trials, trial)
    t = W.IntSlider(0, min=0, max=len(states) - 1, description="step", continuous_update=False)
    view = FigureView()

    def draw():
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), width_ratios=(0.8, 1.6))
        members = beliefs["perfect encoder's class"][t.value]
        env.draw(states[t.value], ax=axes[0], others=members[np.isfinite(members[:, 0])])
        viz.plot_beliefs_along(env, states, beliefs, guesses, upto=t.value, ax=axes[1],
                               title="along the rod: y [mm] believed at each step")
        fig.tight_layout()
        return fig

    t.observe(lambda _: view.redraw(draw), "value")
    view.redraw(draw)
    return W.VBox([t, view])
