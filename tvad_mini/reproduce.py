"""The paper's tables measured on our simulations: `python -m tvad_mini reproduce <task>`."""
from __future__ import annotations

import inspect
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from tqdm.auto import tqdm

from . import aliasing, tables, viz
from .analysis import embedding_cost, latent_topology, noise_sensitivity, training_latents
from .evaluate import history_errors, prediction_errors, unaliased_exactness
from .recipes import default_seed, pretrained, recipe, recipe_data, recipe_env, train_recipe
from .settings import check_count
from .statistics import difference, summary
from .tables import NAMES
from .envs import make_env
from .files import atomic_write
from .ideal import REPRESENTATIVES, IdealController
from .protocols import cartpole as cartpole_protocol, moving_block as block_protocol, rod as rod_protocol
from .protocols.cartpole import CARTPOLE_NOISE, CARTPOLE_REFERENCES, angle_error, cartpole_trials
from .trials import closed_loop, starts_and_goals

KINDS = ("ae", "e2c", "ad", "vad")
SEEDS = (0, 1, 2, 3, 4)                     # the training seeds every table reports over (--quick: one)
CONTROL = block_protocol.TABLE1
HORIZONS = (1, 5, 10)


def training_seeds(quick: bool) -> tuple[int, ...]:
    """SEEDS, or with `quick` the one default training seed ($TVAD_SEED, else 0)."""
    return (default_seed(),) if quick else SEEDS


