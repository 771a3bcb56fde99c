"""Blind starts on the rod: does a tracker that knows where the world stopped a move
(TrackerConfig.walls) find the side of the collar that the imprint hides? For one model of a rod
recipe, N fresh starts (not the protocol's), latent LQR (R = 0.1 I) for the protocol's 20 steps:
the share within 5 mm with the library's tracker, with `walls`, with the aliasing-cost
protocol's tracker (`walls` and the goal searched for `goal_steps`), and for the ideal controllers
that know the observation (the perfect encoder) and the history (the perfect filter), in all
and by the start's |y|. One JSON line.

    python benchmarks/bench_walls.py rod_collar_bubbles                 # the shipped seed-0 VAD
    python benchmarks/bench_walls.py rod_collar_gelslim --seed 1        # the cached seed-1 VAD
    python benchmarks/bench_walls.py rod_collar_bubbles --load fp.pt --starts-seed 23

`--load` evaluates a saved model instead, e.g. one that bench_chart.py --from-pose --save wrote.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from tvad_mini.control import LQR
from tvad_mini.models.latent_models import load_model
from tvad_mini.protocols import rod
from tvad_mini.protocols.aliasing_cost import ROD_TRACKER
from tvad_mini.recipes import pretrained, recipe_env
from tvad_mini.tracking import TRACKER
from tvad_mini.trials import closed_loop, starts_and_goals

STARTS_SEED = 11
Y_BANDS_MM = (0, 20, 40, 61)        # bands of the start's |y|; on the collar rod no training imprint shows it beyond 45 mm


def bounds(env, model, n_trials: int, seed: int = STARTS_SEED) -> dict:
    """Shares within 5 mm of n_trials starts (seed `seed`) for the model with the library's
    tracker, with `walls` and with aliasing_cost.ROD_TRACKER, and for the perfect encoder and
    filter: in all, and per band of the start's |y| (Y_BANDS_MM)."""
    starts, goals = starts_and_goals(env, n_trials, seed)
    errors = {}
    for name, tracker in (("model", TRACKER), ("model, walls", TRACKER.replace(walls=True)),
                          ("model, walls, goal search", ROD_TRACKER)):
        trials = closed_loop(env, model, LQR(model, r=0.1), starts, goals, rod.TABLE2["steps"], seed, tracker)
        errors[name] = trials.errors
    for knows, name in (("observation", "perfect encoder"), ("history", "perfect filter")):
        errors[name] = rod.ideal_trials(env, knows, n_trials=n_trials, seed=seed).errors
    within = {name: error <= rod.TOLERANCE_MM for name, error in errors.items()}
    out = {name: round(float(np.mean(hits)), 2) for name, hits in within.items()}
    start_y = np.abs(starts[:, 1])
    for low, high in zip(Y_BANDS_MM[:-1], Y_BANDS_MM[1:]):
        band = (start_y >= low) & (start_y < high)
        out[f"|y| {low}-{high} mm"] = {"starts": int(band.sum()),
                                        **{name: round(float(np.mean(hits[band])), 2) for name, hits in within.items()}}
    return out


def model_arguments(description: str) -> argparse.ArgumentParser:
    """A parser with the arguments that choose a decoder-only rod model: recipe, --kind, --seed
    and --load (chosen_model)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("recipe", help="a rod recipe, e.g. rod_collar_bubbles")
    parser.add_argument("--kind", default="vad", choices=("ad", "vad"))
    parser.add_argument("--seed", type=int, default=0, help="training seed of the recipe's model")
    parser.add_argument("--load", metavar="PATH", help="a saved model to evaluate instead")
    return parser


def chosen_model(args):
    """The model that model_arguments' parsed `args` name, and its name in the printed rows."""
    if args.load:
        return load_model(args.load), args.load
    return pretrained(args.recipe, args.kind, args.seed), f"{args.kind}, seed {args.seed}"


def main() -> None:
    parser = model_arguments(__doc__.split("\n\n")[0])
    parser.add_argument("--starts", type=int, default=100, metavar="N")
    parser.add_argument("--starts-seed", type=int, default=STARTS_SEED, help="Table 2's starts are seed 2")
    args = parser.parse_args()
    if args.starts < 1:
        parser.error(f"--starts must be a number of trials (1 or more), got {args.starts}")
    torch.set_num_threads(1)
    env = recipe_env(args.recipe)
    rod.check_world(env, "recipe's world")
    model, evaluated = chosen_model(args)
    start = time.perf_counter()
    row = {"recipe": args.recipe, "evaluated": evaluated, "starts_seed": args.starts_seed,
           **bounds(env, model, args.starts, args.starts_seed)}
    row["seconds"] = round(time.perf_counter() - start)
    print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
