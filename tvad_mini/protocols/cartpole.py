"""The tactile cartpole's protocol (paper section 5.4, Table 3): trials of at most max_steps
perturbation-regrasp-turn steps, the low level under test batched over the trials; a trial
ends when the rod slips out of the hand or drops. Also what `reproduce cartpole` measures and
prints (Table 3)."""
from __future__ import annotations

import time

import numpy as np

from ..arrays import as_array
from ..control import LQR, WEIGHTS_NOTE, unpack_weights
from ..envs import make_env
from ..envs.cartpole import TactileCartpole
from ..envs.rod import SENSORS
from ..ideal import IdealController
from ..models.latent_models import KINDS, LatentModel
from ..parallel import run_jobs
from ..recipes import pretrained, recipe_weights, training_seeds
from ..results import by_method, contrasts
from ..settings import check_count
from ..tables import NAMES, beside, differences_table, seeds_note, spread
from ..tasks import Task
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
    -> regrasp actions (n, 3). `controller` is a model (its LatentController with latent LQR
    weighted by `weights` (Q, R), the tables' recipe_weights, or else by Q = I, R = r I; the
    tracker scoring the latest `window` imprints only: the cart's pushes move the pose between
    imprints, unknown to the dynamics; the goal latent from the goal imprint),
    "oracle" (u = goal - s, with Gaussian noise of std `pose_noise` (3,) on s if given),
    "none" (u = 0), or an IdealController that knows the "state" or the "observation" (no
    filter: the pushes are unknown to any dynamics)."""

    def __init__(self, env, controller, n: int, seed: int, r: float = 0.1, weights=None, pose_noise=None,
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
        if weights is not None and not isinstance(controller, LatentModel):
            raise ValueError("weights are for a model's latent LQR only")
        self.env, self.controller = env, controller
        self.noise = None if pose_noise is None else as_array(pose_noise, "pose_noise", (3,))
        if self.noise is not None and np.any(self.noise < 0):
            raise ValueError(f"pose_noise must be >= 0 (a std per pose coordinate), got {self.noise}")
        self.rng = np.random.default_rng(seed)
        self.goal = np.repeat(env.goal_state[None], n, axis=0)
        if isinstance(controller, LatentModel):
            tracker = TRACKER.replace(n_candidates=n_candidates, seed=seed, window=window)
            Q, R = unpack_weights(weights)
            self.agent = LatentController(controller, LQR(controller, Q=Q, R=R, r=r), tracker)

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
WORLD = "cartpole"
BOUNDS = {**{f"cartpole, {sensor}": {"sensor": sensor} for sensor in SENSORS},      # `reproduce aliasing-cost`
          **{f"cartpole with a collar, {sensor}": {"sensor": sensor, "handle": "collar"} for sensor in SENSORS}}
BOUND_TRIALS, BOUND_TRIALS_QUICK = {"n_trials": 20, "max_steps": 200}, {"n_trials": 3, "max_steps": 30}


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = 20, max_steps: int = 200,
                 seed: int = 0) -> Trials:
    """Table 3's trials with the ideal low level that `knows` the "state" or the "observation"
    (tvad_mini.ideal; no filter: the pushes are unknown to any dynamics)."""
    return cartpole_trials(env, IdealController(env, knows, representative), n_trials, max_steps, seed)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that survive every step."""
    return trials.alive(trials.horizon)


# `python -m tvad_mini reproduce cartpole` (tvad_mini.reproduce): Table 3, 20 trials (paper) capped
# at 200 steps, the models' latent LQR with their recipe_weights (control.PROTOCOL_R). The low level
# must undo each push before the next one comes: with Q = I a ten times cheaper action than the
# rod's R = 0.1 I keeps the pole up far longer (lesson 07 measures it); the spread rule gives every
# world one rule instead (benchmarks/bench_lqr_weights.py cartpole).
TABLE3 = {"n_trials": 20, "max_steps": 200, "seed": 0}
TABLE3_QUICK = {"n_trials": 5, "max_steps": 50, "seed": 0}
ENDINGS = ("slip", "drop", "cap")


def trials_row(trials: Trials) -> dict:
    """Table 3's numbers of the cartpole's Trials: each trial's steps survived ("steps"), the
    angle error (one number, rad) and per ending whether each trial ended so (("ended", why))."""
    ended = np.array([reason or "cap" for reason in trials.reasons])
    return {"steps": trials.steps, "angle": angle_error(trials), **{("ended", why): ended == why for why in ENDINGS}}


def low_level(method: str, seed, recipe: str, progress: bool = False) -> dict:
    """cartpole_trials' options for `method`: a reference's, or the model of `recipe` and `method`
    (a kind) with training seed `seed` and its recipe_weights."""
    if method in CARTPOLE_REFERENCES:
        return CARTPOLE_REFERENCES[method]
    model = pretrained(recipe, method, seed=seed, progress=progress)
    return {"controller": model, "weights": recipe_weights(recipe, model)}


