"""Plots of worlds, observations and aliasing figures (matplotlib)."""
from __future__ import annotations

import warnings

import matplotlib.pyplot as plt
import numpy as np
import pymunk.matplotlib_util
from matplotlib.patches import Polygon, Rectangle

from .envs.cartpole import TactileCartpole
from .envs.moving_block import MovingBlock
from .envs.rod import RodGrasp


def _axes(ax):
    return plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax


def cells(state) -> str:
    """A state as plain numbers for titles: (11, 4), not (np.int64(11), np.int64(4))."""
    return "(" + ", ".join(f"{v:g}" for v in np.ravel(state).astype(float)) + ")"


def draw_block_world(env: MovingBlock, state, ax=None, others=(), title: str | None = None):
    """The full 20x20 grid with the block at `state` (x, y), the sensed window outlined in blue
    and, hatched, any `others` states (e.g. the states aliased with this one)."""
    ax = _axes(ax)
    ax.imshow(env.render(np.atleast_2d(state))[0], cmap="Oranges", vmin=0, vmax=1.6,
              extent=(0, env.grid, env.grid, 0))
    for other in np.atleast_2d(np.asarray(others, dtype=float).reshape(-1, 2)):
        ax.add_patch(Rectangle(other, env.block_width, env.block_height, fill=False,
                               ec="0.35", ls="--", lw=0.8))
    (r0, r1), (c0, c1) = env.window_rows, env.window_cols
    ax.add_patch(Rectangle((c0, r0), c1 - c0, r1 - r0, fill=False, ec="tab:blue", lw=2))
    ax.set(xticks=range(0, env.grid + 1, 5), yticks=range(0, env.grid + 1, 5),
           title=title if title is not None else f"state {cells(state)}")
    return ax


def draw_observation(obs, ax=None, title: str = "observation", cmap="Blues"):
    """An observation mask (8, 12), or decoded probabilities, as an image with values in [0, 1]."""
    ax = _axes(ax)
    ax.imshow(np.asarray(obs), cmap=cmap, vmin=0, vmax=1)
    ax.set(xticks=[], yticks=[], title=title)
    return ax


def plot_encoder_floor(floors, ax=None):
    """The encoder floor (per-pixel MSE) against the history length 1..k."""
    ax = _axes(ax)
    floors = np.asarray(floors)
    ax.plot(np.arange(1, len(floors) + 1), floors, "o-")
    ax.set(xlabel="history length k (observations and actions seen)",
           ylabel="smallest possible 1-step MSE", title="encoder floor", xticks=range(1, len(floors) + 1))
    return ax


def plot_diverging_pair(env: MovingBlock, pair, action):
    """Two aliased states, their identical observation and their different observations after
    the same action (the paper's Fig. 4). Returns the figure."""
    pair, action = np.asarray(pair), np.asarray(action, dtype=float)
    after = env.step(pair, np.stack([action, action]))
    fig, axes = plt.subplots(2, 3, figsize=(9, 6))
    for row, (s, s_next) in enumerate(zip(pair, after)):
        draw_block_world(env, s, ax=axes[row, 0], title=f"s{row + 1} = {cells(s)}")
        draw_observation(env.observe(s[None])[0], ax=axes[row, 1], title=f"x{row + 1}: the same imprint")
        draw_observation(env.observe(s_next[None])[0], ax=axes[row, 2],
                         title=f"after u = {cells(action)}: different")
    fig.tight_layout()
    return fig


def state_colours(states, env: MovingBlock) -> np.ndarray:
    """An RGB colour per state (n, 2) -> (n, 3): red grows with x, blue with y."""
    s = np.asarray(states, dtype=float) / env.state_high
    return np.stack([s[:, 0], 0.35 * np.ones(len(s)), s[:, 1]], axis=1)


