"""The rod world's protocol (paper section 5.3, Tables 2 and 6): latent LQR (weighted by the
model's recipe_weights) from the tracker's latent for 20 steps, from random starts to the goal
pose, given only as its imprint; the pose error in mm and the final imprint's error. Also what
`reproduce rod` measures and prints (Tables 2 and 6)."""
from __future__ import annotations

import time

import numpy as np
import torch

from ..control import LQR, WEIGHTS_NOTE, unpack_weights
from ..data import Trajectories
from ..envs import make_env
from ..envs.rod import SENSORS, RodGrasp
from ..evaluate import HORIZONS, prediction_errors
from ..ideal import alike, ideal_control_trials
from ..models.latent_models import KINDS
from ..parallel import run_jobs
from ..analysis.chart import chart_metrics
from ..recipes import pretrained, recipe_chart_measure, recipe_data, recipe_weights, training_seeds
from ..results import by_method, contrasts
from ..settings import check_count
from ..tables import CHART_NOTE, NAMES, chart_table, differences_table, error_table, sci, seeds_note, spread
from ..tasks import Task
from ..tracking import TRACKER, TrackerConfig
from ..trials import Trials, control_trials


def check_world(env, name: str = "env") -> None:
    """ValueError naming `name` unless `env` is a rod world."""
    if not isinstance(env, RodGrasp):
        raise ValueError(f"{name} must be a rod world (make_env('rod', sensor=...)), "
                         f"got the {getattr(env, 'name', type(env).__name__)} world")


# The trials' seed must be one no data part uses: collect draws a part's first states from
# default_rng(its seed) as starts_and_goals draws the starts, so seed 0 gave the first training
# trajectories' starts (ROD_DATA: train 0, test 1), each with its own codebook entry.
TABLE2 = {"n_trials": 50, "steps": 20, "seed": 2}
TABLE2_QUICK = {**TABLE2, "n_trials": 10}      # `reproduce rod --quick`: a smoke run, not the protocol
COORDINATES, ACTIONS = ("x", "y", "theta"), ("u_x", "u_y", "u_theta")   # the pose's and the action's dimensions
TOLERANCE_MM = 5.0                  # a trial that ends within this of the goal reached it


def lqr_trials(env, model, n_trials: int = TABLE2["n_trials"], steps: int = TABLE2["steps"], r: float = 0.1,
               seed: int = TABLE2["seed"], starts=None, tracker: TrackerConfig = TRACKER, weights=None) -> Trials:
    """Table 2's trials of `model` on the rod world `env` (any sensor and rod, the model
    trained for that sensor): from random starts, or the given `starts` (m, 3), the latents
    tracked by `tracker`, the latent LQR weighted by `weights` (Q, R) (the tables pass
    recipe_weights) or else by Q = I, R = r I."""
    Q, R = unpack_weights(weights)
    return control_trials(env, model, LQR(model, Q=Q, R=R, r=r), n_trials, steps, seed, starts, tracker)


def imprint_errors(env, trials: Trials) -> np.ndarray:
    """Table 6: per trial the per-pixel MSE of the final imprint to the goal's, (n,) float64."""
    final, goal = trials.trajectory["obs"][:, -1], env.observe(env.goal_state[None])
    return ((final - goal) ** 2).reshape(len(final), -1).mean(axis=1, dtype=np.float64)


KNOWS = ("state", "observation", "history")       # what the ideal controllers may know here
WORLD = "rod"
BOUNDS = {**{f"rod, {sensor}": {"sensor": sensor} for sensor in SENSORS},      # `reproduce aliasing-cost`
          **{f"rod with a collar, {sensor}": {"sensor": sensor, "handle": "collar"} for sensor in SENSORS}}
