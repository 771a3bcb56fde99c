"""The codebook of the decoder-only models: one latent per training (trajectory, time) state.

AD keeps a vector z_i per entry; VAD keeps a Gaussian N(mu_i, diag(exp(log_var_i))). Each
entry also keeps the training observation it stands for, which the inference search uses
to start from the entries that match an observation. Entry i = n * (T + 1) + t holds the
state of trajectory n at time t.
"""
from __future__ import annotations

import torch
from torch import nn


class Codebook(nn.Module):
    """C entries of dimension n_z: latents starting at `mean` (C, n_z), their training
    observations `obs` (C, *obs_shape), and a log-variance per entry starting at
    `init_log_var` only when that is given (variational)."""

    def __init__(self, mean: torch.Tensor, obs: torch.Tensor, init_log_var: float | None = None):
        super().__init__()
        self.mean = nn.Parameter(mean.detach().clone())
        self.log_var = None if init_log_var is None else nn.Parameter(torch.full_like(self.mean, float(init_log_var)))
        self.register_buffer("obs", obs.detach().to(torch.float32).clone())

    def __len__(self) -> int:
        return self.mean.shape[0]

    def forward(self, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """index (...,) int64 -> mean (..., n_z) and log_var (..., n_z) or None."""
        return self.mean[index], None if self.log_var is None else self.log_var[index]

    def stats(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-dimension (min, max, std) of the entries' latents (means for VAD), each (n_z,)."""
        z = self.mean.detach()
        return z.min(0).values, z.max(0).values, z.std(0)
