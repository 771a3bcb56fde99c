"""The tactile cartpole's protocol (paper section 5.4, Table 3): trials of at most max_steps
perturbation-regrasp-turn steps, the low level under test batched over the trials; a trial
ends when the rod slips out of the hand or drops."""
from __future__ import annotations

import numpy as np

from ..arrays import as_array
from ..control import LQR
from ..envs import TactileCartpole
from ..ideal import IdealController
from ..models.latent_models import LatentModel
from ..settings import check_count
from ..tracking import TRACKER
from ..trials import LatentController, Trials

# The references every learned low level is measured against (Table 3): the true pose, the true
# pose seen with Gaussian noise of std (2 mm, 5 mm, 0.1 rad), and no correction at all.
CARTPOLE_NOISE = (2.0, 5.0, 0.1)
CARTPOLE_REFERENCES = {"oracle": {"controller": "oracle"},
                       "noisy oracle": {"controller": "oracle", "pose_noise": CARTPOLE_NOISE},
                       "none": {"controller": "none"}}
REFERENCES = ("oracle", "none")


class CartpolePolicy:
    """The low level under test, batched over n trials: poses (n, 3) and imprints (n, *obs)
    -> regrasp actions (n, 3). `controller` is a model (its LatentController with latent LQR,
    R = r I, the tracker scoring the latest `window` imprints only: the cart's pushes move the
    pose between imprints, unknown to the dynamics; the goal latent from the goal imprint),
    "oracle" (u = goal - s, with Gaussian noise of std `pose_noise` (3,) on s if given),
    "none" (u = 0), or an IdealController that knows the "state" or the "observation" (no
    filter: the pushes are unknown to any dynamics)."""

    def __init__(self, env, controller, n: int, seed: int, r: float = 0.1, pose_noise=None,
                 window: int = 1, n_candidates: int = TRACKER.n_candidates):
        if isinstance(controller, str) and controller not in REFERENCES:
            raise ValueError(f"controller must be a model or one of {REFERENCES}, got {controller!r}")
        if not isinstance(controller, (str, LatentModel, IdealController)):
            raise ValueError(f"controller must be a tvad_mini model, an IdealController or one of {REFERENCES}, "
                             f"got {type(controller).__name__}")
        if isinstance(controller, IdealController) and controller.knows == "history":
            raise ValueError("controller: an IdealController that knows the history cannot run the cartpole: "
                             "the cart's pushes move the pose between imprints, unknown to the dynamics")
        if pose_noise is not None and controller != "oracle":
            raise ValueError("pose_noise is for the oracle controller only")
        self.env, self.controller = env, controller
        self.noise = None if pose_noise is None else as_array(pose_noise, "pose_noise", (3,))
        if self.noise is not None and np.any(self.noise < 0):
            raise ValueError(f"pose_noise must be >= 0 (a std per pose coordinate), got {self.noise}")
        self.rng = np.random.default_rng(seed)
        self.goal = np.repeat(env.goal_state[None], n, axis=0)
        if isinstance(controller, LatentModel):
            tracker = TRACKER.replace(n_candidates=n_candidates, seed=seed, window=window)
            self.agent = LatentController(controller, LQR(controller, r=r), tracker)

    def __call__(self, poses: np.ndarray, obs: np.ndarray, last_regrasp: np.ndarray | None) -> np.ndarray:
        if self.controller == "none":
            return np.zeros_like(poses)
        if self.controller == "oracle":
            noise = 0.0 if self.noise is None else self.rng.normal(0.0, self.noise, poses.shape)
            return self.goal - (poses + noise)
        if isinstance(self.controller, IdealController):
            self.controller.reset(poses, self.goal)
            return self.controller.act()
        if last_regrasp is None:
            self.agent.reset(obs, self.env.observe(self.env.goal_state[None]))
        else:
            self.agent.observe(last_regrasp, obs)
        return self.agent.act()


def check_world(env) -> None:
    """ValueError unless `env` is the cartpole world."""
    if not isinstance(env, TactileCartpole):
        raise ValueError(f"env must be the cartpole world (make_env('cartpole')), got {env!r}")


def cartpole_trials(env, controller, n_trials: int = 20, max_steps: int = 200, seed: int = 0, **policy) -> Trials:
    """Table 3's protocol: n_trials cartpole trials (one physics space each, its perturbations
    drawn from a child of SeedSequence(seed)) of at most max_steps steps, the low level
    `controller` (a model, "oracle" or "none"; see CartpolePolicy, which takes the other
    keyword options) batched over the trials. A step survived is one after whose high-level
    turn the trial has not failed. The Trials' trajectory: poses (n, T, 3) the relative pose
    the sensors saw at each step (after the perturbation), carts (n, T) the cart's position
    then (mm), tilts (n, T) the pole's signed angle then (rad), angles (n, T) |pole angle|
    (rad) at the end of each step survived; NaN after a trial's end. final_states is the pose
    in the hand when a trial ended (clipped to the state box), errors its pose error."""
    check_count("n_trials", n_trials)
    check_count("max_steps", max_steps)
    check_count("seed", seed, minimum=0)
    check_world(env)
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
    last = np.clip([trial.pose for trial in trials], env.state_low, env.state_high)
    goals = np.repeat(env.goal_state[None], n_trials, axis=0)
    return Trials(last, env.pose_error(last, goals), steps, reasons, max_steps,
                  {"poses": poses, "carts": carts, "tilts": tilts, "angles": angles})


def mean_angles(trials: Trials) -> np.ndarray:
    """Per trial, the mean |pole angle| over the steps it survived (NaN if none), (n,) rad."""
    angles = trials.trajectory["angles"]
    survived = np.isfinite(angles)
    return np.where(survived.any(1), np.nansum(angles, 1) / np.maximum(survived.sum(1), 1), np.nan)


def angle_error(trials: Trials) -> float:
    """Table 3's rod angle error: the mean over trials of mean_angles, rad (NaN if no trial
    survived a step)."""
    means = mean_angles(trials)
    finite = np.isfinite(means)
    return float(means[finite].mean()) if finite.any() else float("nan")


KNOWS = ("state", "observation")       # what the ideal controllers may know here (tvad_mini.ideal)


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = 20, max_steps: int = 200,
                 seed: int = 0) -> Trials:
    """Table 3's trials with the ideal low level that `knows` the "state" or the "observation"
    (tvad_mini.ideal; no filter: the pushes are unknown to any dynamics)."""
    return cartpole_trials(env, IdealController(env, knows, representative), n_trials, max_steps, seed)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that survive every step."""
    return trials.alive(trials.horizon)
