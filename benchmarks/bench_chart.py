"""What a training change puts into a rod model's chart: train one model of a recipe with some
training options replaced, then print the chart measure (analysis.chart_measure: R^2 of x, y and
theta from the latent over the trajectories that show each, the R^2 of y's change where none does,
B's column norms) and latent LQR on fresh starts (not the protocol's), within 5 mm: with the
protocol's weights Q = I and R = r I for r = 0.1 and 0.01, and with the scale-free weights of
control.spread_weights for r = 0.01, 0.1 and 1. One JSON line per run; each try in issue 32's notes
is one of these commands.

    python benchmarks/bench_chart.py rod_collar_bubbles vad '{"w_inv": 10.0}'
    python benchmarks/bench_chart.py rod_collar_bubbles vad '{}' '{"latent_dim": 6}'
    python benchmarks/bench_chart.py rod_collar_bubbles vad '{}' '{}' --from-pose
    python benchmarks/bench_chart.py rod_collar_bubbles ad '{"rollout_codebook": true}' --seed 1
    python benchmarks/bench_chart.py rod_collar_bubbles vad '{"rollout_codebook": true, "start_search_rounds": 4}' '{"action_step": 1.0}'
    python benchmarks/bench_chart.py rod_collar_gelslim vad '{"start_search_rounds": 0}' --from-pose --bounds 100
    python benchmarks/bench_chart.py rod_collar_bubbles vad '{"tangent_rounds": 1}' --seed 1 --bounds 100

`--from-pose` starts the codebook at the true pose s, centred, as the latent B s: the chart in
which a regrasp u (the pose's change) moves the latent by B u, as the rollouts move it. A
diagnostic (does training keep a chart that carries y?), not a method, since it uses the states.
`--bounds N` also runs N other fresh starts with the model (R = 0.1 I), with and without the
tracker's `walls`, and with the perfect encoder and filter, and prints each one's share within
5 mm, in all and by the start's |y| (bench_walls.bounds).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from tvad_mini.analysis.latents import training_latents, training_states
from tvad_mini.control import LQR, spread_weights
from tvad_mini.models.latent_models import make_model
from tvad_mini.protocols import rod
from tvad_mini.recipes import recipe, recipe_chart_measure, recipe_env, recipe_part
from tvad_mini.training import TrainConfig, train
from tvad_mini.trials import control_trials

from bench_walls import bounds

STARTS = {"n_trials": 50, "seed": 7}      # fresh starts: the protocol's are seed 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recipe")
    parser.add_argument("kind")
    parser.add_argument("train", nargs="?", default="{}", help="training options that replace the recipe's (JSON)")
    parser.add_argument("config", nargs="?", default="{}", help="model settings that replace the recipe's (JSON)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--from-pose", action="store_true", help="start the codebook at the true pose, as B s")
    parser.add_argument("--save", metavar="PATH", help="also save the trained model there (to look at its chart)")
    parser.add_argument("--bounds", type=int, default=0, metavar="N",
                        help="also N starts with the model (with and without walls) and the perfect encoder and filter, by |y|")
    args = parser.parse_args()
    if args.bounds < 0:
        parser.error(f"--bounds must be a number of starts (0 or more), got {args.bounds}")
    torch.set_num_threads(1)
    train_options, config = json.loads(args.train), json.loads(args.config)
    spec, env, data = recipe(args.recipe, args.kind, args.seed), recipe_env(args.recipe), recipe_part(args.recipe, "train")
    model = make_model(args.kind, env, **{"init_seed": args.seed, **spec["config"], **config})
    if args.from_pose:
        if not model.decoder_only:
            parser.error("--from-pose needs a decoder-only kind (ad or vad)")
        if env.state_dim != env.action_dim:
            parser.error("--from-pose needs a world whose action is the pose's change (the rod's regrasp)")
        model.attach_training_data(torch.as_tensor(data.obs, dtype=torch.float32),
                                   torch.as_tensor(data.actions, dtype=torch.float32))
        states = torch.as_tensor(training_states(data), dtype=torch.float32)
        with torch.no_grad():      # in B's units, so that the rollouts z + B u keep the chart the starts begin in
            model.codebook.mean.copy_((states - states.mean(0)) @ model.B.T)
    start = time.perf_counter()
    train(model, data, seed=args.seed, progress=False, config=TrainConfig.make(**{**spec["train"], **train_options}))
    seconds = time.perf_counter() - start
    if args.save:
        model.save(args.save)
    measure = recipe_chart_measure(model, args.recipe)
    row = {"recipe": args.recipe, "kind": args.kind, "seed": args.seed, "train": train_options, "config": config,
           "from_pose": args.from_pose, "train_s": round(seconds),
           "r2_trajectories": [round(measure[j]["trajectories"], 3) for j in range(3)],
           "r2_change_y": round(measure[1]["change"], 3), "B_columns": [round(b, 3) for b in measure["B_columns"]]}
    for r in (0.1, 0.01):
        trials = rod.lqr_trials(env, model, r=r, **STARTS)
        row[f"within_5mm_r{r:g}"] = round(float(np.mean(trials.errors <= rod.TOLERANCE_MM)), 2)
        row[f"mean_error_mm_r{r:g}"] = round(float(np.mean(trials.errors)), 2)
    latents = training_latents(model, data)
    for r in (0.01, 0.1, 1.0):
        controller = LQR(model, *spread_weights(latents, env.action_low, env.action_high, r))
        trials = control_trials(env, model, controller, STARTS["n_trials"], rod.TABLE2["steps"], STARTS["seed"])
        row[f"within_5mm_spread_r{r:g}"] = round(float(np.mean(trials.errors <= rod.TOLERANCE_MM)), 2)
    if args.bounds:
        row["bounds"] = bounds(env, model, args.bounds)
    print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