def task_model(task: str, kind: str, seed: int, quick: bool, progress: bool):
    """The reference model of recipe `task` and `kind` with training seed `seed`; with
    `quick`, trained for a quarter of the recipe's steps (not cached, not the reference numbers)."""
    if not quick:
        return pretrained(task, kind, seed=seed, progress=progress)
    return train_recipe(task, kind, seed, progress, steps=max(1, recipe(task, kind, seed)["train"]["steps"] // 4))


def control_row(env, model, starts, goals, controllers=("lqr", "mpc")) -> tuple[dict, dict]:
    """Closed-loop pose errors of `model` from starts to goals with each controller:
    ({"lqr_mean", "lqr_std", "lqr_success", ..., "_trials": {"lqr_mean": errors (n,),
    "lqr_success": on goal (n,)}}, {controller: trajectory})."""
    row, trajectories, trials = {}, {}, {}
    for name in controllers:
        result = closed_loop(env, model, block_protocol.controller(model, name), starts, goals, CONTROL["steps"],
                             seed=CONTROL["seed"])
        row[f"{name}_mean"], row[f"{name}_std"] = float(result.errors.mean()), float(result.errors.std())
        row[f"{name}_success"] = result.within(0)
        trials[f"{name}_mean"], trials[f"{name}_success"] = result.errors, (result.errors == 0).astype(float)
        trajectories[name] = result.trajectory
    return {**row, "_trials": trials}, trajectories


def moving_block_job(kind: str, seed: int, quick: bool, figure: bool, progress: bool = False) -> dict:
    """One model's Table 1 row (and its full-window twin's): prediction errors from embed(x_t)
    and from the tracker (history), one-step exactness, LQR and MPC from random starts to
    unaliased goals. With `figure`, also what moving_block_figures draws ("_figure")."""
    env, full = recipe_env("moving_block"), recipe_env("moving_block_full")
    model = task_model("moving_block", kind, seed, quick, progress)
    full_model = task_model("moving_block_full", kind, seed, quick, progress)
    (train_data, test), (_, full_test) = recipe_data("moving_block"), recipe_data("moving_block_full")
    if quick:
        test, full_test = test[:100], full_test[:100]
    n_trials = 30 if quick else 100
    starts, goals = starts_and_goals(env, n_trials, seed=CONTROL["seed"])
    errors, history = prediction_errors(model, test), history_errors(model, test)
    control, trajectories = control_row(env, model, starts, goals)
    full_control, _ = control_row(full, full_model, *starts_and_goals(full, n_trials, seed=CONTROL["seed"]),
                                  controllers=("lqr",))
    row = {"reconstruction": errors["reconstruction"], **{f"pred_{h}": errors[h] for h in HORIZONS},
           **{f"history_{h}": history[h] for h in HORIZONS}, "unaliased_exact": unaliased_exactness(env, model, test),
           **control, **{f"full_{k}": v for k, v in full_control.items() if k != "_trials"},
           "full_pred_1": prediction_errors(full_model, full_test, (1,))[1],
           "_trials": {**control["_trials"], **{f"full_{k}": v for k, v in full_control["_trials"].items()}}}
    if figure:
        row["_figure"] = {"latents": training_latents(model, train_data), "states": trajectories["lqr"]["states"][0],
                          "goal": goals[0]}
    return row


def moving_block(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Table 1 over the training seeds (SEEDS; one with `quick`): per model and seed the
    numbers of moving_block_job on the 500 test trajectories and 100 trials (100 and 30 with
    `quick`, whose models train for a quarter of the steps), and over the seeds their
    median, mean, range and bootstrap interval. `jobs` > 1 runs that many models at once in
    worker processes of one torch thread each (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds = training_seeds(quick)
    todo = [(kind, seed, quick, seed == seeds[0]) for seed in seeds for kind in KINDS]
    per_seed = {}
    for (kind, seed, *_), row in zip(todo, run_jobs(moving_block_job, todo, jobs, "Table 1", progress)):
        per_seed.setdefault(kind, {})[seed] = row
    _, test = recipe_data("moving_block")
    return {"task": "moving-block", "quick": quick, "seeds": list(seeds), "n_trials": 30 if quick else 100,
            "control": CONTROL, "encoder_floor": aliasing.encoder_floor(test[:100] if quick else test, 1),
            "per_seed": per_seed, "rows": {kind: over_seeds(runs) for kind, runs in per_seed.items()},
            "differences": contrasts(per_seed, ("lqr_mean", "mpc_mean")), "seconds": time.perf_counter() - start}


def moving_block_figures(results: dict, out: Path) -> list[Path]:
    """The latent spaces of the four models (first training seed) with the colour key of the
    states, and the first LQR trial of every model."""
    env, (train_data, _) = recipe_env("moving_block"), recipe_data("moving_block")
    states, seed = train_data.states.reshape(-1, 2), results["seeds"][0]
    drawn = {kind: runs[seed]["_figure"] for kind, runs in results["per_seed"].items()}
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.6), width_ratios=(1, 1, 1, 1, 0.7))
    for ax, (kind, figure) in zip(axes, drawn.items()):
        viz.plot_latent_space(figure["latents"], states, env, ax=ax, title=f"{NAMES[kind]}: training latents")
    viz.draw_colour_key(env, ax=axes[-1])
    fig.tight_layout()
    paths = [out / "moving_block_latents.png"]
    fig.savefig(paths[-1], dpi=80)
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
    for ax, (kind, figure) in zip(axes, drawn.items()):
        viz.plot_controlled_trajectory(env, {"states": figure["states"][None]}, 0, figure["goal"], ax=ax,
                                       title=f"{NAMES[kind]} + LQR, trial 0")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"The first of the Table 1 trials (training seed {seed}): the block's path from its start to an "
                 "unaliased goal")
    fig.tight_layout()
    paths.append(out / "moving_block_control.png")
    fig.savefig(paths[-1], dpi=80)
    plt.close("all")
    return paths


def latent_analysis(quick: bool = False, progress: bool = True) -> dict:
    """Fig. B.4 topology scores, Table 5 (noise sensitivity, AD vs VAD) and Table 4 (embedding
    cost, encoder vs decoder-only) on the moving-block models of the default training seed
    ($TVAD_SEED, else 0)."""
    start = time.perf_counter()
    seed = default_seed()
    models = {kind: task_model("moving_block", kind, seed, quick, progress) for kind in KINDS}
    train_data, test = recipe_data("moving_block")
    decoder_only = {kind: models[kind] for kind in ("ad", "vad")}
    observations = test.obs.reshape(-1, *models["ae"].obs_shape)
    return {"task": "latent-analysis", "quick": quick, "seed": seed,
            "topology": latent_topology(models, train_data, n_points=500 if quick else 1500),
            "noise": noise_sensitivity(decoder_only, n_entries=100 if quick else 500),
            "embedding": embedding_cost({"ae": models["ae"], **decoder_only}, observations,
                                        batch_sizes=(1, 10, 100) if quick else (1, 10, 100, 1000, 10000)),
            "seconds": time.perf_counter() - start, "_models": models, "_train": train_data}


def latent_figures(results: dict, out: Path) -> list[Path]:
    """Fig. B.4: for AD and VAD, the codebook coloured by state, the expected latents and the
    latents inferred from starts with 0.1 noise."""
    env, noise = recipe_env("moving_block"), results["noise"]
    states = results["_train"].states.reshape(-1, 2)
    level = noise["levels"].index(0.1) if 0.1 in noise["levels"] else len(noise["levels"]) // 2
    fig, axes = plt.subplots(2, 3, figsize=(11, 7))
    for row, kind in zip(axes, ("ad", "vad")):
        model = results["_models"][kind]
        codebook = model.codebook.mean.detach().numpy()
        viz.plot_latent_space(codebook, states, env, ax=row[0], title=f"{NAMES[kind]} codebook (colour: state)")
        row[1].scatter(*noise[kind]["_z_gth"].T, s=5, c="k", label="codebook entries searched from")
        row[1].set(title="expected latents", xlim=row[0].get_xlim(), ylim=row[0].get_ylim())
        row[2].scatter(*noise[kind]["_inferred"][level].T, s=5, c="tab:red", label="where the search ended")
        row[2].set(title=f"inferred from noise {noise['levels'][level]}", xlim=row[0].get_xlim(), ylim=row[0].get_ylim())
        for ax in row[1:]:
            ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = out / "latent_inference.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return [path]


ROD_CONTROL = rod_protocol.TABLE2
ROD_DIAMETERS = (20.0, 15.0, 30.0)          # mm: the training rod, then the two unseen ones
ROD_TEST_TRAJECTORIES = 100                 # of the 500 test trajectories, for the prediction errors
SENSORS = ("bubbles", "gelslim")


def rod_model(model, sensor: str, test) -> dict:
    """One trained model's numbers: prediction errors on `test`, and for every rod the mean
    and std of the final pose and imprint errors (and, under "_trials", each trial's)."""
    errors = prediction_errors(model, test)
    row = {"reconstruction": errors["reconstruction"], **{f"pred_{h}": errors[h] for h in HORIZONS}, "_trials": {}}
    for diameter in ROD_DIAMETERS:
        env = make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
        trials = rod_protocol.lqr_trials(env, model, **ROD_CONTROL)
        for key, errors in (("pose", trials.errors), ("imprint", rod_protocol.imprint_errors(env, trials))):
            name = f"{key}_{diameter:g}"
            row[f"{name}_mean"], row[f"{name}_std"] = float(errors.mean()), float(errors.std())
            row["_trials"][f"{name}_mean"] = errors
    return row


def rod_job(sensor: str, kind: str, seed: int, progress: bool = False) -> dict:
    """One model of the rod tables: trained (or loaded from the cache) and measured."""
    _, test = recipe_data(f"rod_{sensor}")
    model = pretrained(f"rod_{sensor}", kind, seed=seed, progress=progress)
    return rod_model(model, sensor, test[:ROD_TEST_TRAJECTORIES])


def run_jobs(job, todo: list, jobs: int, desc: str, progress: bool) -> list:
    """[job(*args) for args in todo], here (with `progress` passed on) or in `jobs` worker
    processes (spawned: one torch thread each), with a progress bar over the jobs."""
    bar = {"desc": desc, "total": len(todo), "disable": not progress}
    if jobs == 1:
        return [job(*args, progress=progress) for args in tqdm(todo, **bar)]
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(tqdm(pool.map(job, *zip(*todo)), **bar))


def by_seed(todo: list, rows: list) -> dict:
    """Rows of jobs (sensor, method, seed, ...) as {sensor: {method: {seed: row}}}."""
    out = {}
    for (sensor, method, seed, *_), row in zip(todo, rows):
        out.setdefault(sensor, {}).setdefault(method, {})[seed] = row
    return out


def seed_values(runs: dict, key: str) -> np.ndarray:
    """One number of the rows {seed: row} as (S, n): each seed's trials where the row keeps
    them under "_trials", else its one number (n = 1)."""
    return np.array([run.get("_trials", {}).get(key, [run[key]]) for run in runs.values()], dtype=float)


def over_seeds(runs: dict) -> dict:
    """{seed: row} -> {"median", "mean", "min", "max", "low", "high": {key: statistic}} for
    the rows' public numbers (keys not starting with "_"): statistics.summary over the seeds
    and, where the rows keep them, their trials."""
    keys = [key for key in next(iter(runs.values())) if not key.startswith("_")]
    out = {stat: {} for stat in ("median", "mean", "min", "max", "low", "high")}
    for key in keys:
        values = seed_values(runs, key)
        stats = summary(values) if np.isfinite(values).all() else dict.fromkeys(out, float("nan"))
        for stat, value in stats.items():
            out[stat][key] = value
    return out


def contrasts(per_method: dict, keys, reference: str = "vad") -> dict:
    """{key: {method: statistics.difference(reference, method)}} for the methods {method:
    {seed: row}} other than `reference` (absent when it is not among them)."""
    if reference not in per_method:
        return {}
    return {key: {method: difference(seed_values(per_method[reference], key), seed_values(runs, key))
                  for method, runs in per_method.items() if method != reference} for key in keys}


def rod(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Tables 2 and 6 for both sensors: the four models trained on the 20 mm rod with the
    training seeds SEEDS (one with `quick`), evaluated on rods of 20, 15 and 30 mm. Every
    number per seed, and per model its statistics over the seeds and trials (over_seeds).
    `jobs` > 1 trains and measures that many models at once, in worker processes of one torch
    thread each (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds = training_seeds(quick)
    todo = [(sensor, kind, seed) for seed in seeds for sensor in SENSORS for kind in KINDS]   # first seed first
    per_seed = by_seed(todo, run_jobs(rod_job, todo, jobs, "Tables 2 and 6", progress))
    summary_rows = {sensor: {kind: over_seeds(runs) for kind, runs in rows.items()} for sensor, rows in per_seed.items()}
    keys = [f"pose_{d:g}_mean" for d in ROD_DIAMETERS]
    return {"task": "rod", "quick": quick, "seeds": list(seeds), "control": ROD_CONTROL,
            "diameters": list(ROD_DIAMETERS), "per_seed": per_seed, "rows": summary_rows,
            "differences": {sensor: contrasts(rows, keys) for sensor, rows in per_seed.items()},
            "seconds": time.perf_counter() - start}


CARTPOLE = {"n_trials": 20, "max_steps": 200, "seed": 0}     # Table 3: 20 trials (paper), capped at 200 steps
CARTPOLE_QUICK = {"n_trials": 5, "max_steps": 50, "seed": 0}


def cartpole_row(result) -> dict:
    """Table 3's numbers from the cartpole's Trials: steps survived (mean, std; each trial's under
    "_trials"), the mean over trials of each trial's mean |pole angle| (rad), and how the
    trials ended."""
    ended = [reason or "cap" for reason in result.reasons]
    return {"steps_mean": float(result.steps.mean()), "steps_std": float(result.steps.std()),
            "angle": angle_error(result),
            **{why: ended.count(why) for why in ("slip", "drop", "cap")}, "_trials": {"steps_mean": result.steps}}


def cartpole_job(sensor: str, method: str, seed, protocol: dict, progress: bool = False) -> dict:
    """One row of Table 3: `method` (a model kind, with its training `seed`, or a reference)
    as the cartpole's low level under `protocol` (cartpole_trials' keyword arguments)."""
    env = make_env("cartpole", sensor=sensor)
    options = CARTPOLE_REFERENCES.get(method) or {"controller": pretrained(f"rod_{sensor}", method, seed=seed,
                                                                           progress=progress)}
    return cartpole_row(cartpole_trials(env, **options, **protocol))


def cartpole(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Table 3 for both sensors: the tactile cartpole with the rod world's four models (the
    training seeds SEEDS, one with `quick`) as the low level, and the references: the true
    pose ("oracle"), the true pose with Gaussian noise of std CARTPOLE_NOISE ("noisy
    oracle"), no correction ("none"). `quick`: 5 trials of at most 50 steps instead of 20 of
    at most 200. Every row per seed, and per method its statistics over the seeds and trials
    (over_seeds); `jobs` > 1 runs that many rows at once in worker processes (the numbers are
    the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    protocol, seeds = CARTPOLE_QUICK if quick else CARTPOLE, training_seeds(quick)
    todo = [(sensor, method, seed, protocol) for seed in seeds for sensor in SENSORS for method in KINDS]
    todo += [(sensor, method, None, protocol) for sensor in SENSORS for method in CARTPOLE_REFERENCES]
    per_seed = by_seed(todo, run_jobs(cartpole_job, todo, jobs, "Table 3", progress))
    rows = {sensor: {method: over_seeds(runs) for method, runs in methods.items()} for sensor, methods in per_seed.items()}
    return {"task": "cartpole", "quick": quick, "seeds": list(seeds), "protocol": protocol, "noise": CARTPOLE_NOISE,
            "per_seed": per_seed, "rows": rows,
            "differences": {sensor: contrasts(methods, ("steps_mean",)) for sensor, methods in per_seed.items()},
            "seconds": time.perf_counter() - start}


# `reproduce aliasing-cost`: what collapsing aliased states costs control. Each world as its
# protocol runs it; the cartpole's low level has no filter (the pushes are unknown to any dynamics).
BOUND_WORLDS = {
    "moving block": ("moving_block", {}, block_protocol),
    **{f"rod, {sensor}": ("rod", {"sensor": sensor}, rod_protocol) for sensor in SENSORS},
    **{f"rod with a collar, {sensor}": ("rod", {"sensor": sensor, "handle": "collar"}, rod_protocol) for sensor in SENSORS},
    **{f"cartpole, {sensor}": ("cartpole", {"sensor": sensor}, cartpole_protocol) for sensor in SENSORS},
    **{f"cartpole with a collar, {sensor}": ("cartpole", {"sensor": sensor, "handle": "collar"}, cartpole_protocol)
       for sensor in SENSORS},
}
BOUND_TRIALS = {"moving_block": {"n_trials": 100}, "rod": {"n_trials": 100}, "cartpole": {"n_trials": 20, "max_steps": 200}}
BOUND_TRIALS_QUICK = {"moving_block": {"n_trials": 25}, "rod": {"n_trials": 25}, "cartpole": {"n_trials": 3, "max_steps": 30}}
COLLAR_SEEDS = (0, 1, 2)                    # the training seeds of the collar tables (--quick: one)
HANDLES = ("plain", "collar")


def bound_row(world: str, knows: str, representative: str, quick: bool, progress: bool = False) -> dict:
    """One bound: the ideal controller that `knows` on BOUND_WORLDS[world]'s protocol: the
    share of trials that reached the goal, the mean final pose error, the mean steps survived."""
    name, settings, protocol = BOUND_WORLDS[world]
    options = (BOUND_TRIALS_QUICK if quick else BOUND_TRIALS)[name]
    trials = protocol.ideal_trials(make_env(name, **settings), knows, representative, **options)
    return {"reached": protocol.reached(trials), "error": float(trials.errors.mean()),
            "steps": float(trials.steps.mean()), **options}


def collar_row(sensor: str, handle: str, kind: str, seed: int, quick: bool, progress: bool = False) -> dict:
    """Table 2's protocol for one model of the rod with `handle` (its own recipe): the mean
    final pose error, the share within rod_protocol.TOLERANCE_MM, and of the failed trials the
    share that started where the imprint cannot tell the side of the goal."""
    recipe_name = f"rod_{sensor}" if handle == "plain" else f"rod_collar_{sensor}"
    env, model = recipe_env(recipe_name), pretrained(recipe_name, kind, seed=seed, progress=progress)
    trials = rod_protocol.lqr_trials(env, model, n_trials=10 if quick else ROD_CONTROL["n_trials"])
    failed = trials.errors > rod_protocol.TOLERANCE_MM
    blind = rod_protocol.two_sided(env, trials.trajectory["states"][:, 0])
    return {"error": float(trials.errors.mean()), "reached": rod_protocol.reached(trials),
            "failed_two_sided": float(blind[failed].mean()) if failed.any() else float("nan"),
            "two_sided_starts": float(blind.mean()), "_trials": {"error": trials.errors}}


def collar_cartpole_row(sensor: str, method: str, seed, protocol: dict, progress: bool = False) -> dict:
    """One row of Table 3 on the cartpole holding the collar: a model of the collar rod's recipe,
    a reference, or the perfect encoder; with the share of the poses its low level saw that are
    aliased along the rod."""
    env = make_env("cartpole", sensor=sensor, handle="collar")
    if method == "perfect encoder":
        options = {"controller": IdealController(env, "observation")}
    else:
        options = CARTPOLE_REFERENCES.get(method) or {
            "controller": pretrained(f"rod_collar_{sensor}", method, seed=seed, progress=progress)}
    trials = cartpole_trials(env, **options, **protocol)
    poses = trials.trajectory["poses"].reshape(-1, 3)
    seen = np.clip(poses[np.isfinite(poses).all(axis=1)], env.state_low, env.state_high)
    return {**cartpole_row(trials), "aliased_seen": float(aliasing.axis_aliasing(env, seen, 1).mean())}


def aliasing_cost(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """What aliasing costs control: the ideal controllers' bounds on every world (BOUND_WORLDS;
    state, observation and history, each acting on the nearest member or the mean), the four
    models on the plain rod and the rod with a collar (both sensors, COLLAR_SEEDS), and Table 3
    on the cartpole holding the collar. `quick`: fewer bound trials (BOUND_TRIALS_QUICK); the
    models of one seed and the bubbles sensor only, 10 rod trials, the cartpole's quick protocol."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds, sensors = ((default_seed(),), SENSORS[:1]) if quick else (COLLAR_SEEDS, SENSORS)
    bounds = [(world, knows, representative, quick) for world, (_, _, protocol) in BOUND_WORLDS.items()
              for knows in protocol.KNOWS for representative in REPRESENTATIVES
              if knows != "state" or representative == "nearest"]
    rows = run_jobs(bound_row, bounds, jobs, "bounds", progress)
    bound_rows = {}
    for (world, knows, representative, _), row in zip(bounds, rows):
        bound_rows.setdefault(world, {})[f"{knows}, {representative}" if knows != "state" else knows] = row
    rod_todo = [(sensor, handle, kind, seed, quick) for seed in seeds for sensor in sensors for handle in HANDLES
                for kind in KINDS]
    rod_rows = {}
    for (sensor, handle, kind, seed, _), row in zip(rod_todo, run_jobs(collar_row, rod_todo, jobs, "collar rod", progress)):
        rod_rows.setdefault(sensor, {}).setdefault(handle, {}).setdefault(kind, {})[seed] = row
    protocol = CARTPOLE_QUICK if quick else CARTPOLE
    pole_todo = [(sensor, method, seed, protocol) for seed in seeds for sensor in sensors for method in KINDS]
    pole_todo += [(sensor, method, None, protocol) for sensor in sensors
                  for method in ("oracle", "perfect encoder", "none")]
    pole = by_seed(pole_todo, run_jobs(collar_cartpole_row, pole_todo, jobs, "collar cartpole", progress))
    return {"task": "aliasing-cost", "quick": quick, "seeds": list(seeds), "bounds": bound_rows,
            "rod": {sensor: {handle: {kind: over_seeds(runs) for kind, runs in kinds.items()}
                             for handle, kinds in handles.items()} for sensor, handles in rod_rows.items()},
            "rod_per_seed": rod_rows, "tolerance_mm": rod_protocol.TOLERANCE_MM, "protocol": protocol,
            "noise": CARTPOLE_NOISE, "per_seed": pole,
            "rows": {sensor: {method: over_seeds(runs) for method, runs in methods.items()} for sensor, methods in pole.items()},
            "seconds": time.perf_counter() - start}


def public(value):
    """`value` without the keys that start with "_" (models, arrays for plots), for JSON."""
    if isinstance(value, dict):
        return {str(k): public(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [public(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


TASKS = {"moving-block": (moving_block, tables.table1, moving_block_figures),
         "latent-analysis": (latent_analysis, tables.latent_tables, latent_figures),
         "rod": (rod, tables.rod_tables, None),     # lesson 06 draws the rod world
         "cartpole": (cartpole, tables.table3, None),   # lesson 07 draws the cartpole
         "aliasing-cost": (aliasing_cost, tables.aliasing_cost_tables, None)}   # lesson 08 draws the bounds
PARALLEL = [task for task, (measure, _, _) in TASKS.items() if "jobs" in inspect.signature(measure).parameters]


def check_outputs(out, json_path) -> None:
    """ValueError naming the argument, before any work, when a folder for figures or a JSON
    file could not be written where asked."""
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise ValueError(f"--out must be a folder for the figures, but {out} is a file")
    if json_path is not None:
        path = Path(json_path)
        if path.is_dir():
            raise ValueError(f"--json must be a file name, but {json_path} is a folder")
        if not path.parent.is_dir():
            raise ValueError(f"--json: the folder {path.parent} of {json_path} does not exist")


def check_run(task: str, out, json_path, jobs: int) -> None:
    """ValueError naming the argument when `run` could not do what it is asked."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    check_count("jobs", jobs)
    if jobs != 1 and task not in PARALLEL:
        raise ValueError(f"jobs: task {task!r} runs in one process; only {PARALLEL} take jobs > 1")
    check_outputs(out, json_path)


def run(task: str, quick: bool, out, json_path, progress: bool = True, jobs: int = 1) -> dict:
    """Run a task, print its tables, write figures to `out` and the numbers to `json_path`;
    `jobs` > 1 (tasks that train many models) runs that many models at once. Every argument is
    checked before any work starts (check_run)."""
    check_run(task, out, json_path, jobs)
    measure, markdown, figures = TASKS[task]
    results = measure(quick=quick, progress=progress, **({"jobs": jobs} if jobs != 1 else {}))
    print(markdown(results))
    if out is not None and figures is not None:
        matplotlib.use("Agg")
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for path in figures(results, out):
            print(f"wrote {path}")
    if json_path is not None:
        with atomic_write(json_path, "w") as file:
            json.dump(public(results), file, indent=2)
        print(f"wrote {json_path}")
    print(f"took {results['seconds']:.0f} s")
    return results
