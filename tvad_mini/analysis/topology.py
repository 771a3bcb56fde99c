"""Latent topology (paper Fig. B.4) in numbers: are latent neighbours state neighbours, and
how far does the state move when the latent takes a small step?

Neighbour scores use the latents as they are (Euclidean kNN does not change under a common
scale); latent steps are measured in units of the latents' dispersion.
"""
from __future__ import annotations

import numpy as np
import torch

from .latents import check_pairs, dispersion, distinct_states, subsample, training_latents, training_states


def neighbour_ranks(states: np.ndarray, latents: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """For each point i, its k nearest neighbours in latent space (Euclidean, self excluded,
    ties by index) and their tie-aware state-space rank r(i, j) = 1 + the number of other
    points strictly closer to i in state space: both (n, k)."""
    s, z = torch.as_tensor(states), torch.as_tensor(latents)
    n = len(s)
    eye = torch.eye(n, dtype=torch.bool)
    d_z = torch.cdist(z, z).masked_fill(eye, torch.inf)
    d_s = torch.cdist(s, s).masked_fill(eye, torch.inf)
    nearest = torch.sort(d_z, dim=1, stable=True).indices[:, :k]                     # (n, k)
    sorted_s = torch.sort(d_s, dim=1).values                                         # (n, n)
    d_near = torch.gather(d_s, 1, nearest).contiguous()
    ranks = torch.searchsorted(sorted_s.contiguous(), d_near - 1e-9, right=True) + 1  # strictly closer + 1
    return nearest.numpy(), ranks.numpy()


def neighbour_preservation(states, latents, k: int = 10, n_points: int | None = 1500, seed: int = 0,
                           distinct: bool = False) -> float:
    """Mean fraction of each point's k nearest latent neighbours that are among its k nearest
    neighbours in state space, ties included (state rank <= k). 1 = perfectly preserved,
    about k / n for a random latent.

    states (C, d_s) in cells, latents (C, n_z), both Euclidean; a seeded
    subsample of n_points entries is scored among themselves. distinct=True scores the
    distinct states with the mean latent of their entries instead (duplicates merged).
    """
    states, latents = prepare(states, latents, k, n_points, seed, distinct)
    _, ranks = neighbour_ranks(states, latents, k)
    return float((ranks <= k).mean())


def trustworthiness(states, latents, k: int = 10, n_points: int | None = 1500, seed: int = 0,
                    distinct: bool = False) -> float:
    """Trustworthiness of the latent map (Venna and Kaski 2001) in [0, 1], 1 = no latent
    neighbour is far in state space: 1 - 2 / (n k (2n - 3k - 1)) * sum_i sum_{j in latent
    kNN(i)} max(0, r(i, j) - k), with the tie-aware state rank r. Arguments as
    `neighbour_preservation`; needs k < n / 2."""
    states, latents = prepare(states, latents, k, n_points, seed, distinct)
    n = len(states)
    if 2 * n - 3 * k - 1 <= 0:
        raise ValueError(f"trustworthiness needs k < n / 2, got k = {k} for n = {n} points")
    _, ranks = neighbour_ranks(states, latents, k)
    return float(1 - 2 / (n * k * (2 * n - 3 * k - 1)) * np.maximum(ranks - k, 0).sum())


def prepare(states, latents, k: int, n_points, seed: int, distinct: bool) -> tuple[np.ndarray, np.ndarray]:
    """Checked, optionally merged by state, subsampled (states, latents)."""
    states, latents = check_pairs(states, latents)
    if distinct:
        states, latents = distinct_states(states, latents)
    index = subsample(len(states), n_points, seed)
    states, latents = states[index], latents[index]
    if not 1 <= k < len(states):
        raise ValueError(f"k must be in [1, n - 1] for n = {len(states)} points, got {k}")
    return states, latents


def latent_step_jump(states, latents, step: float = 0.1, n_points: int | None = 1500, seed: int = 0,
                     distinct: bool = False) -> dict:
    """How far the true state moves when a latent moves by a fixed step.

    Each of a seeded subsample of n_points entries is moved by `step` * `dispersion`
    (latent units) in a uniformly random direction; the entry whose latent is nearest to
    the moved point, among all C, is looked up (distinct=True: among the distinct states
    with the mean latent of their entries, and the points are those states). Returns {"jump": mean Manhattan
    distance (cells) between its state and the start entry's state, "chance": the same
    for a random entry (the no-structure level), "stay": fraction of steps whose nearest
    entry has the start state}. states (C, d_s) in cells, latents (C, n_z).
    """
    states, latents = check_pairs(states, latents)
    if step < 0:
        raise ValueError(f"step must be >= 0, got {step}")
    if distinct:
        states, latents = distinct_states(states, latents)
    z = torch.as_tensor(latents)
    index = subsample(len(z), n_points, seed)
    gen = torch.Generator().manual_seed(int(seed))
    direction = torch.randn(len(index), z.shape[1], generator=gen, dtype=torch.float64)
    moved = z[index] + step * dispersion(latents) * direction / direction.norm(dim=1, keepdim=True)
    landed = torch.cdist(moved, z).argmin(dim=1).numpy()
    jumps = np.abs(states[landed] - states[index]).sum(1)
    random = torch.randint(len(z), (len(index),), generator=gen).numpy()
    return {"jump": float(jumps.mean()), "chance": float(np.abs(states[random] - states[index]).sum(1).mean()),
            "stay": float((jumps == 0).mean())}


def duplicate_spread(states, latents) -> float:
    """How scattered the entries of one state are: the mean distance of each entry's latent
    to the mean latent of its state, over the mean distance between the mean latents of
    states one cell apart (Manhattan). 0 = duplicates coincide; > 1 = they spread over
    more than a cell's spacing. states (C, d_s) in cells, latents (C, n_z)."""
    states, latents = check_pairs(states, latents)
    unique, inverse = np.unique(states, axis=0, return_inverse=True)
    _, means = distinct_states(states, latents)
    within = np.linalg.norm(latents - means[inverse.ravel()], axis=1).mean()
    adjacent = np.abs(unique[:, None] - unique[None]).sum(-1) == 1
    if not adjacent.any():
        raise ValueError("duplicate_spread needs at least two states one cell apart")
    return float(within / np.linalg.norm(means[:, None] - means[None], axis=-1)[adjacent].mean())


def latent_topology(models: dict, train_data, k: int = 10, steps=(0.05, 0.1, 0.2), n_points: int = 1500,
                    seed: int = 0) -> dict:
    """Topology scores of each model's training latents against the true states:
    {kind: {"neighbours", "trust" (per entry), "neighbours_distinct", "trust_distinct"
    (distinct states, mean latents), "spread": duplicate_spread, "jump": {step:
    latent_step_jump per entry}, "jump_distinct": {step: the same on distinct states}}}."""
    states = training_states(train_data)
    result = {}
    for kind, model in models.items():
        latents = training_latents(model, train_data)
        scores = {}
        for suffix, distinct in (("", False), ("_distinct", True)):
            scores["neighbours" + suffix] = neighbour_preservation(states, latents, k, n_points, seed, distinct)
            scores["trust" + suffix] = trustworthiness(states, latents, k, n_points, seed, distinct)
        scores["spread"] = duplicate_spread(states, latents)
        scores["jump"] = {s: latent_step_jump(states, latents, s, n_points, seed) for s in steps}
        scores["jump_distinct"] = {s: latent_step_jump(states, latents, s, n_points, seed, True) for s in steps}
        result[kind] = scores
    return result
