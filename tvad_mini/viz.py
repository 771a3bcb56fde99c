"""Plots of worlds, observations and aliasing figures (matplotlib)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon, Rectangle

from .envs.cartpole import TactileCartpole
from .envs.moving_block import MovingBlock
from .envs.rod import RodGrasp


def _axes(ax):
    return plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax


def cells(state) -> str:
    """A state as plain numbers for titles: (11, 4), not (np.int64(11), np.int64(4))."""
    return "(" + ", ".join(f"{v:g}" for v in np.ravel(state).astype(float)) + ")"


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
        env.draw(s, ax=axes[row, 0], title=f"s{row + 1} = {cells(s)}")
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
    env.draw(state, ax=left, others=others)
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
    env.draw(trial["states"][0, step], ax=left, title=f"step {step}: {cells(trial['states'][0, step])}")
    left.add_patch(Rectangle(np.asarray(goal, dtype=float), env.block_width, env.block_height, fill=False,
                             ec="tab:green", lw=2))
    scatter_codebook(right, model)
    right.scatter(*trial["candidates"][0, step].T, s=10, c="0.4", label="candidates")
    right.plot(*trial["latents"][0, :step + 1].T, "o-", c="tab:orange", ms=4, label="chosen latent")
    right.plot(*trial["goal_latents"][0], "*", c="tab:green", ms=14, label="goal latent")
    right.set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    right.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def plot_tracking_step(env: MovingBlock, model, track: dict, t: int):
    """The true state at time t, the latent space with the tracker's candidates and its choice,
    and the decoded prediction of the next observation against the truth (widgets.tracked_trajectory).
    Returns the figure."""
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.3), width_ratios=(1, 1.2, 1, 1))
    env.draw(track["states"][t], ax=axes[0], title=f"t = {t}: state {cells(track['states'][t])}")
    scatter_codebook(axes[1], model)
    axes[1].scatter(*track["candidates"][t].T, s=10, c="0.35", label="candidates")
    axes[1].plot(*track["chosen"][t], "o", c="tab:orange", ms=9, label="chosen")
    axes[1].set(title="latent space", xlabel="$z_1$", ylabel="$z_2$")
    axes[1].legend(fontsize=8)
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
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# The rod world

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
    env.draw(states[-1], ax=ax, path=states, title=title)
    ax.add_patch(Polygon(env.pad_outline(env.goal_state), fill=False, ls="--", ec="tab:green", lw=1.2,
                         label="goal pose"))
    ax.legend(fontsize=8, loc="lower right")
    return ax


def pose_text(pose) -> str:
    """A rod-world pose (3,) for a reader: "x -0.04 mm, y 41.45 mm, theta +0.060 rad"."""
    x, y, theta = np.asarray(pose, float)
    return f"x {x:+.2f} mm, y {y:.2f} mm, theta {theta:+.3f} rad"


def plot_cartpole_frame(env: TactileCartpole, result, trial: int, t: int):
    """Step t + 1 (index t) of one trial of the cartpole's Trials: the scene after the
    perturbation, both imprints, and the pole angle and pose over the whole trial with the step
    marked (the legend below the plot, every line in it)."""
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.9), width_ratios=(1.2, 0.8, 0.8, 1.6))
    path = result.trajectory
    pose = np.clip(path["poses"][trial, t], env.state_low, env.state_high)
    env.draw(pose, ax=axes[0], cart=path["carts"][trial, t], tilt=path["tilts"][trial, t],
             title=f"step {t + 1}: after the perturbation")
    draw_imprints(env.observe(pose[None])[0], axes=axes[1:3])
    ax = axes[3]
    steps = np.arange(1, result.horizon + 1)
    ax.plot(steps, path["tilts"][trial], label="pole angle after the perturbation [rad]")
    ax.plot(steps, path["angles"][trial], label="|pole angle| after the step [rad]")
    twin = ax.twinx()
    twin.plot(steps, path["poses"][trial, :, 1] - env.goal_state[1], c="tab:green", lw=0.8, label="y - goal y [mm]")
    twin.set_ylabel("y - goal y [mm]", color="tab:green")
    ax.axvline(t + 1, c="k", lw=0.8, label=f"step {t + 1}")
    ended = result.reasons[trial] or "reached the cap"
    ax.set(xlabel="step", ylabel="rad", title=f"trial {trial}: {result.steps[trial]} steps survived ({ended})",
           xlim=(0, result.steps[trial] + 2))
    lines = ax.get_lines() + twin.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], fontsize=8, ncol=2, loc="upper center",
              bbox_to_anchor=(0.5, -0.2))
    fig.tight_layout()
    return fig


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def plot_survival(results: dict, ax=None, title: str = ""):
    """Survival curves: per method the fraction of trials alive against steps, its mean steps
    in the legend (right of the plot). Curves that coincide (all alive to the end) stay apart:
    each has its own marker, its marks offset along the steps. results: {name: Trials}."""
    ax = _axes(ax)
    widths = np.linspace(4, 1.2, len(results))        # thick first, so that curves that coincide stay visible
    for i, ((name, result), width) in enumerate(zip(results.items(), widths)):
        steps = np.arange(result.horizon + 1)
        every = max(result.horizon // 8, 1)
        ax.step(steps, [result.alive(t) for t in steps], where="post", lw=width, marker=MARKERS[i % len(MARKERS)],
                ms=6, markevery=(i * every // max(len(results), 1), every), label=f"{name} (mean {result.steps.mean():.1f})")
    ax.set(xlabel="steps", ylabel="fraction of trials alive", ylim=(-0.03, 1.05), title=title)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return ax


def plot_beliefs_along(env, states, beliefs: dict, guesses: dict | None = None, axis: int = 1, upto=None, ax=None,
                       title: str = ""):
    """One trajectory (T+1, ds) and what was believed at each step along coordinate `axis`:
    beliefs {label: (T+1, m, ds) with NaN outside the belief} as dots, guesses {label: (T+1, k, ds)}
    (e.g. a tracker's candidates placed by nearest_candidates) as crosses, up to step `upto`."""
    ax = _axes(ax)
    states = np.asarray(states)
    last = len(states) - 1 if upto is None else int(upto)
    steps = np.arange(last + 1)
    styles = iter([("tab:gray", 9, 0.35), ("tab:blue", 8, 0.9)])
    for label, sets in beliefs.items():       # drawn over the true path: a set of one pose stays in sight
        colour, size, alpha = next(styles)
        t, k = np.nonzero(np.isfinite(sets[:last + 1, :, axis]))
        ax.scatter(t, sets[t, k, axis], s=size, c=colour, alpha=alpha, label=label, lw=0, zorder=3)
    for (label, points), (colour, marker) in zip((guesses or {}).items(), [("tab:red", "x"), ("tab:green", "+")]):
        points = np.asarray(points)[:last + 1]
        t = np.repeat(steps, points.shape[1])
        ax.scatter(t, points[:, :, axis].ravel(), s=30, c=colour, marker=marker, label=label)
    ax.plot(steps, states[:last + 1, axis], "k.-", lw=1, ms=3, label="true", zorder=2)
    ax.axhline(env.goal_state[axis], c="k", ls=":", lw=1, label="goal")
    ax.set(xlim=(-0.5, len(states) - 0.5), ylim=(env.state_low[axis] - 3, env.state_high[axis] + 3),
           xlabel="step", ylabel=env.state_labels[axis], title=title)
    # below the axes, so that no belief is hidden
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    return ax
