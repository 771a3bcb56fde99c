"""Can a function of the imprint place the collar rod's trajectories along y (issue 32)? The
start alignment needs each trajectory's y offset; here a small CNN g (imprint -> y, mm) is fitted
to the recipe's training data and each trajectory's offset is the mean over its entries (the bounds: those that show y) of
g(o_t) - Y_t, where Y_t is y's change since the start, summed from the actions (the regrasp moves
y by u_y exactly). It prints the R^2 of g over the entries that show y, and the R^2 of the
offsets plus Y over the trajectories that show y at some step: the chart's y that a placement of
the starts by g would give (the target is 0.9).

    python benchmarks/bench_collar_odometry.py rod_collar_bubbles

The rules. "states": g fitted to the true y of the entries that show y, on 80% of the
trajectories and measured on the rest (a bound: it uses the states). "differences": g fitted to
y's changes within each trajectory, every pair of its entries, from the actions only (a method).
"differences, shown pairs": the same on the pairs whose two entries both show y (a bound).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from torch import nn

from tvad_mini.analysis.chart import affine_r2
from tvad_mini.analysis.latents import training_states
from tvad_mini.recipes import recipe_part, training_shown

Y = 1                   # the state coordinate along the rod, the one the imprint hides
SCALE_MM = 30.0         # g's output unit
TRAJ_BATCH = 32         # trajectories per step (every pair of their entries)
HELD_OUT = 0.2          # the "states" rule's share of trajectories kept out of its fit


def regressor(obs_shape: tuple[int, ...]) -> nn.Module:
    """g: imprints (b, *obs_shape) -> (b,) y in units of SCALE_MM."""
    channels = obs_shape[0]
    net = nn.Sequential(nn.Conv2d(channels, 32, 5, padding=2), nn.ReLU(),
                        nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),
                        nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(),
                        nn.Flatten(), nn.LazyLinear(128), nn.ReLU(), nn.Linear(128, 1), nn.Flatten(0))
    net(torch.zeros(1, *obs_shape))                 # materialise the lazy layer before the optimiser
    return net


def fit(obs: torch.Tensor, loss_of, trajectories: np.ndarray, steps: int, seed: int) -> nn.Module:
    """Adam on g, each step on TRAJ_BATCH of `trajectories`: loss_of(g's outputs (b, T+1), picked (b,))."""
    torch.manual_seed(seed)
    g = regressor(tuple(obs.shape[2:]))
    opt = torch.optim.Adam(g.parameters(), lr=1e-3)
    for _ in range(steps):
        pick = torch.as_tensor(trajectories[torch.randint(0, len(trajectories), (TRAJ_BATCH,)).numpy()])
        out = g(obs[pick].flatten(0, 1)).reshape(len(pick), -1)
        loss = loss_of(out, pick)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recipe", help="a rod recipe, e.g. rod_collar_bubbles")
    parser.add_argument("--steps", type=int, default=1500, help="Adam steps per rule")
    parser.add_argument("--seed", type=int, default=0, help="g's initialisation and batches")
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps must be at least 1, got {args.steps}")
    torch.set_num_threads(1)
    data, seen = recipe_part(args.recipe, "train"), training_shown(args.recipe)[:, Y]
    n, t1 = data.n_traj, data.horizon + 1
    y = training_states(data)[:, Y].reshape(n, t1)
    change = np.concatenate([np.zeros((n, 1)), np.cumsum(np.asarray(data.actions)[:, :, Y], 1)], 1)   # Y_t, mm
    obs = torch.as_tensor(np.asarray(data.obs), dtype=torch.float32)                # (N, T+1, *obs_shape)
    shows = torch.as_tensor(seen.reshape(n, t1))
    target, delta = torch.as_tensor(y / SCALE_MM).float(), torch.as_tensor(change / SCALE_MM).float()
    a, b = np.triu_indices(t1, 1)
    held = np.random.default_rng(args.seed).random(n) < HELD_OUT

    def absolute(out, pick):
        return ((out - target[pick]) ** 2)[shows[pick]].mean()

    def differences(out, pick, shown_pairs=False):
        gap = (out[:, a] - out[:, b]) - (delta[pick][:, a] - delta[pick][:, b])
        return (gap[shows[pick][:, a] & shows[pick][:, b]] if shown_pairs else gap).pow(2).mean()

    rules = {"states": (absolute, np.flatnonzero(~held)), "differences": (differences, np.arange(n)),
             "differences, shown pairs": (lambda out, pick: differences(out, pick, True), np.arange(n))}
    for rule, (loss_of, trajectories) in rules.items():
        start = time.perf_counter()
        g = fit(obs, loss_of, trajectories, args.steps, args.seed)
        with torch.no_grad():
            out = torch.cat([g(chunk) for chunk in obs.flatten(0, 1).split(1000)]).numpy().reshape(n, t1) * SCALE_MM
        measured = held if rule == "states" else np.ones(n, bool)
        weight = seen.reshape(n, t1) if rule != "differences" else np.ones((n, t1))   # the bounds use the shown entries
        offsets = ((out - change) * weight).sum(1, keepdims=True) / np.maximum(weight.sum(1, keepdims=True), 1)
        whole = seen.reshape(n, t1).any(1) & measured
        entries = seen.reshape(n, t1) & measured[:, None]
        print(json.dumps({"recipe": args.recipe, "rule": rule, "steps": args.steps, "seed": args.seed,
                          "g on shown entries": round(affine_r2(out[entries][:, None], y[entries]), 3),
                          "placed y, trajectories that show y": round(affine_r2((offsets + change)[whole].reshape(-1, 1),
                                                                               y[whole].ravel()), 3),
                          "s": round(time.perf_counter() - start, 1)}), flush=True)


if __name__ == "__main__":
    main()
