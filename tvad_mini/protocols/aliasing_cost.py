"""`python -m tvad_mini reproduce aliasing-cost`: what collapsing aliased states costs control,
across the worlds. The ideal controllers' bounds on every world protocol's BOUNDS, the four
models on the plain rod and the rod with a collar, and Table 3 on the cartpole holding the
collar, with the share of aliased poses each low level saw."""
from __future__ import annotations

import time

import numpy as np

from .. import aliasing
from ..envs import make_env
from ..envs.rod import SENSORS
from ..ideal import REPRESENTATIVES, IdealController
from ..models.latent_models import KINDS
from ..parallel import run_jobs
from ..analysis.chart import chart_metrics
from ..control import WEIGHTS_NOTE
from ..recipes import default_seed, pretrained, recipe_chart_measure, recipe_data, recipe_env, recipe_weights
from ..results import by_method
from ..settings import check_count
from ..tables import CHART_NOTE, NAMES, bounds_table, chart_table, spread
from ..tasks import Task
from ..tracking import TRACKER
from . import cartpole, rod, world_protocols

SEEDS = (0, 1, 2)                   # the training seeds of the model tables (--quick: one)
HANDLES = ("plain", "collar")
# The models' rod trials start where the ideal controllers' do (rod.BOUND_TRIALS, Table 2's seed).
ROD_TRIALS, ROD_TRIALS_QUICK = rod.BOUND_TRIALS["n_trials"], 10
# The rod rows' tracker is told where the world's box cut a move short (TrackerConfig.walls): on
# the collar rod the side of the collar that the imprint hides shows there first
# (benchmarks/bench_walls.py measures it with and without). The goal's latent is searched for
# 200 steps without an early stop (goal_steps): the bubbles' seed-1 collar VAD trained with one
# tangent round held the goal's region more than once, and the early-stopped search ended in a
# worse-fitting copy from each of 6 search seeds (BCE 297-299, against 285 from all 6 with
# goal_steps; `python benchmarks/bench_goal.py rod_collar_bubbles --seed 1 --load PATH`), and
# every trial steered there. The recipe's three rounds join those copies (envs/rod.py).
ROD_TRACKER = TRACKER.replace(walls=True, goal_steps=200)


def bounded_worlds() -> dict:
    """{label: (protocol module, world settings)} of every world protocol's BOUNDS."""
    return {label: (protocol, settings) for protocol in world_protocols() for label, settings in protocol.BOUNDS.items()}


def bound_row(world: str, knows: str, representative: str, quick: bool, progress: bool = False) -> dict:
    """One bound: the ideal controller that `knows`, on `world`'s protocol (bounded_worlds):
    the share of trials that reached the goal, the mean final pose error (and its unit), the mean
    steps survived."""
    protocol, settings = bounded_worlds()[world]
    options = protocol.BOUND_TRIALS_QUICK if quick else protocol.BOUND_TRIALS
    env = make_env(protocol.WORLD, **settings)
    trials = protocol.ideal_trials(env, knows, representative, **options)
    return {"reached": protocol.reached(trials), "error": float(trials.errors.mean()), "unit": env.error_unit,
            "steps": float(trials.steps.mean()), **options}


def collar_row(sensor: str, handle: str, kind: str, seed: int, quick: bool, progress: bool = False) -> dict:
    """Table 2's protocol (tracked with ROD_TRACKER) for one model of the rod with `handle` (its
    own recipe): each trial's final pose error ("error", mm), whether it reached the goal (within
    rod.TOLERANCE_MM), of the failed trials the share that started where the imprint cannot tell
    the side of the goal (two-sided), and what the model believed at the first step
    (rod.first_step_beliefs): from two-sided starts the share whose candidates lie on both sides
    of the goal, from the others the share whose latent is placed within rod.TOLERANCE_MM of the
    true y and, of those further than that from the goal, the share whose first move along the
    rod points towards it; and what the model's chart carries (analysis.chart_metrics)."""
    name = f"rod_{sensor}" if handle == "plain" else f"rod_collar_{sensor}"
    env, model = recipe_env(name), pretrained(name, kind, seed=seed, progress=progress)
    trials = rod.lqr_trials(env, model, n_trials=ROD_TRIALS_QUICK if quick else ROD_TRIALS, tracker=ROD_TRACKER,
                            weights=recipe_weights(name, model))
    failed = trials.errors > rod.TOLERANCE_MM
    starts = trials.trajectory["states"][:, 0]
    blind = rod.two_sided(env, starts)
    away = ~blind & (np.abs(starts[:, 1] - env.goal_state[1]) > rod.TOLERANCE_MM)
    beliefs = rod.first_step_beliefs(env, model, recipe_data(name)[0], trials)
    return {"error": trials.errors, "reached": ~failed, "failed_two_sided": share_of(blind, failed),
            "two_sided_starts": blind, "both_sides": share_of(beliefs["both_sides"], blind),
            "knows_y": share_of(beliefs["knows_y"], ~blind), "towards": share_of(beliefs["towards"], away),
            **chart_metrics(recipe_chart_measure(model, name))}


