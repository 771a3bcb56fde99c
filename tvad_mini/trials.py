"""Closed-loop trials, whatever the world: the result type every protocol returns (`Trials`),
the latent controller of a model (paper Algorithm 2) and the plain closed loop.

Each world's protocol (tvad_mini.protocols) draws its starts and goals, runs its loop with a
`LatentController` or a reference controller, and returns `Trials`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .settings import check_count
from .tracking import TRACKER, LatentTracker, TrackerConfig


@dataclass(frozen=True)
class Trials:
    """n trials of one controller in one world, of at most `horizon` steps each.

    final_states (n, ds) the state each trial ended in; errors (n,) its pose error to the goal
    (the world's pose_error); steps (n,) int the steps survived (`horizon` where nothing can
    end a trial early); reasons: per trial why it ended early ("slip", "drop") or None;
    trajectory: the protocol's per-step arrays (closed_loop: states (n, T+1, ds), obs,
    actions, latents, candidates, goal_latents; the cartpole: poses, carts, tilts, angles).
    """

    final_states: np.ndarray
    errors: np.ndarray
    steps: np.ndarray
    reasons: list
    horizon: int
    trajectory: dict

    def within(self, tolerance: float = 0.0) -> float:
        """Fraction of the trials whose final pose error is at most `tolerance` (0: exactly on
        the goal, as a discrete world can be)."""
        return float(np.mean(self.errors <= tolerance))

    def alive(self, t: int) -> float:
        """Fraction of the trials that survived t steps or more."""
        return float(np.mean(self.steps >= t))


class LatentController:
    """A model acting on a world through its latent space (paper Algorithm 2), for n trials at
    once: the goal latent is inferred from the goal observation, the current latent comes
    from a LatentTracker (inference search with candidates for AD/VAD, the encoder for
    AE/E2C) told every action as the world applied it, and `controller` (tv.LQR or tv.MPC of
    the model) maps the two to actions. The goal's tracker (`tracker.for_goal()`) is seeded
    with `tracker.seed`, the trials' with one more."""

    def __init__(self, model, controller, tracker: TrackerConfig = TRACKER):
        self.model, self.controller, self.config = model, controller, tracker
        self.tracker = LatentTracker(model, tracker.replace(seed=tracker.seed + 1))
        self.z = self.z_goal = None

    def reset(self, obs, goal_obs) -> None:
        """Start n trials: observations (n, *obs_shape) and goal observations (n or 1, *obs_shape)."""
        self.z_goal = LatentTracker(self.model, self.config.for_goal()).reset(goal_obs)
        self.z = self.tracker.reset(obs)
        if len(self.z_goal) == 1:
            self.z_goal = self.z_goal.repeat(len(self.z), 1)

    def act(self) -> np.ndarray:
        """The actions for the current latents, (n, n_u)."""
        if self.z is None:
            raise RuntimeError("call reset(obs, goal_obs) before act()")
        return self.controller.act(self.z, self.z_goal)

    def observe(self, actions, obs, executed=None) -> None:
        """Tell the tracker the actions (n, n_u) as the world applied them, what followed
        (n, *obs_shape) and, optionally, the moves it carried out (n, n_u; env.executed_actions),
        which a tracker with `walls` uses."""
        self.z = self.tracker.update(actions, obs, executed)


def starts_and_goals(env, n_trials: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A protocol's trials: random starts (env.sample_states) and the world's goals
    (env.goal_states: unaliased states on the moving block, the goal pose on the rod), both
    from one generator seeded with `seed`. Returns (starts, goals), each (n_trials, state_dim)."""
    check_count("n_trials", n_trials)
    rng = np.random.default_rng(seed)
    return env.sample_states(n_trials, rng), env.goal_states(n_trials, rng)


def closed_loop(env, model, controller, start_states, goal_states, steps: int = 10, seed: int = 0,
                tracker: TrackerConfig = TRACKER) -> Trials:
    """Drive every start state towards its goal for `steps` steps, all trials at once, with
    the model's LatentController (its tracker seeded with `seed`, told the moves the world
    carried out as well as the actions it applied). Nothing ends a trial early."""
    starts, goals = np.asarray(start_states), np.asarray(goal_states)
    if starts.shape != goals.shape:
        raise ValueError(f"start_states and goal_states must have the same shape, got {starts.shape} and {goals.shape}")
    if len(starts) == 0:
        raise ValueError("start_states must hold at least one state, got none")
    env.pose_error(starts, goals)                                   # validates both
    check_count("steps", steps)
    agent = LatentController(model, controller, tracker.replace(seed=seed))
    states, obs = [starts], [env.observe(starts)]
    agent.reset(obs[0], env.observe(goals))
    latents, candidates, actions = [agent.z], [agent.tracker.candidates], []
    for _ in range(steps):
        u = env.applied_actions(agent.act())
        executed = env.executed_actions(states[-1], u)
        states.append(env.step(states[-1], u))
        obs.append(env.observe(states[-1]))
        actions.append(u)
        agent.observe(u, obs[-1], executed)
        latents.append(agent.z)
        candidates.append(agent.tracker.candidates)
    trajectory = {
        "states": np.stack(states, 1), "obs": np.stack(obs, 1), "actions": np.stack(actions, 1),
        "latents": np.stack([z.numpy() for z in latents], 1),
        "candidates": np.stack([c.numpy() for c in candidates], 1), "goal_latents": agent.z_goal.numpy(),
    }
    n = len(starts)
    return Trials(states[-1], env.pose_error(states[-1], goals), np.full(n, steps), [None] * n, steps, trajectory)


def control_trials(env, model, controller, n_trials: int, steps: int, seed: int = 0, starts=None,
                   tracker: TrackerConfig = TRACKER) -> Trials:
    """A world's control protocol: closed_loop from starts_and_goals(env, n_trials, seed), or
    from the given `starts` (m, state_dim) to the world's goals, for `steps` steps, the model's
    latents tracked by `tracker`."""
    if starts is None:
        starts, goals = starts_and_goals(env, n_trials, seed)
    else:
        starts = env.check_states(starts, "starts")
        goals = env.goal_states(len(starts), np.random.default_rng(seed))
    return closed_loop(env, model, controller, starts, goals, steps, seed, tracker)
