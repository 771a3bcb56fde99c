"""Problem set 03, inference by search: candidate losses, the batched search, the nearest codebook entries.

Each check compares a student's function with the library's reference and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np
import torch

from ..data import collect
from ..envs import make_env
from ..models import make_model
from ..models.search import candidate_losses as reference_candidate_losses
from ..models.search import refine
from .grading import CheckFailed, check_against_reference, describe_difference


def _search_cases(seed: int, n: int = 3):
    """(model, z (B, K, 2) float32, obs (B, 8, 12)) triples with a small untrained decoder."""
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    model = make_model("ad", env, hidden=32, init_seed=seed)
    return [(model, torch.as_tensor(rng.standard_normal((b, k, 2)), dtype=torch.float32),
             torch.as_tensor(env.observe(env.sample_states(b, rng)))) for b, k in [(1, 5), (4, 8), (3, 1)][:n]]


def check_candidate_losses(candidate_losses, seed: int = 0) -> None:
    """candidate_losses(decoder, z, obs) -> the BCE (B, K) of every candidate's decoded logits."""
    triples = _search_cases(seed)
    cases = [(m.decoder, z, obs) for m, z, obs in triples]
    check_against_reference(
        candidate_losses, reference_candidate_losses, cases, "candidate_losses",
        hint="decoder(z) has shape (B, K, 8, 12); compare it with obs[:, None] (one observation per row, shared by "
             "its K candidates) and sum the BCE over the 8 x 12 pixels.",
        difference=lambda got, want: describe_difference(got, want, atol=1e-4, rtol=1e-5))


def check_search(search, seed: int = 0) -> None:
    """search(decoder, z0, obs, steps, lr) -> the candidates after `steps` Adam steps, (B, K, n_z)."""
    cases = [(m.decoder, z, obs, steps, lr) for (m, z, obs), (steps, lr) in zip(_search_cases(seed), [(5, 0.1), (20, 0.05), (1, 0.3)])]
    check_against_reference(
        search, refine, cases, "search",
        hint="one torch.optim.Adam over the whole (B, K, n_z) tensor; minimise the SUM of all candidate losses "
             "(each candidate's gradient then depends on it alone); decoder weights stay fixed.",
        difference=lambda got, want: describe_difference(got, want, atol=1e-4, rtol=1e-4))


def reference_nearest_entries(train_obs, obs, n: int) -> torch.Tensor:
    """Indices (B, n) of the n training observations closest (Euclidean) to each observation."""
    return torch.cdist(obs.flatten(1), train_obs.flatten(1)).topk(n, dim=1, largest=False).indices


def check_nearest_entries(nearest_entries, seed: int = 0) -> None:
    """nearest_entries(train_obs, obs, n) -> (B, n) entries at the n smallest distances (ties: any)."""
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    train_obs = torch.as_tensor(collect(env, 30, 10, seed).obs.reshape(-1, 8, 12))
    cases = [(train_obs, torch.as_tensor(env.observe(env.sample_states(b, rng))), n) for b, n in [(1, 5), (6, 16), (3, 1)]]

    def sorted_distances(find):
        """Compare the distances of the chosen entries, so any choice among equally near ones is right."""
        def distances(train_obs, obs, n):
            index = torch.as_tensor(np.asarray(find(train_obs, obs, n))).long()
            if index.shape != (len(obs), n):
                raise CheckFailed(f"nearest_entries(..., n={n}) has shape {tuple(index.shape)}, expected {(len(obs), n)}")
            if any(len(set(row.tolist())) < n for row in index):
                raise CheckFailed("nearest_entries names the same entry twice in a row: pick n different entries")
            return torch.linalg.norm((train_obs[index] - obs[:, None]).flatten(2), dim=2).sort(dim=1).values
        return distances

    check_against_reference(sorted_distances(nearest_entries), sorted_distances(reference_nearest_entries), cases,
                            "nearest_entries (compared by the distances of the entries it picks)", hint="flatten the observations to rows and use "
                            "torch.cdist, then the n smallest per row (torch.topk with largest=False).")
