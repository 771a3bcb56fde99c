"""The encoder phi of the encoder-decoder baselines: observation -> latent.

AE uses its output as the latent z; E2C splits it into the mean and log-variance of
q(z | x) = N(mu, diag(exp(log_var))).
"""
from __future__ import annotations

import math

import torch
from torch import nn

from .decoder import mlp


class Encoder(nn.Module):
    """phi: x (B, *obs_shape) -> (B, out_dim); out_dim = n_z (AE) or 2 n_z (E2C)."""

    def __init__(self, obs_shape: tuple[int, ...], out_dim: int, hidden: int = 128, layers: int = 2):
        super().__init__()
        self.obs_shape = tuple(obs_shape)
        self.net = nn.Sequential(nn.Flatten(), mlp([math.prod(self.obs_shape)] + [hidden] * layers + [out_dim]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)