def plot_latent_space(latents, states, env: MovingBlock, ax=None, title: str = "latent space", **scatter):
    """Latents (n, 2) coloured by their true states (n, 2): red = x, blue = y (draw_colour_key)."""
    ax = _axes(ax)
    latents = np.asarray(latents)
    ax.scatter(latents[:, 0], latents[:, 1], c=state_colours(states, env), s=scatter.pop("s", 6), **scatter)
    ax.set(title=title, xlabel="$z_1$", ylabel="$z_2$")
    return ax


def draw_colour_key(env: MovingBlock, ax=None):
    """The colour of every state (x, y) as plot_latent_space uses it: the key of those plots."""
    ax = _axes(ax)
    states = env.all_states()
    key = np.zeros((int(env.state_high[1]) + 1, int(env.state_high[0]) + 1, 3))
    key[states[:, 1], states[:, 0]] = state_colours(states, env)
    ax.imshow(key, origin="upper")
    ax.set(title="colour key: the true state", xlabel="x (column)", ylabel="y (row)")
    return ax


def plot_controlled_trajectory(env: MovingBlock, trajectory: dict, trial: int = 0, goal=None, ax=None, title: str = ""):
    """The block's path (x, y) in one closed-loop trial, from `trajectory` of tv.closed_loop."""
    ax = _axes(ax)
    path = trajectory["states"][trial]
    ax.plot(path[:, 0], path[:, 1], "o-", color="tab:orange", ms=4, label="block (x, y)")
    ax.plot(*path[0], "s", color="0.3", label="start")
    if goal is not None:
        ax.plot(*np.asarray(goal), "*", color="tab:green", ms=14, label="goal")
    ax.plot(*path[-1], "o", color="tab:red", ms=7, mfc="none", label="end")
    ax.set(xlim=(-0.5, env.state_high[0] + 0.5), ylim=(env.state_high[1] + 0.5, -0.5), xlabel="x", ylabel="y",
           title=title, aspect="equal")
    return ax


def plot_aliasing(env: MovingBlock, state, others):
    """The state, the sensed window, its observation and the `others` states aliased with it."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(7, 3.4), width_ratios=(1, 1.2))
    draw_block_world(env, state, ax=left, others=others)
    draw_observation(env.observe(np.atleast_2d(state))[0], ax=right,
                     title=f"observation: shared by {len(others) + 1} state(s)")
    fig.tight_layout()
    return fig


def scatter_codebook(ax, model) -> None:
    """A decoder-only model's codebook latents as a light grey cloud (nothing for encoders)."""
    if getattr(model, "decoder_only", False):
        cloud = model.codebook.mean.detach().numpy()
        ax.scatter(cloud[:, 0], cloud[:, 1], s=1, c="0.85", label="codebook")


