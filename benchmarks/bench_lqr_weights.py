"""Which LQR weights (issue 32, part 3): each world's protocol run by its cached models under
several weight rules, the same rules for every model and world. One JSON line per model and rule.

    python benchmarks/bench_lqr_weights.py cartpole --sensor bubbles --kinds vad --seeds 0 1 2 3 4
    python benchmarks/bench_lqr_weights.py rod moving_block collar --seeds 0

The rules: the lessons' Q = I, R = r I ("identity") and the scale-free control.spread_weights
(Q from the training latents' covariance, R from the action box; "spread"), each for some r.
The figure per world is its protocol's: moving block (Table 1, LQR, 100 trials, 10 steps): the
share ending on the goal and the mean error in cells; plain rod and collar rod (Table 2's 20
steps; 50 and 100 starts; the collar tracked as the aliasing-cost protocol tracks it, with
ROD_TRACKER): the share ending within 5 mm and the mean error in mm; cartpole
(Table 3, 20 trials, at most 200 steps): the mean steps survived and the rod angle error.

The protocols build their controller as LQR(model, Q=..., R=...) with the model's recipe_weights
(spread:0.01, the rule this sweep chose); this benchmark replaces that name in the protocol modules
for the length of one run, so each runs exactly its own trials under each rule.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import time

import numpy as np
import torch

from tvad_mini import control
from tvad_mini.envs import make_env
from tvad_mini.protocols import cartpole, moving_block, rod
from tvad_mini.protocols.aliasing_cost import ROD_TRACKER
from tvad_mini.recipes import pretrained, recipe_env, recipe_weights

RULES = ("identity:0.1", "identity:0.01", "spread:0.1", "spread:0.01", "spread:0.001")
WORLDS = ("moving_block", "rod", "collar", "cartpole")


def weights(rule: str, model, recipe: str) -> tuple[np.ndarray, np.ndarray]:
    """Q, R of `rule` ("identity:r" or "spread:r") for `model` of `recipe`."""
    name, r = rule.split(":")
    n_z, n_u = model.B.shape
    if name == "identity":
        return np.eye(n_z), float(r) * np.eye(n_u)
    if name == "spread":
        return recipe_weights(recipe, model, float(r))
    raise ValueError(f"rule must be identity:r or spread:r, got {rule!r}")


@contextlib.contextmanager
def lqr_weights(Q: np.ndarray, R: np.ndarray):
    """Within the block, every protocol's LQR(model, ...) uses these Q and R."""
    modules = (cartpole, moving_block, rod)
    saved = [module.LQR for module in modules]
    for module in modules:
        module.LQR = lambda model, *args, **kwargs: control.LQR(model, Q=Q, R=R)
    try:
        yield
    finally:
        for module, original in zip(modules, saved):
            module.LQR = original


def measure(world: str, sensor: str, model, trial_seed: int | None = None) -> dict:
    """The protocol's figures of `model` on `world`, on its own trials or on those of `trial_seed`."""
    seed = {} if trial_seed is None else {"seed": trial_seed}
    if world == "moving_block":
        trials = moving_block.lqr_trials(recipe_env("moving_block"), model, **seed)
        return {"on_goal": moving_block.on_goal(trials.errors), "mean_error": float(trials.errors.mean())}
    if world in ("rod", "collar"):
        env = make_env("rod", sensor=sensor, handle="plain" if world == "rod" else "collar")
        options = {"n_trials": 50} if world == "rod" else {"n_trials": 100, "tracker": ROD_TRACKER}
        trials = rod.lqr_trials(env, model, **options, **seed)
        return {"within_5mm": rod.reached(trials), "mean_error_mm": float(trials.errors.mean())}
    trials = cartpole.cartpole_trials(make_env("cartpole", sensor=sensor), model, **{**cartpole.TABLE3, **seed})
    return {"steps": float(trials.steps.mean()), "angle": cartpole.angle_error(trials)}


def recipe_of(world: str, sensor: str) -> str:
    return {"moving_block": "moving_block", "rod": f"rod_{sensor}", "collar": f"rod_collar_{sensor}",
            "cartpole": f"rod_{sensor}"}[world]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("worlds", nargs="+", choices=WORLDS)
    parser.add_argument("--sensor", choices=rod.SENSORS, default="bubbles", help="the rod worlds' sensor")
    parser.add_argument("--kinds", nargs="+", default=["ae", "e2c", "ad", "vad"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--rules", nargs="+", default=list(RULES))
    parser.add_argument("--trial-seed", type=int, help="the trials' seed (default: each protocol's own; "
                        "another one gives starts the weights were not chosen on)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for world in args.worlds:
        name = recipe_of(world, args.sensor)
        for seed in args.seeds:
            for kind in args.kinds:
                model = pretrained(name, kind, seed=seed)
                for rule in args.rules:
                    start = time.perf_counter()
                    with lqr_weights(*weights(rule, model, name)):
                        figures = measure(world, args.sensor, model, args.trial_seed)
                    print(json.dumps({"world": world, "sensor": None if world == "moving_block" else args.sensor,
                                      "kind": kind, "seed": seed, "trial_seed": args.trial_seed, "rule": rule,
                                      **{key: round(value, 4) for key, value in figures.items()},
                                      "s": round(time.perf_counter() - start, 1)}), flush=True)


if __name__ == "__main__":
    main()
