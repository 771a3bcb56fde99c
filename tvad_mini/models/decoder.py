"""The shared decoder psi: latent z -> observation logits, an MLP with ELU activations."""
from __future__ import annotations

import math

import torch
from torch import nn


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of the given widths with ELU between them (none after the last)."""
    layers = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class Decoder(nn.Module):
    """psi: z (..., n_z) -> logits (..., *obs_shape); any leading batch dimensions."""

    def __init__(self, latent_dim: int, obs_shape: tuple[int, ...], hidden: int = 128, layers: int = 2):
        super().__init__()
        self.obs_shape = tuple(obs_shape)
        self.net = mlp([latent_dim] + [hidden] * layers + [math.prod(self.obs_shape)])

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        lead = z.shape[:-1]
        return self.net(z.reshape(-1, z.shape[-1])).reshape(*lead, *self.obs_shape)
