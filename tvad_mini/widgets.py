"""Interactive explorers. Each widget's callback is a plain function tests can call."""
from __future__ import annotations

import ipywidgets as W
from IPython.display import display
import matplotlib.pyplot as plt
import numpy as np

from . import aliasing, viz
from .envs.moving_block import MovingBlock


def aliased_with(env: MovingBlock, state) -> np.ndarray:
    """Every other state of `env` whose observation equals that of `state`, (m, 2)."""
    states = env.all_states()
    same = np.all(env.observe(states) == env.observe(np.atleast_2d(state)), axis=(1, 2))
    same &= np.any(states != np.asarray(state), axis=1)
    return states[same]


def show_aliasing(env: MovingBlock, x: int, y: int):
    """Draw the state (x, y), the sensed window, its observation and every state aliased with it.
    Returns (figure, aliased states (m, 2))."""
    state = np.array([x, y])
    others = aliased_with(env, state)
    fig, (left, right) = plt.subplots(1, 2, figsize=(7, 3.4), width_ratios=(1, 1.2))
    viz.draw_block_world(env, state, ax=left, others=others)
    viz.draw_observation(env.observe(state[None])[0], ax=right,
                         title=f"observation: shared by {len(others) + 1} state(s)")
    fig.tight_layout()
    return fig, others


def aliasing_explorer(env: MovingBlock) -> W.Widget:
    """Sliders for x and y; shows the grid, the window, the observation and its aliases."""
    x = W.IntSlider(0, 0, int(env.state_high[0]), description="x (column)")
    y = W.IntSlider(0, 0, int(env.state_high[1]), description="y (row)")
    out = W.Output()
    n_classes = len(aliasing.aliasing_classes(env.observe(env.all_states())))

    def redraw(_=None):
        with out:
            out.clear_output(wait=True)
            fig, others = show_aliasing(env, x.value, y.value)
            display(fig)
            plt.close(fig)
            print(f"{len(others)} other state(s) look the same; the world has {n_classes} distinct observations")

    x.observe(redraw, "value")
    y.observe(redraw, "value")
    redraw()
    return W.VBox([W.HBox([x, y]), out])


def controlled_trial(env: MovingBlock, model, start, goal, q1: float = 1.0, q2: float = 1.0, r: float = 0.1,
                     controller: str = "lqr", steps: int = 10, seed: int = 0) -> dict:
    """One closed-loop trial from `start` to `goal` (states (2,)) with Q = diag(q1, q2), R = r I;
    returns tv.closed_loop's trajectory plus the final pose error under "error"."""
    from .closed_loop import closed_loop
    from .control import LQR, MPC
    Q = np.diag([q1, q2])
    ctrl = LQR(model, Q=Q, r=r) if controller == "lqr" else MPC(model, horizon=10, Q=Q, r=r)
    result = closed_loop(env, model, ctrl, np.atleast_2d(start), np.atleast_2d(goal), steps, seed=seed)
    return {**result.trajectory, "error": float(result.errors[0])}


