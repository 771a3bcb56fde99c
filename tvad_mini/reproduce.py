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
from .control import LQR, MPC
from .evaluate import history_errors, prediction_errors, unaliased_exactness
from .models import make_model
from .recipes import pretrained, recipe, recipe_data, recipe_env
from .settings import check_count
from .tables import NAMES
from .training import TrainConfig, train
from .envs import make_env
from .trials import cartpole_trials, closed_loop, control_trials, rod_lqr_trials

KINDS = ("ae", "e2c", "ad", "vad")
CONTROL = {"steps": 10, "r": 0.1, "mpc_horizon": 10, "seed": 0}
HORIZONS = (1, 5, 10)


def task_models(task: str, quick: bool, progress: bool) -> dict:
    """The four reference models of `task`; with `quick`, trained for a quarter of the recipe's
    steps (not cached, not the reference numbers)."""
    if not quick:
        return {kind: pretrained(task, kind, progress=progress) for kind in KINDS}
    env, (train_data, _) = recipe_env(task), recipe_data(task)
    models = {}
    for kind in KINDS:
        spec = recipe(task, kind)
        models[kind] = make_model(kind, env, **spec["config"])
        config = TrainConfig.make(**spec["train"])
        train(models[kind], train_data, seed=spec["seed"], progress=progress, config=config,
              steps=max(1, config.steps // 4))
    return models


def control_row(env, model, starts, goals, controllers=("lqr", "mpc")) -> tuple[dict, dict]:
    """Closed-loop pose errors of `model` from starts to goals with each controller:
    ({"lqr_mean", "lqr_std", "lqr_success", ...}, {controller: trajectory})."""
    row, trajectories = {}, {}
    for name in controllers:
        controller = LQR(model, r=CONTROL["r"]) if name == "lqr" else \
            MPC(model, horizon=CONTROL["mpc_horizon"], r=CONTROL["r"])
        result = closed_loop(env, model, controller, starts, goals, CONTROL["steps"], seed=CONTROL["seed"])
        row[f"{name}_mean"], row[f"{name}_std"] = float(result.errors.mean()), float(result.errors.std())
        row[f"{name}_success"] = result.success_rate
        trajectories[name] = result.trajectory
    return row, trajectories


def moving_block(quick: bool = False, progress: bool = True) -> dict:
    """Table 1 on the 500 test trajectories: LQR (and MPC) pose errors after 10 steps from
    random starts to unaliased goals; reconstruction and 1/5/10-step prediction errors from
    embed(x_t) and from the tracker's latent (history); one-step exactness where nothing is
    aliased; and the ablation with a sensor that sees the whole grid (no aliasing)."""
    start = time.perf_counter()
    env, full = recipe_env("moving_block"), recipe_env("moving_block_full")
    models = task_models("moving_block", quick, progress)
    full_models = task_models("moving_block_full", quick, progress)
    _, test = recipe_data("moving_block")
    _, full_test = recipe_data("moving_block_full")
    if quick:
        test, full_test = test[:100], full_test[:100]
    n_trials = 30 if quick else 100
    starts, goals = control_trials(env, n_trials, seed=CONTROL["seed"])
    full_starts, full_goals = control_trials(full, n_trials, seed=CONTROL["seed"])
    rows, trajectories = {}, {}
    for kind in tqdm(KINDS, desc="Table 1", disable=not progress):
        model = models[kind]
        errors, history = prediction_errors(model, test), history_errors(model, test)
        row = {"reconstruction": errors["reconstruction"], **{f"pred_{h}": errors[h] for h in HORIZONS},
               **{f"history_{h}": history[h] for h in HORIZONS},
               "unaliased_exact": unaliased_exactness(env, model, test)}
        control, trajectories[kind] = control_row(env, model, starts, goals)
        full_control, _ = control_row(full, full_models[kind], full_starts, full_goals, controllers=("lqr",))
        rows[kind] = {**row, **control, **{f"full_{k}": v for k, v in full_control.items()},
                      "full_pred_1": prediction_errors(full_models[kind], full_test, (1,))[1]}
    return {"task": "moving-block", "quick": quick, "n_trials": n_trials, "control": CONTROL,
            "encoder_floor": aliasing.encoder_floor(test, 1), "rows": rows,
            "seconds": time.perf_counter() - start, "_models": models, "_trajectories": trajectories,
            "_goals": goals}


def moving_block_figures(results: dict, out: Path) -> list[Path]:
    """The latent spaces of the four models with the colour key of the states, and the first
    LQR trial of every model."""
    env, (train_data, _) = recipe_env("moving_block"), recipe_data("moving_block")
    states = train_data.states.reshape(-1, 2)
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.6), width_ratios=(1, 1, 1, 1, 0.7))
    for ax, (kind, model) in zip(axes, results["_models"].items()):
        viz.plot_latent_space(training_latents(model, train_data), states, env, ax=ax,
                              title=f"{NAMES[kind]}: training latents")
    viz.draw_colour_key(env, ax=axes[-1])
    fig.tight_layout()
    paths = [out / "moving_block_latents.png"]
    fig.savefig(paths[-1], dpi=80)
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
    for ax, kind in zip(axes, results["_models"]):
        viz.plot_controlled_trajectory(env, results["_trajectories"][kind]["lqr"], 0, results["_goals"][0], ax=ax,
                                       title=f"{NAMES[kind]} + LQR, trial 0")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("The first of the Table 1 trials: the block's path from its start to an unaliased goal")
    fig.tight_layout()
    paths.append(out / "moving_block_control.png")
    fig.savefig(paths[-1], dpi=80)
    plt.close("all")
    return paths


