"""Where a rod model puts the goal (issue 32): a chart that holds the goal's region in several
copies along the rod sends the controller to whichever copy the goal's search finds. For a
decoder-only model of a rod recipe, prints the spread along each action dimension (the standard
deviation of B^+ z: mm, mm, rad) of the K training entries nearest the goal pose, beside that of
their true poses, and, for each search seed, how far the goal's latent (inferred as
LatentController infers it, with the library's tracker and with the aliasing-cost protocol's,
whose goal search runs goal_steps steps without an early stop) lies from their mean, in the same
units, with its BCE against the goal's imprint.

    python benchmarks/bench_goal.py rod_collar_bubbles --seed 1
    python benchmarks/bench_goal.py rod_collar_bubbles --load model.pt --search-seeds 7 11
"""
from __future__ import annotations

import json

import numpy as np
import torch

from tvad_mini.analysis.latents import training_latents, training_states
from tvad_mini.recipes import recipe_env, recipe_part
from tvad_mini.protocols.aliasing_cost import ROD_TRACKER
from tvad_mini.tracking import TRACKER, LatentTracker

from bench_walls import chosen_model, model_arguments

K = 20


def main() -> None:
    parser = model_arguments(__doc__.split("\n\n")[0])
    parser.add_argument("--search-seeds", type=int, nargs="+", default=[7, 11, 2, 3, 5, 8],
                        help="the goal search's seeds (bench_chart's 50 starts use 7, its --bounds 11)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env, data = recipe_env(args.recipe), recipe_part(args.recipe, "train")
    model, evaluated = chosen_model(args)
    goal = env.goal_states(1, np.random.default_rng(0))
    states = training_states(data)
    nearest = np.argsort(np.linalg.norm((states - goal) / (env.state_high - env.state_low), axis=1))[:K]
    to_action = np.linalg.pinv(model.B.detach().numpy()).T                     # (n_z, n_u)
    near = training_latents(model, data)[nearest] @ to_action                  # (K, n_u)
    rounded = lambda values: [round(float(v), 2) for v in values]
    offsets = {}
    for name, tracker in (("library's tracker", TRACKER), ("goal_steps", ROD_TRACKER.for_goal())):
        for seed in args.search_seeds:
            search = LatentTracker(model, tracker.replace(seed=seed))
            with torch.no_grad():
                z_goal = search.reset(env.observe(goal)).numpy()[0]
            offsets[f"{name}, seed {seed}"] = {"offset": rounded(z_goal @ to_action - near.mean(0)),
                                               "bce": round(float(search.losses.min()), 1)}
    print(json.dumps({"recipe": args.recipe, "evaluated": evaluated,
                      "goal": goal[0].tolist(), f"spread of the {K} entries nearest the goal": rounded(near.std(0)),
                      "their true spread": rounded(states[nearest].std(0)),
                      "goal latent from their mean, by search": offsets}), flush=True)


if __name__ == "__main__":
    main()
