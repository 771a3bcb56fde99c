"""The moving block's protocol (paper Table 1): from random starts to unaliased goals, given to
the controller only as their observation, for 10 steps; the pose error in cells. Also what
`reproduce moving-block` and `reproduce latent-analysis` measure and print."""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from .. import aliasing, viz
from ..analysis import embedding_cost, latent_topology, noise_sensitivity, training_latents
from ..control import LQR, MPC, WEIGHTS_NOTE, unpack_weights
from ..evaluate import HORIZONS, history_errors, prediction_errors, unaliased_exactness
from ..ideal import ideal_control_trials
from ..models.latent_models import KINDS
from ..parallel import run_jobs
from ..recipes import default_seed, pretrained, recipe, recipe_data, recipe_env, recipe_weights, train_recipe, training_seeds
from ..results import by_method, contrasts
from ..settings import check_count
from ..tables import NAMES, beside, differences_table, milli, seeds_note, spread, table4, table5, topology_table
from ..tasks import Task
from ..trials import Trials, control_trials, starts_and_goals

TABLE1 = {"n_trials": 100, "steps": 10, "mpc_horizon": 10, "seed": 0}


def controller(model, name: str, r: float = 0.1, horizon: int = TABLE1["mpc_horizon"], Q=None, R=None):
    """The Table 1 controller `name` ("lqr": clipped LQR, "mpc": box-constrained MPC over
    `horizon` steps) of a model, with Q (default I) and R (default r I)."""
    if name not in ("lqr", "mpc"):
        raise ValueError(f"controller must be 'lqr' or 'mpc', got {name!r}")
    return LQR(model, Q=Q, R=R, r=r) if name == "lqr" else MPC(model, horizon=horizon, Q=Q, R=R, r=r)


def lqr_trials(env, model, name: str = "lqr", n_trials: int = TABLE1["n_trials"], steps: int = TABLE1["steps"],
               seed: int = TABLE1["seed"], weights=None) -> Trials:
    """Table 1's trials of `model` with the controller `name` ("lqr" or "mpc") on `env`,
    weighted by `weights` (Q, R) (the tables pass recipe_weights) or else by Q = I, R = 0.1 I."""
    Q, R = unpack_weights(weights)
    return control_trials(env, model, controller(model, name, Q=Q, R=R), n_trials, steps, seed)


KNOWS = ("state", "observation", "history")       # what the ideal controllers may know here
WORLD = "moving_block"
BOUNDS = {"moving block": {}}                     # `reproduce aliasing-cost`: the worlds bounded, their settings
BOUND_TRIALS, BOUND_TRIALS_QUICK = {"n_trials": 100}, {"n_trials": 25}


def ideal_trials(env, knows: str, representative: str = "nearest", n_trials: int = TABLE1["n_trials"],
                 seed: int = TABLE1["seed"]) -> Trials:
    """Table 1's trials with an ideal controller (tvad_mini.ideal)."""
    return ideal_control_trials(env, knows, n_trials, TABLE1["steps"], seed, representative)


def reached(trials: Trials) -> float:
    """The protocol's success: the fraction of trials that end exactly on the goal."""
    return trials.within(0.0)


# `python -m tvad_mini reproduce moving-block` and `latent-analysis` (tvad_mini.reproduce).


def on_goal(errors: np.ndarray) -> float:
    """The share of trials that ended exactly on the goal."""
    return float(np.mean(errors == 0))


