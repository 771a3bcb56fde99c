"""Closed-loop trials: a latent controller acting on a world through a model (paper Algorithm 2),
and the Table 1 trial protocol."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .aliasing import aliased_mask
from .arrays import as_array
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


@dataclass(frozen=True)
class CartpoleResult:
    """n cartpole trials of at most T steps.

    steps (n,) steps survived; reasons: per trial why it ended ("slip", "drop") or None if it
    reached T; angles (n, T) |pole angle| (rad) at the end of each step survived, NaN after;
    poses (n, T, 3) the relative pose the sensors saw at each step (after the perturbation),
    carts (n, T) the cart's position then (mm) and tilts (n, T) the pole's signed angle then
    (rad), NaN after the end.
    """

    steps: np.ndarray
    reasons: list
    angles: np.ndarray
    poses: np.ndarray
    carts: np.ndarray
    tilts: np.ndarray

    @property
    def mean_angles(self) -> np.ndarray:
        """Per trial, the mean |pole angle| over the steps it survived (NaN if none), (n,) rad."""
        survived = np.isfinite(self.angles)
        return np.where(survived.any(1), np.nansum(self.angles, 1) / np.maximum(survived.sum(1), 1), np.nan)

    @property
    def angle_error(self) -> float:
        """Table 3's rod angle error: the mean over trials of mean_angles, rad (NaN if no trial
        survived a step)."""
        finite = np.isfinite(self.mean_angles)
        return float(self.mean_angles[finite].mean()) if finite.any() else float("nan")

    def alive(self, t: int) -> float:
        """Fraction of the trials that survived t steps or more."""
        return float(np.mean(self.steps >= t))


# The references every learned low level is measured against (Table 3): the true pose, the true
# pose seen with Gaussian noise of std (2 mm, 5 mm, 0.1 rad), and no correction at all.
CARTPOLE_NOISE = (2.0, 5.0, 0.1)
CARTPOLE_REFERENCES = {"oracle": {"controller": "oracle"},
                       "noisy oracle": {"controller": "oracle", "pose_noise": CARTPOLE_NOISE},
                       "none": {"controller": "none"}}


class CartpolePolicy:
    """The low level under test, batched over n trials: poses (n, 3) and imprints (n, *obs)
    -> regrasp actions (n, 3). `controller` is a model (the latent of a LatentTracker with
    n_candidates that scores the latest `window` imprints, goal latent from the goal imprint,
    latent LQR with R = r I), "oracle" (u = goal - s, with Gaussian noise of std `pose_noise`
    (3,) on s if given) or "none" (u = 0)."""

    REFERENCES = ("oracle", "none")

    def __init__(self, env, controller, n: int, seed: int, r: float = 0.1, pose_noise=None,
                 window: int = 1, n_candidates: int = TRACKER_SEARCH.n_candidates):
        if isinstance(controller, str) and controller not in self.REFERENCES:
            raise ValueError(f"controller must be a model or one of {self.REFERENCES}, got {controller!r}")
        if pose_noise is not None and controller != "oracle":
            raise ValueError("pose_noise is for the oracle controller only")
        self.env, self.controller = env, controller
        self.noise = None if pose_noise is None else as_array(pose_noise, "pose_noise", (3,))
        if self.noise is not None and np.any(self.noise < 0):
            raise ValueError(f"pose_noise must be >= 0 (a std per pose coordinate), got {self.noise}")
        self.rng = np.random.default_rng(seed)
        self.goal = np.repeat(env.goal_state[None], n, axis=0)
        if not isinstance(controller, str):
            self.lqr = LQR(controller, r=r)
            goal_obs = env.observe(env.goal_state[None])
            self.z_goal = LatentTracker(controller, n_candidates, seed=seed).reset(goal_obs).repeat(n, 1)
            self.tracker = LatentTracker(controller, n_candidates, seed=seed + 1, window=window)

    def __call__(self, poses: np.ndarray, obs: np.ndarray, last_regrasp: np.ndarray | None) -> np.ndarray:
        if self.controller == "none":
            return np.zeros_like(poses)
        if self.controller == "oracle":
            noise = 0.0 if self.noise is None else self.rng.normal(0.0, self.noise, poses.shape)
            return self.goal - (poses + noise)
        z = self.tracker.reset(obs) if last_regrasp is None else self.tracker.update(last_regrasp, obs)
        return self.lqr.act(z, self.z_goal)


def cartpole_trials(env, controller, n_trials: int = 20, max_steps: int = 200, seed: int = 0,
                    **policy) -> CartpoleResult:
    """Table 3's protocol: n_trials cartpole trials (one physics space each, its perturbations
    drawn from a child of SeedSequence(seed)) of at most max_steps steps, the low level `controller` (a model,
    "oracle" or "none"; see CartpolePolicy, which takes the other keyword options) batched over
    the trials. A step survived is one after whose high-level turn the trial has not failed."""
    check_count("n_trials", n_trials)
    check_count("max_steps", max_steps)
    check_count("seed", seed, minimum=0)
    if not hasattr(env, "trial"):
        raise ValueError(f"env must be the cartpole world (make_env('cartpole')), got {env!r}")
    seeds = np.random.SeedSequence(seed).spawn(n_trials + 1)
    policy = CartpolePolicy(env, controller, n_trials, seed=int(seeds[-1].generate_state(1)[0] >> 1), **policy)
    trials = [env.trial(np.random.default_rng(s)) for s in seeds[:-1]]
    steps, reasons = np.zeros(n_trials, int), [None] * n_trials
    angles, carts, tilts = (np.full((n_trials, max_steps), np.nan) for _ in range(3))
    poses = np.full((n_trials, max_steps, 3), np.nan)
    alive, regrasp = np.ones(n_trials, bool), None

    def end(i: int, why) -> bool:
        if why is not None:
            alive[i], reasons[i] = False, why
        return why is None

    for t in range(max_steps):
        for i in np.flatnonzero(alive):
            trials[i].perturb()
            poses[i, t], carts[i, t], tilts[i, t] = trials[i].pose, trials[i].cart_position, trials[i].pole_angle
            end(i, trials[i].failure())
        if not alive.any():
            break
        seen = np.clip([trial.pose for trial in trials], env.state_low, env.state_high)
        targets = env.step(seen, policy(seen, env.observe(seen), regrasp))
        regrasp = np.where(alive[:, None], targets - seen, 0.0)
        for i in np.flatnonzero(alive):
            trials[i].regrasp(targets[i])
            trials[i].turn()
            if end(i, trials[i].failure()):
                steps[i], angles[i, t] = t + 1, abs(trials[i].pole_angle)
    return CartpoleResult(steps, reasons, angles, poses, carts, tilts)
