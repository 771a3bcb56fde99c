"""What limits the collar rod's chart (issue 32): the start alignment places every trajectory's
start by least squares over matches between entries of different trajectories, so it is only as
good as its matches. For a decoder-only model of a rod recipe, this places its codebook's starts
once per match rule (models.start_search.place_starts; decoder and dynamics as trained, nothing
retrained). Then it prints the chart's R^2 of each pose coordinate over the training trajectories
that show it (analysis.chart), the shares of the rule's matches that are right (y within RIGHT_MM,
by the training states) and gross (y apart by more than GROSS_MM), their median gap in y, and
the share of the trajectories that show y which the matches link. First it prints how well each
data-only score below tells the entries that show y (ROC AUC), and, by |y|, how often an entry
that shows y has its imprint-nearest such entry of another trajectory on the collar's other side
(gross).

    python benchmarks/bench_collar_matches.py rod_collar_bubbles vad --seed 0

The rules. "as trained": no placement. "library": distinctive_matches, align_starts' own rule,
from the imprints only. The others use the states, so they are bounds, not methods. "oracle":
each entry that shows y matched to the K_MATCH entries of other trajectories that show y and
lie nearest in the pose (each coordinate in units of the state box). "library, gross removed":
the library's matches less those whose y differ by more than GROSS_MM. "library, both show y" /
"library, not both blind": those whose two entries both show y / not both hide it. "library,
both above the median dimension" is from the imprints only: those whose two entries' local
dimension (Levina-Bickel over the K_LID nearest imprints of other trajectories) lies above its
median, since a blind entry's imprints vary with x and theta only. "library, both sensitive
to u_y" is from the model and the imprints only: those whose two entries' decoded imprint moves
more than its median under a move of the latent along B's u_y column (the decoder's tangent
along the rod, from the latent the model gave the entry); "..., tangents agree" keeps of those
the ones whose two tangents point alike (cosine above TANGENT_COS): where the collar's imprint
does not tell its side, a move along the rod brings the collar into view on one side and takes
it out on the other. "oracle, f kept": a
random fraction f of those matches. "oracle, p random" / "oracle, p imprint": a fraction p of
them replaced by a wrong entry that shows y, at random or the imprint-nearest one.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.stats
import torch

from tvad_mini.analysis.chart import affine_r2
from tvad_mini.analysis.latents import training_states
from tvad_mini.models.codebook import RolloutCodebook
from tvad_mini.models.start_search import K_MATCH, distinctive_matches, place_starts
from tvad_mini.recipes import pretrained, recipe_env, recipe_part, training_shown

Y = 1                   # the state coordinate along the rod, the one the imprint hides
RIGHT_MM = 3.0
GROSS_MM = 20.0         # a match this far off in y is gross
KEPT = (0.5, 0.25)
WRONG = (0.1, 0.3)
K_LID = 20              # neighbours of the local-dimension estimate
TANGENT_STEP = 2.0      # the tangent's finite difference: u_y = +-TANGENT_STEP (mm)
TANGENT_COS = 0.5
BANDS_MM = (0, 10, 20, 25, 30, 35, 60)   # |y| bands of the other-side share


def oracle_matches(states: np.ndarray, seen: np.ndarray, traj: np.ndarray, scale: np.ndarray):
    """Each entry that shows y (seen (C,)) with its K_MATCH pose-nearest such entries of
    other trajectories: index arrays i, j (M,)."""
    idx = np.flatnonzero(seen)
    pose = states[idx] / scale
    gaps = np.linalg.norm(pose[:, None] - pose[None], axis=-1)
    gaps[traj[idx][:, None] == traj[idx][None]] = np.inf
    near = np.argsort(gaps, axis=1)[:, :K_MATCH]
    return np.repeat(idx, K_MATCH), idx[near.ravel()]


def local_dimension(obs: torch.Tensor, traj: np.ndarray) -> np.ndarray:
    """Levina-Bickel estimate of each entry's local dimension among the imprints (C, D) of other
    trajectories (traj (C,) each entry's trajectory): (C,)."""
    gaps = torch.cdist(obs, obs)
    gaps[torch.as_tensor(traj[:, None] == traj[None])] = float("inf")
    near = gaps.topk(K_LID, largest=False).values.numpy()
    return 1.0 / np.log(near[:, -1:] / near[:, :-1]).mean(1)


@torch.no_grad()
def y_tangents(model) -> np.ndarray:
    """The decoder's tangent along the rod at each codebook latent: the change of the decoded
    imprint per mm of u_y (central difference along B's u_y column), (C, D)."""
    latents, step = model.codebook.mean, TANGENT_STEP * model.B[:, Y]
    change = model.decode(latents + step) - model.decode(latents - step)
    return (change.flatten(1) / (2 * TANGENT_STEP)).numpy()


def other_side_by_band(states: np.ndarray, obs: torch.Tensor, seen: np.ndarray, traj: np.ndarray) -> dict:
    """Per |y| band of BANDS_MM: the share of the entries that show y (seen (C,)) whose
    imprint-nearest such entry of another trajectory is more than GROSS_MM away in y."""
    idx = np.flatnonzero(seen)
    gaps = torch.cdist(obs[idx], obs[idx])
    gaps[torch.as_tensor(traj[idx][:, None] == traj[idx][None])] = float("inf")
    partner = idx[gaps.argmin(1).numpy()]
    gross, size = np.abs(states[idx, Y] - states[partner, Y]) > GROSS_MM, np.abs(states[idx, Y])
    return {f"{low}-{high} mm": round(float(gross[(size >= low) & (size < high)].mean()), 3)
            for low, high in zip(BANDS_MM[:-1], BANDS_MM[1:]) if ((size >= low) & (size < high)).any()}


def auc(score: np.ndarray, positive: np.ndarray) -> float:
    """ROC AUC of `score` (C,) for the bool labels `positive` (C,): the chance that a positive
    entry scores above a negative one (ties count half)."""
    ranks = scipy.stats.rankdata(score)
    p = int(positive.sum())
    return float((ranks[positive].sum() - p * (p + 1) / 2) / (p * (len(score) - p)))


def wrong_substitutes(i, states, obs, seen, traj, how: str, rng):
    """For each entry i, a wrong partner that shows y: a random one, or the nearest in the
    imprint among those more than RIGHT_MM away in y."""
    idx = np.flatnonzero(seen)
    if how == "random":
        j = rng.choice(idx, size=len(i))
        bad = (np.abs(states[j, Y] - states[i, Y]) < RIGHT_MM) | (traj[j] == traj[i])
        while bad.any():
            j[bad] = rng.choice(idx, size=int(bad.sum()))
            bad = (np.abs(states[j, Y] - states[i, Y]) < RIGHT_MM) | (traj[j] == traj[i])
        return j
    gaps = torch.cdist(obs[i], obs[idx]).numpy()
    gaps[(np.abs(states[idx][None, :, Y] - states[i][:, None, Y]) < RIGHT_MM) | (traj[idx][None] == traj[i][:, None])] = np.inf
    return idx[gaps.argmin(1)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recipe", help="a rod recipe, e.g. rod_collar_bubbles")
    parser.add_argument("kind", choices=["ad", "vad"])
    parser.add_argument("--seed", type=int, default=0, help="the model's training seed")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model, data = pretrained(args.recipe, args.kind, seed=args.seed), recipe_part(args.recipe, "train")
    env, seen = recipe_env(args.recipe), training_shown(args.recipe)
    states, actions = training_states(data), torch.as_tensor(data.actions, dtype=torch.float32)
    n, t1 = data.n_traj, data.horizon + 1
    traj = np.repeat(np.arange(n), t1)
    obs = model.codebook.obs.reshape(n * t1, -1)
    trajectory_shows = seen.reshape(n, t1, -1).any(axis=1)                              # (N, d_s)
    shows_by_trajectory = np.repeat(trajectory_shows, t1, axis=0)                        # (C, d_s)
    rng = np.random.default_rng(0)

    oracle = oracle_matches(states, seen[:, Y], traj, env.state_high - env.state_low)
    library = tuple(t.numpy() for t in distinctive_matches(model.codebook.obs, n))
    fine = np.abs(states[library[0], Y] - states[library[1], Y]) <= GROSS_MM
    rules = {"as trained": None, "library": library, "library, gross removed": (library[0][fine], library[1][fine]),
             "oracle": oracle}
    both, either = seen[library[0], Y] & seen[library[1], Y], seen[library[0], Y] | seen[library[1], Y]
    dimension = local_dimension(obs, traj)
    above = dimension > np.median(dimension)
    high = above[library[0]] & above[library[1]]
    tangents = y_tangents(model)
    sensitivity = np.linalg.norm(tangents, axis=1)
    sensitive = sensitivity > np.median(sensitivity)
    moved = sensitive[library[0]] & sensitive[library[1]]
    unit = tangents / np.maximum(sensitivity[:, None], 1e-12)
    alike = (unit[library[0]] * unit[library[1]]).sum(1) > TANGENT_COS
    print(json.dumps({"recipe": args.recipe, "kind": args.kind, "seed": args.seed,
                      "AUC for showing y": {"local dimension": round(auc(dimension, seen[:, Y]), 3),
                                            "sensitivity to u_y": round(auc(sensitivity, seen[:, Y]), 3)},
                      "other side, by |y|": other_side_by_band(states, obs, seen[:, Y], traj)}), flush=True)
    for rule, keep in (("library, both show y", both), ("library, not both blind", either),
                       ("library, both above the median dimension", high), ("library, both sensitive to u_y", moved),
                       ("library, both sensitive to u_y, tangents agree", moved & alike)):
        rules[rule] = (library[0][keep], library[1][keep])
    for kept in KEPT:
        pick = rng.random(len(oracle[0])) < kept
        rules[f"oracle, {kept:g} kept"] = (oracle[0][pick], oracle[1][pick])
    for how in ("random", "imprint"):
        for wrong in WRONG:
            i, j = oracle[0], oracle[1].copy()
            swap = rng.random(len(i)) < wrong
            j[swap] = wrong_substitutes(i[swap], states, obs, seen[:, Y], traj, how, rng)
            rules[f"oracle, {wrong:g} {how}"] = (i, j)

    for rule, matches in rules.items():
        start = time.perf_counter()
        codebook = RolloutCodebook(model.codebook, actions, model.dynamics)
        row = {"recipe": args.recipe, "kind": args.kind, "seed": args.seed, "rule": rule}
        if matches is not None:
            i, j = matches
            gap = np.abs(states[i, Y] - states[j, Y])
            row.update(matches=len(i), right=round(float((gap < RIGHT_MM).mean()), 3),
                       gross=round(float((gap > GROSS_MM).mean()), 3), median_dy_mm=round(float(np.median(gap)), 2),
                       linked=round(float(np.isin(np.flatnonzero(trajectory_shows[:, Y]), np.concatenate([traj[i], traj[j]])).mean()), 3))
            place_starts(model, codebook, torch.as_tensor(i), torch.as_tensor(j))
        with torch.no_grad():
            latents = codebook.mean.numpy()
        row["chart"] = [round(affine_r2(latents[shows_by_trajectory[:, k]], states[shows_by_trajectory[:, k], k]), 3)
                        for k in range(states.shape[1])]
        row["s"] = round(time.perf_counter() - start, 1)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
