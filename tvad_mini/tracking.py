"""Multi-candidate latent tracking over trajectories (paper section 4.3, Algorithm 1).

`LatentTracker` keeps K latent candidates per trajectory like a particle filter: each is
scored by how well its trajectory, rolled back through the dynamics, explains every
observation seen, and the best one is returned.
"""
from __future__ import annotations

import torch

from .models.latent_models import LatentModel
from .models.loss import bce
from .models.search import SearchConfig, pick, refine
from .settings import check_count, check_real

# The search that starts the candidates, stopping once the best has converged. With 10 Adam steps
# per update (stopping likewise) it is as accurate as 64 candidates and 40 steps in a fifth of
# the time (benchmarks/bench_tracking.py measures both).
TRACKER_SEARCH = SearchConfig(n_candidates=32, tol=0.01)


class LatentTracker:
    """Track B trajectories at once with K latent candidates each.

    reset(obs) starts the candidates by inference search (`search`, with n_candidates and
    seed replaced by the arguments). update(action, obs) propagates them with (A, B) plus
    Gaussian noise (process_noise x the codebook's std), refines them against the new
    observation (up to update_steps Adam steps at update_lr, stopping once converged by
    update_tol, see models.search.refine) and returns, per trajectory, the
    candidate whose rolled-back trajectory has the lowest summed BCE against every
    observation seen, or only the latest `window` ones (for a world that also moves by
    itself, unknown to the dynamics). For AE/E2C the latent is simply the encoder's (K = 1).
    `candidates` (B, K, n_z) is the current set, `losses` (B, K) their scores.
    """

    def __init__(self, model: LatentModel, n_candidates: int = TRACKER_SEARCH.n_candidates, seed: int = 0,
                 search: SearchConfig = TRACKER_SEARCH, process_noise: float = 0.05, update_steps: int = 10,
                 update_lr: float = 0.1, update_tol: float = 0.01, window: int | None = None):
        self.model = model
        self.search = search.replace(n_candidates=n_candidates, seed=seed)
        check_real("process_noise", process_noise, minimum=0.0)
        check_count("update_steps", update_steps, minimum=0)
        check_real("update_lr", update_lr, minimum=0.0, strict=True)
        check_real("update_tol", update_tol, minimum=0.0)
        check_count("window", window, optional=True)
        self.window = window
        self.process_noise, self.update_steps = float(process_noise), int(update_steps)
        self.update_lr, self.update_tol = float(update_lr), float(update_tol)
        self.gen = torch.Generator().manual_seed(self.search.seed + 1)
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
        z, self.candidates, self.losses = self.model.search(obs, self.search)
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
        if self.window is not None:
            self.observations = self.observations[-self.window:]
            self.actions = self.actions[len(self.actions) - (self.window - 1):]
        if not self.model.decoder_only:
            return self.encode(obs)
        decoder = self.model.decoder
        with torch.no_grad():
            _, _, std = self.model.codebook.stats()
            z = self.model.dynamics(self.candidates, action[:, None])
            z = z + self.process_noise * std * torch.randn(z.shape, generator=self.gen)
        self.candidates = refine(decoder, z, obs, self.update_steps, self.update_lr, self.update_tol)
        with torch.no_grad():
            self.losses = self.window_losses(self.candidates)
            return pick(self.candidates, self.losses)

    def window_losses(self, z: torch.Tensor) -> torch.Tensor:
        """Summed BCE of each candidate's rolled-back trajectory against every observation
        seen: z (B, K, n_z) at the latest time -> (B, K). One decoder call for the window."""
        latents = [z]
        for action in reversed(self.actions):
            latents.append(self.model.dynamics.rollback(latents[-1], action[:, None]))
        latents = torch.stack(latents[::-1])                                   # (t+1, B, K, n_z)
        seen = torch.stack(self.observations)[:, :, None]                       # (t+1, B, 1, *obs_shape)
        return bce(self.model.decoder(latents), seen, len(self.model.obs_shape)).sum(0)

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.model.embed(obs)
        self.candidates, self.losses = z[:, None], torch.zeros(len(z), 1)
        return z