def share_of(flags: np.ndarray, where: np.ndarray) -> float:
    """The share of `flags` (n,) bool that are set among the trials `where` (n,) bool; NaN where none."""
    return float(flags[where].mean()) if where.any() else float("nan")


def collar_cartpole_row(sensor: str, method: str, seed, protocol: dict, progress: bool = False) -> dict:
    """One row of Table 3 on the cartpole holding the collar: a model of the collar rod's recipe,
    a reference, or the perfect encoder; with the share of the poses its low level saw that are
    aliased along the rod."""
    env = make_env("cartpole", sensor=sensor, handle="collar")
    if method == "perfect encoder":
        options = {"controller": IdealController(env, "observation")}
    else:
        options = cartpole.low_level(method, seed, f"rod_collar_{sensor}", progress)
    trials = cartpole.cartpole_trials(env, **options, **protocol)
    poses = trials.trajectory["poses"].reshape(-1, 3)
    seen = np.clip(poses[np.isfinite(poses).all(axis=1)], env.state_low, env.state_high)
    return {**cartpole.trials_row(trials), "aliased_seen": float(aliasing.axis_aliasing(env, seen, 1).mean())}


def aliasing_cost(quick: bool = False, progress: bool = True, jobs: int = 1) -> dict:
    """What aliasing costs control: the ideal controllers' bounds on every bounded world (state,
    observation and history where the protocol allows, each acting on the nearest member or the
    mean), the four models on the plain rod and the rod with a collar (both sensors, SEEDS), and
    Table 3 on the cartpole holding the collar. `quick`: each protocol's BOUND_TRIALS_QUICK; the
    models of one seed and the bubbles sensor only, 10 rod trials, the cartpole's quick protocol."""
    check_count("jobs", jobs)
    start = time.perf_counter()
    seeds, sensors = ((default_seed(),), list(SENSORS)[:1]) if quick else (SEEDS, list(SENSORS))
    bounds = [(world, knows, representative, quick) for world, (protocol, _) in bounded_worlds().items()
              for knows in protocol.KNOWS for representative in REPRESENTATIVES
              if knows != "state" or representative == "nearest"]
    bound_rows = {}
    for (world, knows, representative, _), row in zip(bounds, run_jobs(bound_row, bounds, jobs, "bounds", progress)):
        bound_rows.setdefault(world, {})[f"{knows}, {representative}" if knows != "state" else knows] = row
    rod_todo = [(sensor, handle, kind, seed, quick) for seed in seeds for sensor in sensors for handle in HANDLES
                for kind in KINDS]
    rod_rows = run_jobs(collar_row, rod_todo, jobs, "collar rod", progress)
    models = by_method([((sensor, handle), kind, seed) for sensor, handle, kind, seed, _ in rod_todo], rod_rows)
    protocol = cartpole.TABLE3_QUICK if quick else cartpole.TABLE3
    pole_todo = [(sensor, method, seed, protocol) for seed in seeds for sensor in sensors for method in KINDS]
    pole_todo += [(sensor, method, None, protocol) for sensor in sensors for method in ("oracle", "perfect encoder", "none")]
    pole = by_method([job[:3] for job in pole_todo], run_jobs(collar_cartpole_row, pole_todo, jobs, "collar cartpole",
                                                              progress))
    return {"task": "aliasing-cost", "quick": quick, "seeds": list(seeds), "bounds": bound_rows,
            "rod": {sensor: {handle: models[(sensor, handle)] for handle in HANDLES} for sensor in sensors},
            "tolerance_mm": rod.TOLERANCE_MM, "protocol": protocol, "cartpole": pole,
            "seconds": time.perf_counter() - start}


def collar_table(rows: dict) -> str:
    """{handle: {kind: Measured}} of one sensor -> per model, on each rod, the mean final pose
    error (tables.spread over the seeds), each seed's share of trials that reached the goal and,
    on the collar, the share of the failed trials that started where the imprint hides the side
    (the median over the seeds with failed trials; "-" where none has one)."""
    two, share = "{:.2f}".format, lambda value: "-" if np.isnan(value) else f"{value:.0%}"
    per_seed = lambda measured: " / ".join(share(v) for v in measured.values("reached").mean(axis=1))
    lines = ["| Method | plain rod: error [mm] | reached, per seed | collar: error [mm] | reached, per seed | "
             "failed trials from two-sided starts |", "|---" * 6 + "|"]
    for kind in rows["collar"]:
        plain, collar = rows["plain"][kind], rows["collar"][kind]
        median = {metric: seeds_median(collar, metric) for metric in ("failed_two_sided", "two_sided_starts")}
        lines.append(f"| {NAMES[kind]} | {spread(plain.summary('error'), two)} | {per_seed(plain)} | "
                     f"{spread(collar.summary('error'), two)} | {per_seed(collar)} | "
                     f"{share(median['failed_two_sided'])} (of all starts: {share(median['two_sided_starts'])}) |")
    return "\n".join(lines)