def plot_controlled_step(env: MovingBlock, model, trial: dict, step: int, goal):
    """The world and the latent space at `step` of a closed-loop trial (widgets.controlled_trial):
    the block, the goal (green outline), the tracker's candidates (grey), the chosen latents
    so far (orange) and the goal latent (green star). Returns the figure."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(8, 3.6))
    draw_block_world(env, trial["states"][0, step], ax=left, title=f"step {step}: {cells(trial['states'][0, step])}")
    left.add_patch(Rectangle(np.asarray(goal, dtype=float), env.block_width, env.block_height, fill=False,
                             ec="tab:green", lw=2))
    scatter_codebook(right, model)
    right.scatter(*trial["candidates"][0, step].T, s=10, c="0.4", label="candidates")
    right.plot(*trial["latents"][0, :step + 1].T, "o-", c="tab:orange", ms=4, label="chosen latent")
    right.plot(*trial["goal_latents"][0], "*", c="tab:green", ms=14, label="goal latent")
    right.set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    right.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_tracking_step(env: MovingBlock, model, track: dict, t: int):
    """The true state at time t, the latent space with the tracker's candidates and its choice,
    and the decoded prediction of the next observation against the truth (widgets.tracked_trajectory).
    Returns the figure."""
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.3), width_ratios=(1, 1.2, 1, 1))
    draw_block_world(env, track["states"][t], ax=axes[0], title=f"t = {t}: state {cells(track['states'][t])}")
    scatter_codebook(axes[1], model)
    axes[1].scatter(*track["candidates"][t].T, s=10, c="0.35", label="candidates")
    axes[1].plot(*track["chosen"][t], "o", c="tab:orange", ms=9, label="chosen")
    axes[1].set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    axes[1].legend(fontsize=7)
    if t < len(track["predicted"]):
        draw_observation(track["predicted"][t], ax=axes[2], title=f"predicted x(t+1) after u = {cells(track['actions'][t])}",
                         cmap="Oranges")
        draw_observation(track["obs"][t + 1], ax=axes[3], title="true x(t+1)")
    else:
        for ax in axes[2:]:
            ax.axis("off")
    fig.tight_layout()
    return fig


def plot_noise_inference(result: dict, level_index: int = 0):
    """For each model of a noise_sensitivity result: the codebook latents z_gth (black) and the
    latents the search inferred from noisy starts at one level (red). Returns the figure."""
    kinds = [k for k in result if isinstance(result[k], dict) and "_z_gth" in result[k]]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds), 3.6), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        scores = result[kind]
        ax.scatter(*scores["_z_gth"].T, s=6, c="k", label="true")
        ax.scatter(*scores["_inferred"][level_index].T, s=6, c="tab:red", alpha=0.6, label="inferred")
        ax.set(title=f"{kind.upper()}: latent error {scores['latent'][level_index]:.3f}", xlabel="$z_1$", ylabel="$z_2$")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


# The rod world

def pad_outline(env: RodGrasp, state) -> np.ndarray:
    """The corners of the pad at `state` (3,) in the rod frame, (4, 2) mm."""
    _, gripper, _ = env.scene(state)
    return np.array([gripper.local_to_world(v) for v in next(iter(gripper.shapes)).get_vertices()])


def draw_space(space, ax) -> None:
    """Draw a pymunk Space with pymunk's own DrawOptions (pymunk 7.4 marks it deprecated; it
    works, and pymunk is pinned)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "matplotlib_util.DrawOptions is deprecated", DeprecationWarning)
        options = pymunk.matplotlib_util.DrawOptions(ax)
    space.debug_draw(options)


def draw_rod_scene(env: RodGrasp, state, ax=None, title: str | None = None, path=None, others=()):
    """The pymunk scene at `state` (x, y, theta) drawn by pymunk's own DrawOptions: the rod
    (static capsule) and the gripper's pads (kinematic), in the rod frame (mm); `path`
    (m, 3) optionally traces the pad centre's earlier poses, and `others` (m, 3) marks other
    pad poses (e.g. those that leave the same imprint): their centres, and the outlines of the
    first and the last."""
    ax = _axes(ax)
    space, gripper, _ = env.scene(state)
    draw_space(space, ax)
    others = np.asarray(others, dtype=float).reshape(-1, 3)
    if len(others):
        ax.plot(others[:, 0], others[:, 1], ".", c="k", ms=2, label="same imprint")
        for other in others[[0, -1]]:
            ax.add_patch(Polygon(pad_outline(env, other), fill=False, ec="k", ls=":", lw=0.8))
    if path is not None:
        path = np.asarray(path)
        ax.plot(path[:, 0], path[:, 1], ".-", c="tab:red", lw=1, ms=3, label="pad centre")
    tip = gripper.local_to_world((0, env.sensor.size[1] / 2))
    ax.annotate("", xy=tip, xytext=gripper.position, arrowprops={"arrowstyle": "->", "color": "tab:blue"})
    ax.set(xlim=(-50, 50), ylim=(-75, 85), aspect="equal", xlabel="x [mm]", ylabel="y [mm] (along the rod)",
           title=title if title is not None else f"pose ({state[0]:.1f} mm, {state[1]:.1f} mm, {state[2]:.2f} rad)")
    return ax


