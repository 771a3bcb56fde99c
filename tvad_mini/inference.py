"""Embedding by inference search (paper section 4.3) and multi-candidate latent tracking.

Decoder-only models (AD, VAD) have no encoder: the latent of an observation x is found by
gradient descent on L_state(psi(z), x) (BCE, decoder frozen) from K candidates per
observation at once, a (B, K, n_z) tensor, started from uniform samples over the
codebook's range and from n_top codebook entries spread over all training states whose
observation matches x, plus Gaussian noise. `LatentTracker` keeps the K candidates over a
trajectory like a particle filter: each candidate is scored by how well its predictions
explained every observation seen, and the best one is returned.
"""
from __future__ import annotations

import torch

from .models.latent_models import LatentModel
from .models.loss import bce
from .threads import use_fastest_threads

SEARCH_DEFAULTS = {"n_candidates": 64, "n_top": 16, "steps": 40, "lr": 0.1, "noise": 0.05, "seed": 0, "tol": 0.0}
# Stop when the best candidate has converged: on the moving block as accurate as the defaults
# at about a quarter of the time (benchmarks/bench_embedding.py measures both side by side).
FAST_SEARCH = {"n_candidates": 32, "tol": 0.01}


def search_config(options: dict) -> dict:
    """SEARCH_DEFAULTS updated with `options`; ValueError on an unknown key."""
    unknown = sorted(set(options) - set(SEARCH_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown search option(s) {unknown}; allowed: {sorted(SEARCH_DEFAULTS)}")
    return {**SEARCH_DEFAULTS, **options}


def codebook_stats(model: LatentModel) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per-dimension (min, max, std) of the codebook latents (means for VAD), each (n_z,)."""
    if model.codebook is None:
        raise RuntimeError(f"{model.kind} model has no codebook yet: train it first")
    z = model.codebook.mean.detach()
    return z.min(0).values, z.max(0).values, z.std(0)


def matching_entries(model: LatentModel, obs: torch.Tensor) -> torch.Tensor:
    """(B, C) bool: the codebook entries whose training observation is nearest to each obs
    (identical to it where one is); all training states that could have produced it."""
    dist = torch.cdist(obs.flatten(1), model.train_obs.flatten(1))                    # (B, C)
    return dist <= dist.min(dim=1, keepdim=True).values + 1e-6


def spread_entries(latents: torch.Tensor, allowed: torch.Tensor, n: int, gen: torch.Generator) -> torch.Tensor:
    """Farthest-point sampling: per row, n allowed entries spread over their latents.

    latents (C, n_z), allowed (B, C) bool -> indices (B, n). The first pick is random; each
    next one is the allowed entry farthest from those picked (repeats once all coincide).
    Batched over rows; the loop runs over the n picks.
    """
    score = torch.where(allowed, torch.rand(allowed.shape, generator=gen), -1.0)
    picks = [score.argmax(dim=1)]
    far = torch.where(allowed, torch.inf, -1.0)
    for _ in range(n - 1):
        step = (latents[picks[-1]][:, None] - latents).norm(dim=-1)                   # (B, C)
        far = torch.where(allowed, torch.minimum(far, step), -1.0)
        picks.append(far.argmax(dim=1))
    return torch.stack(picks, dim=1)


def initial_candidates(model: LatentModel, obs: torch.Tensor, n_candidates: int, n_top: int,
                       noise: float, gen: torch.Generator) -> torch.Tensor:
    """obs (B, *obs_shape) -> starting candidates (B, K, n_z): n_top codebook latents spread
    (farthest-point) over the entries whose training observation matches obs, plus
    noise * std Gaussian noise, then K - n_top uniform samples over the codebook's box."""
    low, high, std = codebook_stats(model)
    n_top = min(n_top, n_candidates, len(model.codebook))
    latents = model.codebook.mean.detach()
    top = latents[spread_entries(latents, matching_entries(model, obs), n_top, gen)]     # (B, n_top, n_z)
    top = top + noise * std * torch.randn(top.shape, generator=gen)
    uniform = low + (high - low) * torch.rand(len(obs), n_candidates - n_top, model.latent_dim, generator=gen)
    return torch.cat([top, uniform], dim=1)


def candidate_losses(model: LatentModel, z: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
    """L_state of each candidate: z (B, K, n_z), obs (B, *obs_shape) -> BCE (B, K)."""
    return bce(model.decoder(z), obs[:, None], len(model.obs_shape))


@torch.enable_grad()
def refine(model: LatentModel, z: torch.Tensor, obs: torch.Tensor, steps: int, lr: float,
           tol: float = 0.0, patience: int = 3) -> torch.Tensor:
    """Up to `steps` Adam steps on every candidate at once, decoder frozen: (B, K, n_z) ->
    (B, K, n_z). Adam acts elementwise and each candidate's loss depends on it alone, so this
    equals optimising each candidate separately. With tol > 0 it stops once no row's best
    loss has fallen by more than tol (BCE summed over pixels) for `patience` steps in a row:
    the answer has converged (the other candidates may still be moving)."""
    z = z.detach().clone().requires_grad_(True)
    optimizer = torch.optim.Adam([z], lr=lr)
    previous, still = None, 0
    for _ in range(steps):
        losses = candidate_losses(model, z, obs)
        if tol > 0:
            best = losses.detach().min(dim=1).values
            still = still + 1 if previous is not None and float((previous - best).max()) <= tol else 0
            if still >= patience:      # converged
                break
            previous = best
        (z.grad,) = torch.autograd.grad(losses.sum(), z)
        optimizer.step()
    return z.detach()


def embed_search(model: LatentModel, obs, **options) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Inference search for each observation (B, *obs_shape).

    options: SEARCH_DEFAULTS keys. Returns the best latent (B, n_z), all refined candidates
    (B, K, n_z) and their losses (B, K). Deterministic given `seed`.
    """
    cfg = search_config(options)
    use_fastest_threads()
    obs = model.check_obs(obs)
    gen = torch.Generator().manual_seed(int(cfg["seed"]))
    z0 = initial_candidates(model, obs, int(cfg["n_candidates"]), int(cfg["n_top"]), cfg["noise"], gen)
    z = refine(model, z0, obs, int(cfg["steps"]), cfg["lr"], float(cfg["tol"]))
    with torch.no_grad():
        losses = candidate_losses(model, z, obs)
    return pick(z, losses), z, losses


def pick(z: torch.Tensor, losses: torch.Tensor) -> torch.Tensor:
    """The lowest-loss candidate of each row: z (B, K, n_z), losses (B, K) -> (B, n_z)."""
    return z[torch.arange(len(z)), losses.argmin(dim=1)]


TRACKER_DEFAULTS = {"process_noise": 0.05, "update_steps": 40, "update_lr": 0.1, "resample": 0.0,
                    "selection": "window"}


class LatentTracker:
    """Track B trajectories at once with K latent candidates each (a particle filter).

    reset(obs) starts the candidates by inference search and scores each by its BCE.
    update(action, obs) propagates them with (A, B) plus Gaussian noise (process_noise *
    codebook std), refines them against the new observation (update_steps Adam steps at
    update_lr) and returns, per trajectory, the candidate of lowest score. The score is,
    for selection="window" (default), the summed BCE of the refined candidate's trajectory
    rolled back through A^-1 against every observation seen; for selection="predicted", the
    summed BCE of each *propagated* (not yet refined) candidate's decoding against each new
    observation. With resample > 0 that
    fraction of worst candidates is then replaced by noisy copies of the best ones (and
    their scores). For AE/E2C the latent is simply the
    encoder's (K = 1). `candidates` (B, K, n_z) is the current set, `losses` (B, K) the scores.
    """

    def __init__(self, model: LatentModel, n_candidates: int = 64, seed: int = 0, **options):
        tracker = {key: options.pop(key) for key in list(options) if key in TRACKER_DEFAULTS}
        if tracker.get("selection", "window") not in ("predicted", "window"):
            raise ValueError(f"selection must be 'predicted' or 'window', got {tracker['selection']!r}")
        self.model, self.options = model, {**TRACKER_DEFAULTS, **tracker}
        self.process_noise = float(self.options["process_noise"])
        self.search = search_config({**options, "n_candidates": int(n_candidates), "seed": int(seed)})
        self.gen = torch.Generator().manual_seed(int(seed) + 1)
        self.candidates: torch.Tensor | None = None
        self.losses: torch.Tensor | None = None
        self.observations: list[torch.Tensor] = []
        self.actions: list[torch.Tensor] = []

    def reset(self, obs) -> torch.Tensor:
        """obs (B, *obs_shape) -> z (B, n_z); forgets earlier observations."""
        obs = self.model.check_obs(obs)
        self.observations, self.actions = [obs], []
        if not self.model.decoder_only:
            return self.encode(obs)
        z, self.candidates, self.losses = embed_search(self.model, obs, **self.search)
        return z

    def update(self, action, obs) -> torch.Tensor:
        """action (B, n_u) taken after the last observation, the new obs (B, *obs_shape) -> z (B, n_z)."""
        if not self.observations:
            raise RuntimeError("call reset(obs) before update(action, obs)")
        action, obs = self.model.check_action(action), self.model.check_obs(obs)
        if len(action) != len(self.observations[0]) or len(obs) != len(action):
            raise ValueError(f"action and obs must have B = {len(self.observations[0])} rows, "
                             f"got {len(action)} and {len(obs)}")
        self.observations.append(obs)
        self.actions.append(action)
        if not self.model.decoder_only:
            return self.encode(obs)
        use_fastest_threads()
        opt = self.options
        with torch.no_grad():
            _, _, std = codebook_stats(self.model)
            z = self.model.dynamics(self.candidates, action[:, None])
            z = z + self.process_noise * std * torch.randn(z.shape, generator=self.gen)
            predicted = candidate_losses(self.model, z, obs)
        self.candidates = refine(self.model, z, obs, int(opt["update_steps"]), opt["update_lr"])
        with torch.no_grad():
            self.losses = self.losses + predicted if opt["selection"] == "predicted" \
                else self.window_losses(self.candidates)
            best = pick(self.candidates, self.losses)
            if opt["resample"] > 0:
                self.resample(float(opt["resample"]), std)
        return best

    def resample(self, fraction: float, std: torch.Tensor) -> None:
        """Replace the worst `fraction` of each row's candidates by noisy copies of its best."""
        k = self.candidates.shape[1]
        n = int(fraction * k)
        if n == 0:
            return
        order = self.losses.argsort(dim=1)
        best, worst = order[:, :n], order[:, k - n:]
        rows = torch.arange(len(order))[:, None]
        copies = self.candidates[rows, best]
        self.candidates[rows, worst] = copies + self.process_noise * std * torch.randn(copies.shape, generator=self.gen)
        self.losses[rows, worst] = self.losses[rows, best]

    def window_losses(self, z: torch.Tensor) -> torch.Tensor:
        """Summed BCE of each candidate's rolled-back trajectory against every observation
        seen: z (B, K, n_z) at the latest time -> (B, K)."""
        total = candidate_losses(self.model, z, self.observations[-1])
        for obs, action in zip(reversed(self.observations[:-1]), reversed(self.actions)):
            z = self.model.dynamics.rollback(z, action[:, None])
            total = total + candidate_losses(self.model, z, obs)
        return total

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.model.embed(obs)
        self.candidates, self.losses = z[:, None], torch.zeros(len(z), 1)
        return z