def seeds_median(measured, metric: str) -> float:
    """The median over the training seeds of each seed's mean `metric` of `measured`, over the
    seeds where it is defined (a share of no trials is NaN); NaN where it is nowhere."""
    values = measured.values(metric).mean(axis=1)
    return float(np.nanmedian(values)) if np.isfinite(values).any() else float("nan")


def beliefs_table(collar: dict) -> str:
    """{kind: Measured} on the collar rod for one sensor -> per model and training seed, what it
    believed at the first step (collar_row): the shares of two-sided starts with candidates on
    both sides of the goal, of the other starts with the latent within the tolerance of the true
    y, and of those further from the goal with the first move towards it."""
    lines = ["| Method | two-sided starts: candidates on both sides of the goal | other starts: latent within the "
             "tolerance of the true y | other starts: first move along the rod towards the goal |", "|---|---|---|---|"]
    for kind, measured in collar.items():
        per_seed = [" / ".join("-" if np.isnan(v) else f"{v:.0%}" for v in measured.values(metric)[:, 0])
                    for metric in ("both_sides", "knows_y", "towards")]
        lines.append(f"| {NAMES[kind]} | " + " | ".join(per_seed) + " |")
    return "\n".join(lines)


def pole_table(methods: dict) -> str:
    """{method: Measured} of the collar cartpole for one sensor -> steps survived (tables.spread),
    how the trials ended and the share of aliased poses the low level saw."""
    lines = ["| low level | steps survived | ended: slip / drop / cap (median) | aliased poses seen |", "|---|---|---|---|"]
    for method, measured in methods.items():
        lines.append(f"| {NAMES.get(method) or cartpole.REFERENCE_NAMES.get(method, method)} | "
                     f"{spread(measured.summary('steps'), '{:.1f}'.format)} | {cartpole.endings(measured)} | "
                     f"{measured.summary('aliased_seen').median:.0%} |")
    return "\n".join(lines)


def aliasing_cost_tables(results: dict) -> str:
    """`reproduce aliasing-cost`: the ideal controllers' bounds on every world, the four models
    on the plain rod and the collar rod, and Table 3 on the cartpole holding the collar."""
    tolerance, protocol = results["tolerance_mm"], results["protocol"]
    parts = ["## What aliasing costs control: ideal controllers (they know the true dynamics)",
             "Each cell: the share of trials that reached the goal · the mean final pose error. Reached: exactly on the "
             f"goal (moving block, cells), within {tolerance:g} mm (rod, mm), every step survived (cartpole; its error "
             "is the pose in hand at the end). Acting on the belief's member nearest the goal or its mean; the cartpole "
             "has no filter (the cart's pushes are unknown to any dynamics).",
             bounds_table(results["bounds"])]
    for sensor, rows in results["rod"].items():
        parts += [f"## The four models on the plain rod and the rod with a collar, {sensor} (Table 2's protocol)",
                  f"Error: median · mean [bootstrap 95% interval] over the training seeds {results['seeds']} and "
                  f"the trials; reached: each seed's share within {tolerance:g} mm ({' / '.join(map(str, results['seeds']))}). "
                  f"{ROD_TRIALS} trials a model, from the starts of the ideal controllers' rod rows above; the "
                  "decoder-only models' tracker is told where the world's box cut a move short, and searches the "
                  f"goal's latent for {ROD_TRACKER.goal_steps} steps (`TrackerConfig(walls=True, goal_steps="
                  f"{ROD_TRACKER.goal_steps})`). Two-sided starts: poses whose imprint is shared with poses on both "
                  "sides of the goal.",
                  collar_table(rows),
                  f"What each model believed at the first step on the collar rod, {sensor}, per training seed "
                  f"({' / '.join(map(str, results['seeds']))}); its candidates and latent placed at the training states "
                  "whose latents are nearest them; the other starts are those whose imprint tells the side "
                  f"(and, for the first move, further than {tolerance:g} mm from the goal along the rod):",
                  beliefs_table(rows["collar"]),
                  f"What each chart carries on the collar rod, {sensor}: {CHART_NOTE}",
                  chart_table(rows["collar"], rod.COORDINATES, rod.ACTIONS)]
    for sensor, methods in results["cartpole"].items():
        parts.append(f"## Table 3 on the cartpole holding the collar, {sensor} ({protocol['n_trials']} trials of at most "
                     f"{protocol['max_steps']} steps, {WEIGHTS_NOTE})\n" + pole_table(methods))
    return "\n\n".join(parts)


TASKS = {"aliasing-cost": Task(aliasing_cost, aliasing_cost_tables,
                               "ideal-controller bounds on every world, the rod and the cartpole with a collar",
                               recipes=tuple(f"rod_{handle}{sensor}" for handle in ("", "collar_") for sensor in SENSORS))}
