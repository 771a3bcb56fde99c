"""Experiment: would restarts chosen on held-out data rescue a training seed that failed?

Run `python benchmarks/bench_restarts.py [RECIPE KIND SEED]` (default: moving_block vad 4, the
seed whose VAD ends LQR 1.11 cells from its goals in Table 1). Trains restarts 1 and 2 of the
recipe model with training seeds SEED + 1000 and SEED + 2000 beside the cached restart 0, and
prints for each its held-out prediction errors on 100 validation trajectories of the training
distribution (seed 2: neither the training nor the test trajectories) and, for information only,
its control result (the moving block's Table 1 protocol, or the rod's Table 2 protocol). The
restart to keep is the one of lowest held-out 1-step error with history; the control result
never chooses.
"""
import sys
import time

import tvad_mini as tv
from tvad_mini.evaluate import history_errors, prediction_errors
from tvad_mini.protocols import moving_block, rod
from tvad_mini.recipes import RECIPES, pretrained, recipe, recipe_env, train_recipe


def control(env, model) -> float:
    """The world's protocol's mean final pose error (cells or mm)."""
    return (moving_block.lqr_trials(env, model) if env.name == "moving_block" else rod.lqr_trials(env, model)).errors.mean()


def main(name: str = "moving_block", kind: str = "vad", seed: int = 4) -> None:
    env, data = recipe_env(name), RECIPES[name]["data"]
    valid = tv.collect(env, 100, data["train"]["horizon"], seed=2, policy=data["policy"])
    horizon = min(10, data["train"]["horizon"])
    chosen = {}
    for k in range(3):
        start = time.perf_counter()
        model = pretrained(name, kind, seed) if k == 0 else train_recipe(name, kind, seed + 1000 * k)
        took = time.perf_counter() - start
        history = history_errors(model, valid, horizons=(1, horizon))
        chosen[k] = history[1]
        print(f"{name} {kind} training seed {recipe(name, kind, seed + 1000 * k)['seed']}: held-out 1 / {horizon}-step "
              f"error with history {history[1] * 1e3:.2f}e-3 / {history[horizon] * 1e3:.2f}e-3, reconstruction "
              f"{prediction_errors(model, valid, horizons=(1,))['reconstruction'] * 1e3:.3f}e-3; control "
              f"{control(env, model):.2f} ({took:.0f} s to load or train)", flush=True)
    print(f"kept: restart {min(chosen, key=chosen.get)} (lowest held-out 1-step error with history)")


if __name__ == "__main__":
    main(*sys.argv[1:3], *[int(a) for a in sys.argv[3:4]])
