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


class RolloutCodebook(Codebook):
    """A codebook whose entries are each training trajectory's first entry rolled forward by
    the model's own dynamics: z_{n,t+1} = A z_{n,t} + B u_{n,t}. Only the N starts (N, n_z)
    (and, variational, every entry's log-variance) are free, so every trajectory moves in the
    latent exactly as its actions say, also where the observation does not change, and the
    consistency term is zero. A training-time form: `entries()` gives the plain Codebook.

    `dynamics` (models.dynamics.LinearDynamics) is held by reference, not as a submodule, so
    its A and B stay in the model's own parameter group; actions (N, T, n_u).
    """

    def __init__(self, codebook: Codebook, actions: torch.Tensor, dynamics: nn.Module):
        nn.Module.__init__(self)
        n, t = actions.shape[:2]
        if len(codebook) != n * (t + 1):
            raise ValueError(f"the codebook has {len(codebook)} entries, not one per state of {n} trajectories "
                             f"of {t} steps ({n * (t + 1)})")
        self.start = nn.Parameter(codebook.mean.detach().reshape(n, t + 1, -1)[:, 0].clone())
        self.log_var = None if codebook.log_var is None else nn.Parameter(codebook.log_var.detach().clone())
        self.register_buffer("obs", codebook.obs)
        self.register_buffer("actions", actions.detach().to(torch.float32).clone())
        self.__dict__["dynamics"] = dynamics

    @property
    def mean(self) -> torch.Tensor:
        """(C, n_z) every entry, rolled out from the starts (entry n * (T + 1) + t)."""
        path = self.dynamics.rollout(self.start, self.actions)                    # (N, T, n_z)
        return torch.cat([self.start[:, None], path], dim=1).reshape(-1, self.start.shape[-1])

    def entries(self) -> Codebook:
        """The plain Codebook of the current entries (and log-variances)."""
        plain = Codebook(self.mean.detach(), self.obs)
        if self.log_var is not None:
            plain.log_var = nn.Parameter(self.log_var.detach().clone())
        return plain