def task_model(name: str, kind: str, seed: int, quick: bool, progress: bool):
    """The model of recipe `name` and `kind` with training seed `seed`; with `quick`, trained for
    a quarter of the recipe's steps (not cached, not the reference numbers)."""
    if not quick:
        return pretrained(name, kind, seed=seed, progress=progress)
    return train_recipe(name, kind, seed, progress, steps=max(1, recipe(name, kind, seed)["train"]["steps"] // 4))


def table1_job(kind: str, seed: int, quick: bool, figure: bool, progress: bool = False) -> tuple[dict, dict | None]:
    """One model's Table 1 numbers (and its full-window twin's): prediction errors from embed(x_t)
    and from the tracker (history), one-step exactness, each trial's final error with LQR and
    MPC, from random starts to unaliased goals. With `figure`, also what table1_figures draws."""
    env, full = recipe_env("moving_block"), recipe_env("moving_block_full")
    model, full_model = (task_model(name, kind, seed, quick, progress) for name in ("moving_block", "moving_block_full"))
    (train_data, test), (_, full_test) = recipe_data("moving_block"), recipe_data("moving_block_full")
    if quick:
        test, full_test = test[:100], full_test[:100]
    n_trials = 30 if quick else TABLE1["n_trials"]
    errors, history = prediction_errors(model, test), history_errors(model, test)
    weights, full_weights = recipe_weights("moving_block", model), recipe_weights("moving_block_full", full_model)
    trials = {name: lqr_trials(env, model, name, n_trials, weights=weights) for name in ("lqr", "mpc")}
    row = {"reconstruction": errors["reconstruction"], **{("prediction", h): errors[h] for h in HORIZONS},
           **{("history", h): history[h] for h in HORIZONS}, "unaliased_exact": unaliased_exactness(env, model, test),
           **{name: result.errors for name, result in trials.items()},
           "full_lqr": lqr_trials(full, full_model, "lqr", n_trials, weights=full_weights).errors,
           "full_prediction_1": prediction_errors(full_model, full_test, (1,))[1]}
    if not figure:
        return row, None
    goals = starts_and_goals(env, n_trials, seed=TABLE1["seed"])[1]
    return row, {"latents": training_latents(model, train_data), "states": trials["lqr"].trajectory["states"][0],
                 "goal": goals[0]}


def table1(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """Table 1 over the training seeds (SEEDS; one with `quick`): per model a Measured of
    table1_job's numbers on the 500 test trajectories and 100 trials (100 and 30 with `quick`,
    whose models train for a quarter of the steps). `jobs` > 1 runs that many models at once
    in worker processes of one torch thread each (the numbers are the same)."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds = training_seeds(quick)
    todo = [(kind, seed, quick, seed == seeds[0]) for seed in seeds for kind in KINDS]
    done = run_jobs(table1_job, todo, jobs, "Table 1", progress)
    methods = by_method([("moving block", kind, seed) for kind, seed, *_ in todo], [row for row, _ in done])["moving block"]
    _, test = recipe_data("moving_block")
    return {"task": "moving-block", "quick": quick, "seeds": list(seeds), "n_trials": 30 if quick else TABLE1["n_trials"],
            "control": TABLE1, "encoder_floor": aliasing.encoder_floor(test[:100] if quick else test, 1),
            "methods": methods, "differences": contrasts(methods, ("lqr", "mpc")),
            "_figures": {kind: figure for (kind, *_), (_, figure) in zip(todo, done) if figure is not None},
            "seconds": time.perf_counter() - start}


# The paper's Table 1 (moving block): pose errors in cells, errors per-pixel MSE.
PAPER_TABLE1 = {
    "ae": {"lqr": 2.13, "lqr std": 4.36, "reconstruction": 2.21e-3, 1: 21.19e-3, 5: 318.4e-3, 10: 1045.3e-3},
    "e2c": {"lqr": 4.01, "lqr std": 3.02, "reconstruction": 7.07e-2, 1: 102.4e-3, 5: 110.6e-3, 10: 107.7e-3},
    "ad": {"lqr": 2.90, "lqr std": 3.22, "reconstruction": 2.41e-7, 1: 2.231e-3, 5: 40.57e-3, 10: 78.77e-3},
    "vad": {"lqr": 0.53, "lqr std": 2.37, "reconstruction": 1.14e-5, 1: 0.726e-3, 5: 30.74e-3, 10: 62.96e-3},
}


def table1_tables(results: dict) -> str:
    """Table 1 in the paper's layout with the paper's numbers in brackets, each cell over the
    training seeds (tables.spread), then the columns the paper does not have (medians over the
    seeds): errors from the tracker's latent (history), one-step exactness where nothing is
    aliased, MPC, the ablation with a sensor that sees the whole grid, and which differences
    between VAD and the others are outside the noise of seeds and trials."""
    methods, two, sci = results["methods"], "{:.2f}".format, "{:.2e}".format

    def cell(kind, metric, fmt, paper_key=None, per_seed=None):
        paper = PAPER_TABLE1.get(kind, {}).get(metric if paper_key is None else paper_key)
        return beside(spread(methods[kind].summary(metric, per_seed), fmt), None if paper is None else fmt(paper))

    lines = [seeds_note(results), "",
             "| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step "
             "| 5 step | 10 step |", "|---|---|---|---|---|---|---|"]
    for kind in methods:
        lines.append(f"| {NAMES[kind]} | {cell(kind, 'lqr', two)} | {cell(kind, 'lqr', two, 'lqr std', np.std)} "
                     f"| {cell(kind, 'reconstruction', sci)} | "
                     + " | ".join(cell(kind, ("prediction", h), milli, h) for h in HORIZONS) + " |")
    lines += ["", "Medians over the seeds:", "",
              "| Method | Prediction with history 1 step | 5 step | 10 step | one step exact, unaliased x_t "
              "| LQR on goal | MPC Pose Error Mean | MPC Std | MPC on goal |", "|---|---|---|---|---|---|---|---|---|"]
    for kind, measured in methods.items():
        def median(metric, per_seed=None):
            return measured.summary(metric, per_seed).median
        lines.append(f"| {NAMES[kind]} | " + " | ".join(milli(median(("history", h))) for h in HORIZONS)
                     + f" | {median('unaliased_exact'):.1%} | {median('lqr', on_goal):.0%} | {median('mpc'):.2f} "
                     f"| {median('mpc', np.std):.2f} | {median('mpc', on_goal):.0%} |")
    lines += ["", "Ablation: the same recipes trained for a sensor that sees the whole 20 x 20 grid (no two states alike; "
              "medians over the seeds):", "",
              "| Method | LQR Pose Error Mean, 12 x 8 window | on goal | full window | on goal | Prediction Error 1 step, "
              "full window |", "|---|---|---|---|---|---|"]
    for kind, measured in methods.items():
        def median(metric, per_seed=None):
            return measured.summary(metric, per_seed).median
        lines.append(f"| {NAMES[kind]} | {median('lqr'):.2f} | {median('lqr', on_goal):.0%} | {median('full_lqr'):.2f} "
                     f"| {median('full_lqr', on_goal):.0%} | {milli(median('full_prediction_1'))} |")
    if results.get("differences"):
        lines += ["", "Differences of the mean pose error [cells], VAD against each other model:", "",
                  differences_table({name.upper(): gaps for name, gaps in results["differences"].items()}, two, "cells")]
    lines.append(f"\nPose errors in cells (Manhattan) after {results['control']['steps']} steps ({WEIGHTS_NOTE}) over "
                 f"{results['n_trials']} trials per seed; errors are per-pixel MSE on the test trajectories; the encoder "
                 f"floor (the smallest 1-step error from x_t alone) is {milli(results['encoder_floor'])}.")
    return "\n".join(lines)


def table1_figures(results: dict, out: Path) -> list[Path]:
    """The latent spaces of the four models (first training seed) with the colour key of the
    states, and the first LQR trial of every model."""
    env, (train_data, _) = recipe_env("moving_block"), recipe_data("moving_block")
    states, seed, drawn = train_data.states.reshape(-1, 2), results["seeds"][0], results["_figures"]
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
    ($TVAD_SEED, else 0), in one process (Table 4 times it)."""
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


def latent_tables(results: dict) -> str:
    """The three tables of `reproduce latent-analysis`."""
    return "\n\n".join(["## Latent topology (Fig. B.4)", topology_table(results["topology"]),
                         "## Table 5: noise sensitivity", table5(results["noise"]),
                         "## Table 4: embedding cost", table4(results["embedding"])])


def latent_figures(results: dict, out: Path) -> list[Path]:
    """Fig. B.4: for AD and VAD, the codebook coloured by state, the expected latents and the
    latents inferred from starts with 0.1 noise."""
    env, noise = recipe_env("moving_block"), results["noise"]
    states = results["_train"].states.reshape(-1, 2)
    level = noise["levels"].index(0.1) if 0.1 in noise["levels"] else len(noise["levels"]) // 2
    fig, axes = plt.subplots(2, 3, figsize=(11, 7))
    for row, kind in zip(axes, ("ad", "vad")):
        codebook = results["_models"][kind].codebook.mean.detach().numpy()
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


TASKS = {"moving-block": Task(table1, table1_tables, "Table 1 with LQR and MPC rows", table1_figures,
                               recipes=("moving_block", "moving_block_full")),
         "latent-analysis": Task(latent_analysis, latent_tables, "Fig. B.4, Tables 4 and 5", latent_figures,
                                 parallel=False, recipes=("moving_block",))}