def table3_job(sensor: str, method: str, seed, protocol: dict, progress: bool = False) -> dict:
    """One row of Table 3: `method` (a model kind, with its training `seed`, or a reference) as
    the cartpole's low level under `protocol` (cartpole_trials' keyword arguments)."""
    env = make_env("cartpole", sensor=sensor)
    return trials_row(cartpole_trials(env, **low_level(method, seed, f"rod_{sensor}", progress), **protocol))


def table3(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Table 3 for both sensors: the tactile cartpole with the rod world's four models (the
    training seeds SEEDS, one with `quick`) as the low level, and the references: the true pose
    ("oracle"), the true pose with Gaussian noise of std CARTPOLE_NOISE ("noisy oracle"), no
    correction ("none"). `quick`: TABLE3_QUICK's trials instead of TABLE3's. Per sensor and
    method a Measured; `jobs` > 1 runs that many rows at once in worker processes (the numbers
    are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    protocol, seeds = TABLE3_QUICK if quick else TABLE3, training_seeds(quick)
    todo = [(sensor, method, seed, protocol) for seed in seeds for sensor in SENSORS for method in KINDS]
    todo += [(sensor, method, None, protocol) for sensor in SENSORS for method in CARTPOLE_REFERENCES]
    methods = by_method([job[:3] for job in todo], run_jobs(table3_job, todo, jobs, "Table 3", progress))
    return {"task": "cartpole", "quick": quick, "seeds": list(seeds), "protocol": protocol, "noise": CARTPOLE_NOISE,
            "methods": methods, "differences": {sensor: contrasts(rows, ("steps",)) for sensor, rows in methods.items()},
            "seconds": time.perf_counter() - start}


# The paper's Table 3 (tactile cartpole, real robot, 20 trials): steps survived (mean, std), rod angle error [rad].
PAPER_TABLE3 = {"ae": (11.84, 7.42, 0.2949), "e2c": (8.12, 3.17, 0.2682), "ad": (11.73, 7.95, 0.2057),
                "vad": (73.06, 23.25, 0.09267)}
REFERENCE_NAMES = {"oracle": "oracle (true pose)", "noisy oracle": "oracle, noisy pose", "none": "no correction"}


def endings(measured) -> str:
    """How the trials ended, median over the seeds of the counts: "slip / drop / cap"."""
    return " / ".join(f"{measured.summary(('ended', why), np.sum).median:g}" for why in ENDINGS)


def table3_tables(results: dict) -> str:
    """`reproduce cartpole`: Table 3 for each sensor, the paper's numbers in brackets: per
    method the steps and angle over the training seeds (tables.spread), the median std, the
    range of the mean steps over the seeds, and which differences of VAD's steps are outside
    the noise."""
    protocol = results["protocol"]
    parts = [f"Ours (paper). {protocol['n_trials']} trials (paper: 20) of at most {protocol['max_steps']} steps per seed; "
             f"low level: the rod world's models ({WEIGHTS_NOTE}), or a reference; "
             f"the noisy oracle sees the pose with "
             f"Gaussian noise of std {results['noise']} (mm, mm, rad). {seeds_note(results)}"]
    spread_column = len(results["seeds"]) > 1
    for sensor, methods in results["methods"].items():
        head = ["Method", "Steps Mean", "Std", "Rod angle error [rad]"]
        head += ["Steps Mean, min to max over seeds"] * spread_column + ["ended: slip / drop / cap (median)"]
        lines = [f"## Table 3, {sensor}", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for method, measured in methods.items():
            steps, paper = measured.summary("steps"), PAPER_TABLE3.get(method, (None, None, None))
            ours = (spread(steps, "{:.2f}".format), f"{measured.summary('steps', np.std).median:.2f}",
                    spread(measured.summary("angle"), "{:.4f}".format))
            cells = [NAMES.get(method) or REFERENCE_NAMES[method]]
            cells += [beside(value, None if reference is None else f"{reference:g}") for value, reference in zip(ours, paper)]
            cells += [f"{steps.min:.2f} to {steps.max:.2f}"] * spread_column + [endings(measured)]
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
        if results.get("differences", {}).get(sensor):
            parts += [f"## Table 3, {sensor}: VAD's mean steps against each other low level's",
                      differences_table({"steps survived": results["differences"][sensor]["steps"]}, "{:.1f}".format, "steps")]
    return "\n\n".join(parts)


def cartpole_table(results: dict) -> str:
    """Cartpole trials of one training seed: {low level name: Trials} -> a Markdown table of the
    steps survived (mean, std), the rod angle error and how the trials ended."""
    lines = ["| low level | steps survived, mean | std | rod angle error [rad] | ended: slip / drop / cap |",
             "|---|---|---|---|---|"]
    for name, result in results.items():
        row = trials_row(result)
        lines.append(f"| {REFERENCE_NAMES.get(name, name)} | {result.steps.mean():.1f} | {result.steps.std():.1f} | "
                     f"{row['angle']:.4f} | " + " / ".join(str(row[('ended', why)].sum()) for why in ENDINGS) + " |")
    return "\n".join(lines)


TASKS = {"cartpole": Task(table3, table3_tables, "Table 3, the tactile cartpole with both sensors",
                          recipes=tuple(f"rod_{sensor}" for sensor in SENSORS))}
