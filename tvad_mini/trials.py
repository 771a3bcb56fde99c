"""Closed-loop trials: a latent controller acting on a world through a model (paper Algorithm 2),
and the Table 1 trial protocol."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .aliasing import aliased_mask
from .control import LQR
from .envs import make_env
from .settings import check_count
from .tracking import TRACKER_SEARCH, LatentTracker


@dataclass(frozen=True)
class ClosedLoopResult:
    """n trials of T control steps.

    final_states (n, ds); errors (n,) pose error of the final state to the goal;
    trajectory: states (n, T+1, ds), obs (n, T+1, *obs_shape), latents (n, T+1, n_z),
    candidates (n, T+1, K, n_z) the tracker's candidates, actions (n, T, n_u) as applied,
    goal_latents (n, n_z).
    """

    final_states: np.ndarray
    errors: np.ndarray
    trajectory: dict

    @property
    def success_rate(self) -> float:
        """Fraction of trials that end exactly on the goal (pose error 0)."""
        return float(np.mean(self.errors == 0))


def closed_loop(env, model, controller, start_states, goal_states, steps: int = 10, seed: int = 0,
                n_candidates: int = TRACKER_SEARCH.n_candidates) -> ClosedLoopResult:
    """Drive every start state towards its goal for `steps` steps, all trials at once.

    The goal latent is inferred from the goal observation; the current latent comes from a
    LatentTracker (inference search with candidates for AD/VAD, the encoder for AE/E2C), which
    is told each action as the world applied it.
    """
    starts = np.asarray(start_states)
    goals = np.asarray(goal_states)
    if starts.shape != goals.shape:
        raise ValueError(f"start_states and goal_states must have the same shape, got {starts.shape} and {goals.shape}")
    if len(starts) == 0:
        raise ValueError("start_states must hold at least one state, got none")
    env.pose_error(starts, goals)                                   # validates both
    if int(steps) < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    z_goal = LatentTracker(model, n_candidates=n_candidates, seed=seed).reset(env.observe(goals))
    tracker = LatentTracker(model, n_candidates=n_candidates, seed=seed + 1)
    states, obs = [starts], [env.observe(starts)]
    latents, candidates, actions = [tracker.reset(obs[0])], [tracker.candidates], []
    for _ in range(int(steps)):
        u = env.applied_actions(controller.act(latents[-1], z_goal))
        states.append(env.step(states[-1], u))
        obs.append(env.observe(states[-1]))
        actions.append(u)
        latents.append(tracker.update(u, obs[-1]))
        candidates.append(tracker.candidates)
    trajectory = {
        "states": np.stack(states, 1), "obs": np.stack(obs, 1), "actions": np.stack(actions, 1),
        "latents": np.stack([z.numpy() for z in latents], 1),
        "candidates": np.stack([c.numpy() for c in candidates], 1), "goal_latents": z_goal.numpy(),
    }
    return ClosedLoopResult(states[-1], env.pose_error(states[-1], goals), trajectory)


def control_trials(env, n_trials: int = 100, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The Table 1 protocol: random start states and goals among the unaliased states (an
    observation no other state shares). Returns (starts, goals), each (n_trials, state_dim)."""
    states = env.all_states()
    unaliased = states[~aliased_mask(env.observe(states))]
    rng = np.random.default_rng(seed)
    return env.sample_states(n_trials, rng), unaliased[rng.integers(0, len(unaliased), n_trials)]


def goal_state_trials(env, n_trials: int = 50, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The rod protocol (paper section 5.3): starts uniform in the state box, every goal the
    world's unaliased `goal_state`. Returns (starts, goals), each (n_trials, state_dim)."""
    check_count("n_trials", n_trials)
    starts = env.sample_states(n_trials, np.random.default_rng(seed))
    return starts, np.repeat(np.asarray(env.goal_state)[None], n_trials, axis=0)


def rod_lqr_trials(model, sensor: str, diameter: float, n_trials: int = 50, steps: int = 20, r: float = 0.1,
                   seed: int = 0, starts=None) -> dict:
    """The Table 2 and 6 protocol: LQR (R = r I) from the tracker's latent for `steps` steps, from
    random starts (or the given `starts`, (n, 3)) to the goal pose, on a rod of `diameter` mm
    seen by `sensor`. Returns {"pose": final pose errors (n,) mm, "imprint": per-trial MSE of
    the final imprint to the goal's (n,), "result": the ClosedLoopResult, "env": the world}."""
    env = make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
    if starts is None:
        starts, goals = goal_state_trials(env, n_trials, seed=seed)
    else:
        goals = np.repeat(env.goal_state[None], len(starts), axis=0)
    result = closed_loop(env, model, LQR(model, r=r), starts, goals, steps, seed=seed)
    final, goal = result.trajectory["obs"][:, -1], env.observe(goals)
    return {"pose": result.errors, "imprint": ((final - goal) ** 2).reshape(len(goal), -1).mean(axis=1),
            "result": result, "env": env}