def show_controlled_step(env: MovingBlock, model, trial: dict, step: int, goal):
    """The world and the latent space at `step` of a trial from `controlled_trial`: the block,
    the goal (green outline), the tracker's candidates (grey), the chosen latent (orange) and
    the goal latent (green star). Returns the figure."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.6))
    viz.draw_block_world(env, trial["states"][0, step], ax=left, title=f"step {step}: {tuple(trial['states'][0, step])}")
    left.add_patch(plt.Rectangle(np.asarray(goal, dtype=float), env.block_width, env.block_height, fill=False,
                                 ec="tab:green", lw=2))
    if getattr(model, "decoder_only", False):
        cloud = model.codebook.mean.detach().numpy()
        right.scatter(cloud[:, 0], cloud[:, 1], s=1, c="0.85")
    right.scatter(*trial["candidates"][0, step].T, s=10, c="0.4", label="candidates")
    right.plot(*trial["latents"][0, :step + 1].T, "o-", c="tab:orange", ms=4, label="chosen latent")
    right.plot(*trial["goal_latents"][0], "*", c="tab:green", ms=14, label="goal latent")
    right.set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    right.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def control_explorer(env: MovingBlock, model, start=(15, 5), goal=(5, 0)) -> W.Widget:
    """Pick a start and a goal, tune Q and R, and step through the controlled trajectory."""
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
    out, trial = W.Output(), {}

    def rerun(_=None):
        trial.update(controlled_trial(env, model, (sx.value, sy.value), (gx.value, gy.value), q1.value, q2.value,
                                      r.value, which.value))
        redraw()

    def redraw(_=None):
        with out:
            out.clear_output(wait=True)
            fig = show_controlled_step(env, model, trial, step.value, (gx.value, gy.value))
            display(fig)
            plt.close(fig)
            print(f"final pose error after 10 steps: {trial['error']:.0f} cells")

    for w in (sx, sy, gx, gy, q1, q2, r, which):
        w.observe(rerun, "value")
    step.observe(redraw, "value")
    rerun()
    return W.VBox([W.HBox([sx, sy, gx, gy]), W.HBox([q1, q2, r]), W.HBox([which, step]), out])


def tracked_trajectory(model, data, index: int, n_candidates: int = 64, seed: int = 0) -> dict:
    """Track trajectory `index` of `data` with a LatentTracker and record, per time t:
    candidates (T+1, K, n_z), chosen latents (T+1, n_z), and the decoded prediction of x_{t+1}
    from the chosen latent and u_t, (T, *obs_shape)."""
    import torch

    from .inference import LatentTracker
    tracker = LatentTracker(model, n_candidates=n_candidates, seed=seed)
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


def show_tracking_step(env: MovingBlock, model, track: dict, t: int):
    """The true state at time t, the latent space with the tracker's candidates and its choice, and
    the decoded prediction of the next observation against the truth. Returns the figure."""
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.3), width_ratios=(1, 1.2, 1, 1))
    viz.draw_block_world(env, track["states"][t], ax=axes[0], title=f"t = {t}: state {tuple(track['states'][t])}")
    if getattr(model, "decoder_only", False):
        cloud = model.codebook.mean.detach().numpy()
        axes[1].scatter(cloud[:, 0], cloud[:, 1], s=1, c="0.85")
    axes[1].scatter(*track["candidates"][t].T, s=10, c="0.35", label="candidates")
    axes[1].plot(*track["chosen"][t], "o", c="tab:orange", ms=9, label="chosen")
    axes[1].set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    axes[1].legend(fontsize=7)
    if t < len(track["predicted"]):
        u = tuple(int(v) for v in track["actions"][t])
        viz.draw_observation(track["predicted"][t], ax=axes[2], title=f"predicted x(t+1) after u = {u}", cmap="Oranges")
        viz.draw_observation(track["obs"][t + 1], ax=axes[3], title="true x(t+1)")
    else:
        for ax in axes[2:]:
            ax.axis("off")
    fig.tight_layout()
    return fig


def tracking_explorer(env: MovingBlock, model, data, index: int = 0) -> W.Widget:
    """A time slider stepping through one tracked trajectory of `data`."""
    track = tracked_trajectory(model, data, index)
    t = W.IntSlider(0, 0, data.horizon, description="time t")
    out = W.Output()

    def redraw(_=None):
        with out:
            out.clear_output(wait=True)
            fig = show_tracking_step(env, model, track, t.value)
            display(fig)
            plt.close(fig)

    t.observe(redraw, "value")
    redraw()
    return W.VBox([t, out])


def show_noise_inference(models: dict, level: float, n_entries: int = 300, seed: int = 0):
    """For each decoder-only model: codebook latents z_gth (black) and the latents the search
    infers from z_gth + level * dispersion noise (red). Returns (figure, noise_sensitivity result)."""
    from .analysis import noise_sensitivity
    result = noise_sensitivity(models, levels=[level], n_entries=n_entries, seed=seed)
    fig, axes = plt.subplots(1, len(models), figsize=(4.2 * len(models), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], models):
        scores = result[kind]
        ax.scatter(*scores["_z_gth"].T, s=6, c="k", label="true")
        ax.scatter(*scores["_inferred"][0].T, s=6, c="tab:red", alpha=0.6, label="inferred")
        ax.set(title=f"{kind.upper()}: latent error {scores['latent'][0]:.3f}", xlabel="$z_1$", ylabel="$z_2$")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig, result


def noise_explorer(models: dict) -> W.Widget:
    """A noise-level slider showing inferred against true latents of AD and VAD."""
    level = W.SelectionSlider(options=[0.001, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5], value=0.1, description="noise",
                              continuous_update=False)
    out = W.Output()

    def redraw(_=None):
        with out:
            out.clear_output(wait=True)
            fig, _ = show_noise_inference(models, level.value)
            display(fig)
            plt.close(fig)

    level.observe(redraw, "value")
    redraw()
    return W.VBox([level, out])