def latent_analysis(quick: bool = False, progress: bool = True) -> dict:
    """Fig. B.4 topology scores, Table 5 (noise sensitivity, AD vs VAD) and Table 4 (embedding
    cost, encoder vs decoder-only) on the moving-block models."""
    start = time.perf_counter()
    models = task_models("moving_block", quick, progress)
    train_data, test = recipe_data("moving_block")
    decoder_only = {kind: models[kind] for kind in ("ad", "vad")}
    observations = test.obs.reshape(-1, *models["ae"].obs_shape)
    return {"task": "latent-analysis", "quick": quick,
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


ROD_CONTROL = {"steps": 20, "r": 0.1, "n_trials": 50, "seed": 0}
ROD_DIAMETERS = (20.0, 15.0, 30.0)          # mm: the training rod, then the two unseen ones
ROD_SEEDS = (0, 1, 2)
ROD_TEST_TRAJECTORIES = 100                 # of the 500 test trajectories, for the prediction errors
SENSORS = ("bubbles", "gelslim")


def rod_model(model, sensor: str, test) -> dict:
    """One trained model's numbers: prediction errors on `test`, and for every rod the mean
    and std of the final pose and imprint errors."""
    errors = prediction_errors(model, test)
    row = {"reconstruction": errors["reconstruction"], **{f"pred_{h}": errors[h] for h in HORIZONS}}
    for diameter in ROD_DIAMETERS:
        trial = rod_lqr_trials(model, sensor, diameter, **ROD_CONTROL)
        for key in ("pose", "imprint"):
            row[f"{key}_{diameter:g}_mean"], row[f"{key}_{diameter:g}_std"] = float(trial[key].mean()), float(trial[key].std())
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


def over_seeds(runs: dict) -> dict:
    """{seed: row} -> {"median", "min", "max": {key: statistic over the seeds}} of the rows'
    public numbers (keys not starting with "_")."""
    first = next(iter(runs.values()))
    values = {key: np.array([run[key] for run in runs.values()], dtype=float) for key in first if not key.startswith("_")}
    return {stat: {key: float(f(v)) for key, v in values.items()}
            for stat, f in (("median", np.median), ("min", np.min), ("max", np.max))}


def rod(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Tables 2 and 6 for both sensors: the four models trained on the 20 mm rod with seeds
    0, 1, 2 (seed 0 with `quick`), evaluated on rods of 20, 15 and 30 mm. Every number per
    seed, and per model its median over the seeds ("median") and their range ("min", "max").
    `jobs` > 1 trains and measures that many models at once, in worker processes of one torch
    thread each (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds = ROD_SEEDS[:1] if quick else ROD_SEEDS
    todo = [(sensor, kind, seed) for seed in seeds for sensor in SENSORS for kind in KINDS]   # seed 0 first
    per_seed = by_seed(todo, run_jobs(rod_job, todo, jobs, "Tables 2 and 6", progress))
    summary = {sensor: {kind: over_seeds(runs) for kind, runs in rows.items()} for sensor, rows in per_seed.items()}
    return {"task": "rod", "quick": quick, "seeds": list(seeds), "control": ROD_CONTROL,
            "diameters": list(ROD_DIAMETERS), "per_seed": per_seed, "rows": summary,
            "seconds": time.perf_counter() - start}


CARTPOLE = {"n_trials": 20, "max_steps": 200, "seed": 0}     # Table 3: 20 trials (paper), capped at 200 steps
CARTPOLE_QUICK = {"n_trials": 5, "max_steps": 50, "seed": 0}
CARTPOLE_NOISE = (2.0, 5.0, 0.1)            # mm, mm, rad: the noisy oracle's pose error (std)
CARTPOLE_REFERENCES = {"oracle": {"controller": "oracle"}, "none": {"controller": "none"},
                       "noisy oracle": {"controller": "oracle", "pose_noise": CARTPOLE_NOISE}}


def cartpole_row(result) -> dict:
    """Table 3's numbers from a CartpoleResult: steps survived (mean, std), the mean over
    trials of each trial's mean |pole angle| (rad), and how the trials ended."""
    ended = [reason or "cap" for reason in result.reasons]
    return {"steps_mean": float(result.steps.mean()), "steps_std": float(result.steps.std()),
            "angle": float(np.nanmean(result.mean_angles)) if np.isfinite(result.mean_angles).any() else float("nan"),
            **{why: ended.count(why) for why in ("slip", "drop", "cap")}, "_result": result}


def cartpole_job(sensor: str, method: str, seed, protocol: dict, progress: bool = False) -> dict:
    """One row of Table 3: `method` (a model kind, with its training `seed`, or a reference)
    as the cartpole's low level under `protocol` (cartpole_trials' keyword arguments)."""
    env = make_env("cartpole", sensor=sensor)
    options = CARTPOLE_REFERENCES.get(method) or {"controller": pretrained(f"rod_{sensor}", method, seed=seed,
                                                                           progress=progress)}
    return cartpole_row(cartpole_trials(env, **options, **protocol))


def cartpole(quick: bool = False, progress: bool = True, jobs: int = 1, protocol: dict | None = None,
             seeds=None) -> dict:
    """Table 3 for both sensors: the tactile cartpole with the rod world's four models (training
    seeds 0, 1, 2; seed 0 with `quick`) as the low level, and the references: the true pose
    ("oracle"), the true pose with Gaussian noise of std CARTPOLE_NOISE ("noisy oracle"), no
    correction ("none"). `quick`: 5 trials of at most 50 steps instead of 20 of at most 200.
    `protocol` (cartpole_trials' n_trials, max_steps, seed) and `seeds` replace these choices.
    Every row per seed, and per method its median over the seeds and their range; `jobs` > 1
    runs that many rows at once in worker processes (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    protocol = protocol or (CARTPOLE_QUICK if quick else CARTPOLE)
    seeds = tuple(seeds) if seeds is not None else ROD_SEEDS[:1] if quick else ROD_SEEDS
    todo = [(sensor, method, seed, protocol) for seed in seeds for sensor in SENSORS for method in KINDS]
    todo += [(sensor, method, None, protocol) for sensor in SENSORS for method in CARTPOLE_REFERENCES]
    per_seed = by_seed(todo, run_jobs(cartpole_job, todo, jobs, "Table 3", progress))
    summary = {sensor: {method: over_seeds(runs) for method, runs in rows.items()} for sensor, rows in per_seed.items()}
    return {"task": "cartpole", "quick": quick, "seeds": list(seeds), "protocol": protocol, "noise": CARTPOLE_NOISE,
            "per_seed": per_seed, "rows": summary, "seconds": time.perf_counter() - start}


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
         "cartpole": (cartpole, tables.table3, None)}   # lesson 07 draws the cartpole
PARALLEL = [task for task, (measure, _, _) in TASKS.items() if "jobs" in inspect.signature(measure).parameters]


def run(task: str, quick: bool, out, json_path, progress: bool = True, jobs: int = 1) -> dict:
    """Run a task, print its tables, write figures to `out` and the numbers to `json_path`;
    `jobs` > 1 (tasks that train many models: rod) runs that many models at once."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    measure, markdown, figures = TASKS[task]
    if jobs != 1 and task not in PARALLEL:
        raise ValueError(f"jobs: task {task!r} runs in one process; only {PARALLEL} take jobs > 1")
    results = measure(quick=quick, progress=progress, **({"jobs": jobs} if jobs != 1 else {}))
    print(markdown(results))
    if out is not None and figures is not None:
        matplotlib.use("Agg")
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        for path in figures(results, out):
            print(f"wrote {path}")
    if json_path is not None:
        Path(json_path).write_text(json.dumps(public(results), indent=2))
        print(f"wrote {json_path}")
    print(f"took {results['seconds']:.0f} s")
    return results