def draw_imprints(obs, axes=None, title: str = ""):
    """Both fingers' imprints (2, rows, cols), side by side; returns the two axes."""
    if axes is None:
        axes = plt.subplots(1, 2, figsize=(4.4, 2.6))[1]
    for ax, channel, finger in zip(axes, np.asarray(obs), ("left", "right")):
        ax.imshow(channel, cmap="magma", vmin=0, vmax=1)
        ax.set(xticks=[], yticks=[], title=f"{title}{finger} finger".strip())
    return axes


def plot_rod_trial(env: RodGrasp, trajectory: dict, trial: int = 0, ax=None, title: str = ""):
    """One closed-loop rod trial: the scene at its final pose, the pad centre's path and the
    goal pose (dashed)."""
    ax = _axes(ax)
    states = trajectory["states"][trial]
    draw_rod_scene(env, states[-1], ax=ax, path=states, title=title)
    ax.add_patch(Polygon(pad_outline(env, env.goal_state), fill=False, ls="--", ec="tab:green", lw=1.2,
                         label="goal pose"))
    ax.legend(fontsize=7, loc="lower right")
    return ax


def draw_cartpole(env: TactileCartpole, cart: float = 0.0, tilt: float = 0.0, state=None, ax=None, title=None):
    """The cartpole's pymunk scene (world frame, mm): the cart on its rail at `cart` mm, the
    pole tilted by `tilt` rad, the gripper's pads at the relative pose `state` (default the goal)."""
    ax = _axes(ax)
    trial = env.trial(0)
    trial.place(cart, tilt, env.goal_state if state is None else state)
    draw_space(trial.space, ax)
    ax.set(xlim=(cart - 110, cart + 110), ylim=(-10, 190), aspect="equal", xlabel="x [mm]", ylabel="height [mm]",
           title=title if title is not None else f"cart {cart:.1f} mm, pole {tilt:+.3f} rad")
    return ax


def plot_cartpole_frame(env: TactileCartpole, result, trial: int, t: int):
    """Step t of one trial of a CartpoleResult: the scene after the perturbation, both
    imprints, and the pole angle and pose over the whole trial with step t marked."""
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4), width_ratios=(1.2, 0.8, 0.8, 1.6))
    pose = np.clip(result.poses[trial, t], env.state_low, env.state_high)
    draw_cartpole(env, result.carts[trial, t], result.tilts[trial, t], pose, ax=axes[0],
                  title=f"step {t + 1}: after the perturbation")
    draw_imprints(env.observe(pose[None])[0], axes=axes[1:3])
    ax = axes[3]
    steps = np.arange(1, result.poses.shape[1] + 1)
    ax.plot(steps, result.tilts[trial], label="pole angle after the perturbation [rad]")
    ax.plot(steps, result.angles[trial], label="|pole angle| after the step [rad]")
    twin = ax.twinx()
    twin.plot(steps, result.poses[trial, :, 1] - env.goal_state[1], c="tab:green", lw=0.8, label="y - goal y [mm]")
    twin.set_ylabel("y - goal y [mm]", color="tab:green")
    ax.axvline(t + 1, c="k", lw=0.8)
    ended = result.reasons[trial] or "reached the cap"
    ax.set(xlabel="step", title=f"trial {trial}: {result.steps[trial]} steps survived ({ended})",
           xlim=(0, result.steps[trial] + 2))
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def plot_survival(results: dict, ax=None, title: str = ""):
    """Survival curves: per method the fraction of trials alive against steps, its mean steps
    in the legend. results: {name: CartpoleResult}."""
    ax = _axes(ax)
    widths = np.linspace(5, 1, len(results))          # thick first, so that curves that coincide stay visible
    for (name, result), width in zip(results.items(), widths):
        steps = np.arange(result.poses.shape[1] + 1)
        ax.step(steps, [result.alive(t) for t in steps], where="post", lw=width,
                label=f"{name} (mean {result.steps.mean():.1f})")
    ax.set(xlabel="steps", ylabel="fraction of trials alive", ylim=(-0.03, 1.03), title=title)
    ax.legend(fontsize=7)
    return ax
