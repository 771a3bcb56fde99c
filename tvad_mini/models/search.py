"""Embedding by inference search (paper section 4.3): the latent of an observation x for a
model that has only a decoder.

Gradient descent on L_state(psi(z), x) (BCE, decoder frozen) from K candidates per
observation at once, a (B, K, n_z) tensor, started from n_top codebook entries spread over
all training states whose observation matches x (plus Gaussian noise) and from uniform
samples over the codebook's range. Functions take the decoder and codebook they need.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from ..settings import Settings, count, positive, real
from .codebook import Codebook
from .decoder import Decoder
from .loss import bce


@dataclass(frozen=True)
class SearchConfig(Settings):
    """One inference search. The defaults are the full search (the tracker's start, Table 4)."""

    n_candidates: int = count(64)             # K candidates per observation
    n_top: int = count(16, minimum=0)         # of which start at matching codebook entries
    steps: int = count(40, minimum=0)         # Adam steps at most
    lr: float = positive(0.1)                 # Adam's learning rate
    noise: float = real(0.05, minimum=0.0)    # start noise around entries, x the codebook's std
    seed: int = count(0, minimum=0)
    tol: float = real(0.0, minimum=0.0)       # > 0: stop once the best loss has converged (BCE)
    patience: int = count(3)                  # ... for this many steps in a row


# model.embed: stop once the best candidate has converged. On the moving block as accurate as
# the full search at about a quarter of the time (benchmarks/bench_embedding.py measures both).
EMBED_SEARCH = SearchConfig(n_candidates=32, tol=0.01)


def matching_entries(codebook: Codebook, obs: torch.Tensor) -> torch.Tensor:
    """(B, C) bool: the codebook entries whose training observation is nearest to each obs
    (identical to it where one is); all training states that could have produced it."""
    dist = torch.cdist(obs.flatten(1), codebook.obs.flatten(1))                        # (B, C)
    return dist <= dist.min(dim=1, keepdim=True).values + 1e-6


def spread_entries(latents: torch.Tensor, allowed: torch.Tensor, n: int, gen: torch.Generator) -> torch.Tensor:
    """Farthest-point sampling: per row, n allowed entries spread over their latents.

    latents (C, n_z), allowed (B, C) bool -> indices (B, n). The first pick is the allowed
    entry with the highest of C random scores drawn once for all rows (so a row's picks do not
    depend on the other rows); each next one is the allowed entry farthest from those picked
    (repeats once all coincide). Batched over rows; the loop runs over the n picks.
    """
    score = torch.where(allowed, torch.rand(allowed.shape[1], generator=gen), -1.0)
    picks = [score.argmax(dim=1)]
    far = torch.where(allowed, torch.inf, -1.0)
    for _ in range(n - 1):
        step = (latents[picks[-1]][:, None] - latents).norm(dim=-1)                   # (B, C)
        far = torch.where(allowed, torch.minimum(far, step), -1.0)
        picks.append(far.argmax(dim=1))
    return torch.stack(picks, dim=1)


def initial_candidates(codebook: Codebook, obs: torch.Tensor, config: SearchConfig,
                       gen: torch.Generator) -> torch.Tensor:
    """obs (B, *obs_shape) -> starting candidates (B, K, n_z): n_top codebook latents spread
    (farthest-point) over the entries whose training observation matches obs, plus
    noise * std Gaussian noise, then K - n_top uniform samples over the codebook's box. The
    noise and the uniform samples are drawn once and shared by every row, so a row's
    candidates depend on its own observation alone."""
    low, high, std = codebook.stats()
    n_top = min(config.n_top, config.n_candidates, len(codebook))
    latents = codebook.mean.detach()
    top = latents[spread_entries(latents, matching_entries(codebook, obs), n_top, gen)]   # (B, n_top, n_z)
    top = top + config.noise * std * torch.randn(n_top, len(low), generator=gen)
    uniform = low + (high - low) * torch.rand(config.n_candidates - n_top, len(low), generator=gen)
    return torch.cat([top, uniform.expand(len(obs), -1, -1)], dim=1)


def candidate_losses(decoder: Decoder, z: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
    """L_state of each candidate: z (B, K, n_z), obs (B, *obs_shape) -> BCE (B, K)."""
    return bce(decoder(z), obs[:, None], len(decoder.obs_shape))


@torch.enable_grad()
def refine(decoder: Decoder, z: torch.Tensor, obs: torch.Tensor, steps: int, lr: float,
           tol: float = 0.0, patience: int = 3) -> torch.Tensor:
    """Up to `steps` Adam steps on every candidate at once, decoder frozen: (B, K, n_z) ->
    (B, K, n_z). Adam acts elementwise and each candidate's loss depends on it alone, so this
    equals optimising each candidate separately. With tol > 0 each row stops on its own once
    its best loss has not fallen by more than tol (BCE summed over pixels) for `patience`
    steps in a row: its answer has converged, and it keeps the candidates it had then (the
    others go on), so a row's result does not depend on the other rows."""
    z = z.detach().clone().requires_grad_(True)
    optimizer = torch.optim.Adam([z], lr=lr)
    done = z.detach().clone()
    active = torch.ones(len(z), dtype=torch.bool)
    previous, still = None, torch.zeros(len(z), dtype=torch.long)
    for _ in range(steps):
        losses = candidate_losses(decoder, z, obs)
        if tol > 0:
            best = losses.detach().min(dim=1).values
            if previous is not None:
                still = torch.where(previous - best <= tol, still + 1, 0)
            stopping = active & (still >= patience)
            done[stopping] = z.detach()[stopping]
            active &= ~stopping
            if not active.any():
                break
            previous = best
        (z.grad,) = torch.autograd.grad(losses.sum(), z)
        optimizer.step()
    done[active] = z.detach()[active]
    return done


def pick(z: torch.Tensor, losses: torch.Tensor) -> torch.Tensor:
    """The lowest-loss candidate of each row: z (B, K, n_z), losses (B, K) -> (B, n_z)."""
    return z[torch.arange(len(z)), losses.argmin(dim=1)]


def embed_search(decoder: Decoder, codebook: Codebook, obs, config: SearchConfig = SearchConfig()
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Inference search for each observation (B, *obs_shape), a float tensor already checked
    (LatentModel.search checks what users pass).

    Returns the best latent (B, n_z), all refined candidates (B, K, n_z) and their losses
    (B, K). Deterministic given config.seed.
    """
    gen = torch.Generator().manual_seed(config.seed)
    z0 = initial_candidates(codebook, obs, config, gen)
    z = refine(decoder, z0, obs, config.steps, config.lr, config.tol, config.patience)
    with torch.no_grad():
        losses = candidate_losses(decoder, z, obs)
    return pick(z, losses), z, losses