BOUND_TRIALS, BOUND_TRIALS_QUICK = {"n_trials": 100}, {"n_trials": 25}


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = TABLE2["n_trials"],
                 seed: int = TABLE2["seed"]) -> Trials:
    """Table 2's trials with an ideal controller (tvad_mini.ideal)."""
    return ideal_control_trials(env, knows, n_trials, TABLE2["steps"], seed, representative)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that end within TOLERANCE_MM of the goal."""
    return trials.within(TOLERANCE_MM)


def two_sided(env, states) -> np.ndarray:
    """(n,) bool: which poses (n, 3) share their imprint with poses on both sides of the goal
    along the rod (y above and below the goal's y, each at least `distinct` from the pose):
    the poses whose side of the goal no imprint tells."""
    states = env.check_states(states)
    candidates = env.class_candidates(states)
    members = alike(env, states, candidates)
    far = np.abs(candidates[..., 1] - states[:, None, 1]) >= env.distinct[1]
    side = candidates[..., 1] - env.goal_state[1]
    return np.any(members & far & (side > 0), axis=1) & np.any(members & far & (side < 0), axis=1)


def chart_states(model, train: Trajectories, latents) -> np.ndarray:
    """Where `model`'s latent chart places latents (m, n_z): the state of the training sample
    (`train`, the model's training data) whose latent, the codebook entry or the encoder's, is
    nearest (m, state_dim)."""
    with torch.no_grad():
        known = model.codebook.mean if model.decoder_only else model.embed(torch.as_tensor(train.obs.reshape(
            -1, *model.obs_shape)))
        nearest = torch.cdist(torch.as_tensor(latents, dtype=known.dtype), known).argmin(dim=1).numpy()
    return train.states.reshape(-1, train.states.shape[-1])[nearest]


def first_step_beliefs(env, model, train: Trajectories, trials: Trials) -> dict:
    """What `model` believed at the first step of each of its closed-loop `trials` (tv.closed_loop's)
    on the rod world `env`, its candidates and chosen latent placed by chart_states (`train`: its
    training data): {"both_sides": the candidates lie on both sides of the goal along the rod
    (each at least env.distinct from it), "knows_y": the chosen latent is placed within
    TOLERANCE_MM of the true y, "towards": the first action along the rod points towards the
    goal}, each (n,) bool."""
    states, goal_y = trials.trajectory["states"][:, 0], env.goal_state[1]
    latents = np.concatenate([trials.trajectory["candidates"][:, 0], trials.trajectory["latents"][:, 0, None]], axis=1)
    placed_y = chart_states(model, train, latents.reshape(-1, latents.shape[-1]))[:, 1].reshape(latents.shape[:2])
    beyond = env.distinct[1]
    return {"both_sides": (placed_y[:, :-1] >= goal_y + beyond).any(1) & (placed_y[:, :-1] <= goal_y - beyond).any(1),
            "knows_y": np.abs(placed_y[:, -1] - states[:, 1]) <= TOLERANCE_MM,
            "towards": np.sign(trials.trajectory["actions"][:, 0, 1]) == np.sign(goal_y - states[:, 1])}


# `python -m tvad_mini reproduce rod` (tvad_mini.reproduce): Tables 2 and 6.
DIAMETERS = (20.0, 15.0, 30.0)          # mm: the training rod, then the two unseen ones
TEST_TRAJECTORIES = 100                 # of the 500 test trajectories, for the prediction errors


def model_row(model, sensor: str, test, control: dict = TABLE2) -> dict:
    """One trained model's numbers: prediction errors on `test`, and on every rod each trial's
    (`control`'s trials, Table 2's protocol by default) final pose error (("pose", diameter),
    mm) and imprint error (("imprint", diameter))."""
    errors, weights = prediction_errors(model, test), recipe_weights(f"rod_{sensor}", model)
    row = {"reconstruction": errors["reconstruction"], **{("prediction", h): errors[h] for h in HORIZONS}}
    for diameter in DIAMETERS:
        env = make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
        trials = lqr_trials(env, model, **control, weights=weights)
        row[("pose", diameter)], row[("imprint", diameter)] = trials.errors, imprint_errors(env, trials)
    return row


def table2_job(sensor: str, kind: str, seed: int, quick: bool, progress: bool = False) -> dict:
    """One model of the rod tables: trained (or loaded) and measured (TABLE2_QUICK's trials with
    `quick`), with what its chart carries (analysis.chart_metrics)."""
    _, test = recipe_data(f"rod_{sensor}")
    model = pretrained(f"rod_{sensor}", kind, seed=seed, progress=progress)
    return {**model_row(model, sensor, test[:TEST_TRAJECTORIES], TABLE2_QUICK if quick else TABLE2),
            **chart_metrics(recipe_chart_measure(model, f"rod_{sensor}"))}


def table2(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Tables 2 and 6 for both sensors: the four models trained on the 20 mm rod with the
    training seeds SEEDS (one with `quick`), evaluated on rods of 20, 15 and 30 mm; per sensor
    and model a Measured. `jobs` > 1 trains and measures that many models at once, in worker
    processes of one torch thread each (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds = training_seeds(quick)
    todo = [(sensor, kind, seed, quick) for seed in seeds for sensor in SENSORS for kind in KINDS]   # first seed first
    methods = by_method([job[:3] for job in todo], run_jobs(table2_job, todo, jobs, "Tables 2 and 6", progress))
    return {"task": "rod", "quick": quick, "seeds": list(seeds), "control": TABLE2_QUICK if quick else TABLE2, "diameters": list(DIAMETERS),
            "methods": methods, "seconds": time.perf_counter() - start,
            "differences": {sensor: contrasts(rows, [("pose", d) for d in DIAMETERS]) for sensor, rows in methods.items()}}


# The paper's Tables 2 and 6 (rod grasping): {sensor: {kind: {diameter: (mean, std)}}}.
# Table 2 pose errors in mm; Table 6 final imprint errors (bubbles in 1e-6 m, gelslim unitless),
# on the real sensors: our imprint errors are per-pixel MSE of simulated [0, 1] images instead.
PAPER_TABLE2 = {
    "bubbles": {"ae": {20: (41.79, 37.69), 15: (27.27, 36.92), 30: (53.86, 52.44)},
                "e2c": {20: (25.29, 31.65), 15: (77.11, 58.14), 30: (31.08, 23.82)},
                "ad": {20: (58.05, 36.27), 15: (65.46, 31.37), 30: (62.26, 39.04)},
                "vad": {20: (5.23, 4.06), 15: (10.91, 3.99), 30: (7.68, 2.67)}},
    "gelslim": {"ae": {20: (16.77, 22.67), 15: (27.27, 36.92), 30: (11.66, 16.29)},
                "e2c": {20: (14.45, 15.15), 15: (18.22, 10.26), 30: (16.01, 9.69)},
                "ad": {20: (64.13, 18.00), 15: (40.61, 36.96), 30: (80.22, 11.74)},
                "vad": {20: (8.54, 16.01), 15: (8.98, 7.27), 30: (10.39, 19.83)}},
}
PAPER_TABLE6 = {
    "bubbles": {"ae": {20: (8.6062, 4.3312), 15: (2.3818, 2.1589), 30: (15.269, 12.121)},
                "e2c": {20: (5.9678, 5.2829), 15: (4.4046, 4.6345), 30: (3.9464, 2.0997)},
                "ad": {20: (6.5889, 3.4163), 15: (3.3810, 1.9211), 30: (11.281, 3.8071)},
                "vad": {20: (2.3723, 1.0926), 15: (0.6295, 0.2842), 30: (3.1057, 2.67)}},
    "gelslim": {"ae": {20: (30.009, 9.90), 15: (27.22, 4.17), 30: (18.84, 8.319)},
                "e2c": {20: (25.28, 7.576), 15: (29.20, 7.27), 30: (19.05, 5.79)},
                "ad": {20: (21.076, 3.75), 15: (29.24, 11.45), 30: (15.98, 1.51)},
                "vad": {20: (19.631, 12.252), 15: (23.91, 9.44), 30: (14.52, 6.34)}},
}


def rod_table(results: dict, sensor: str, metric: str, paper: dict, fmt) -> str:
    """Table 2 (metric "pose") or Table 6 ("imprint") for one sensor: per rod each model's mean
    over the seeds (tables.spread) and the median std, with the paper's numbers in brackets,
    and the range of the means over the seeds."""
    diameters = results["diameters"]
    head = "| Method | " + " | ".join(f"{d:g} mm{' (train)' if i == 0 else ''} Mean | Std | Means, min to max over seeds"
                                       for i, d in enumerate(diameters)) + " |"
    lines = [head, "|---" * (1 + 3 * len(diameters)) + "|"]
    for kind, measured in results["methods"][sensor].items():
        cells = []
        for d in diameters:
            means, stds = measured.summary((metric, d)), measured.summary((metric, d), np.std)
            p_mean, p_std = paper[sensor][kind][int(d)]
            cells += [f"{spread(means, fmt)} ({p_mean:g})", f"{fmt(stds.median)} ({p_std:g})",
                      f"{fmt(means.min)} to {fmt(means.max)}"]
        lines.append(f"| {NAMES[kind]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def foretold(measured, horizon: int = HORIZONS[-1], diameter: float = DIAMETERS[0]) -> dict:
    """Over one model's training seeds (a Measured of model_row): does held-out prediction
    foretell control? The Spearman correlation of each seed's `horizon`-step prediction error
    with its mean final pose error on the `diameter` rod ("spearman"), that mean over the seeds
    ("mean", mm), and the mean over every pair of seeds of the one that predicts better ("kept",
    mm): what keeping the better of two training runs by prediction would give."""
    prediction = measured.values(("prediction", horizon), np.mean)[:, 0]
    pose = measured.values(("pose", diameter), np.mean)[:, 0]
    ranks = np.argsort(np.argsort(prediction)), np.argsort(np.argsort(pose))
    first, second = np.triu_indices(len(pose), k=1)
    kept = np.where(prediction[first] <= prediction[second], pose[first], pose[second])
    return {"spearman": float(np.corrcoef(*ranks)[0, 1]), "mean": float(pose.mean()), "kept": float(kept.mean())}


def foretold_table(methods: dict) -> str:
    """{kind: Measured} of one sensor (three seeds or more) -> the table of `foretold`."""
    lines = [f"| Method | Spearman ({HORIZONS[-1]}-step prediction, pose error) | mean pose error [mm] | "
             "keeping the better predictor of two seeds [mm] |", "|---|---|---|---|"]
    for kind, measured in methods.items():
        row = foretold(measured)
        lines.append(f"| {NAMES[kind]} | {row['spearman']:+.1f} | {row['mean']:.1f} | {row['kept']:.1f} |")
    return "\n".join(lines)


def table2_tables(results: dict) -> str:
    """`reproduce rod`: Tables 2 and 6, which pose differences are outside the noise, and the
    prediction errors, for each sensor."""
    control = results["control"]
    two = "{:.2f}".format
    parts = [f"Ours (paper). {seeds_note(results)} Means over {control['n_trials']} trials of {control['steps']} LQR "
             f"steps ({WEIGHTS_NOTE}) from random starts to the goal pose (paper: 20 trials); models trained on "
             "the 20 mm rod only."]
    for sensor, methods in results["methods"].items():
        parts += [f"## Table 2, {sensor}: final pose error [mm]",
                  rod_table(results, sensor, "pose", PAPER_TABLE2, two),
                  f"## Table 6, {sensor}: final imprint error (per-pixel MSE to the goal imprint; paper: "
                  f"{'1e-6 m' if sensor == 'bubbles' else 'image difference'} on the real sensor)",
                  rod_table(results, sensor, "imprint", PAPER_TABLE6, sci)]
        if results.get("differences", {}).get(sensor):
            named = {f"{d:g} mm rod": gaps for (_, d), gaps in results["differences"][sensor].items()}
            parts += [f"## Table 2, {sensor}: VAD's mean pose error against each other model's", differences_table(named, two, "mm")]
        parts += [f"## Prediction errors, {sensor} (20 mm rod, test trajectories; medians over seeds)",
                  error_table({kind: {"reconstruction": m.summary("reconstruction").median,
                                      **{h: m.summary(("prediction", h)).median for h in HORIZONS}}
                               for kind, m in methods.items()})]
        parts += [f"## What each chart carries, {sensor} (20 mm rod, the training trajectories)", CHART_NOTE,
                  chart_table(methods, COORDINATES, ACTIONS)]
        if len(results["seeds"]) >= 3:
            parts += [f"## Does held-out prediction foretell control? {sensor}, {DIAMETERS[0]:g} mm rod, over the seeds",
                      foretold_table(methods)]
    return "\n\n".join(parts)


TASKS = {"rod": Task(table2, table2_tables, "Tables 2 and 6, rod grasping with both sensors",
                    recipes=tuple(f"rod_{sensor}" for sensor in SENSORS))}
