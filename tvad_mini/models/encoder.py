"""The encoder phi of the encoder-decoder baselines: observation -> latent.

AE uses its output as the latent z; E2C splits it into the mean and log-variance of
q(z | x) = N(mu, diag(exp(log_var))).
"""
from __future__ import annotations

import math

import torch
from torch import nn

from .decoder import mlp, uses_conv


class ConvEncoder(nn.Module):
    """x (B, C, H, W) -> (B, out_dim): two stride-2 convs, then an MLP."""

    def __init__(self, obs_shape: tuple[int, ...], out_dim: int, hidden: int, channels: int = 32):
        super().__init__()
        self.in_shape = obs_shape if len(obs_shape) == 3 else (1, *obs_shape)
        c, h, w = self.in_shape
        self.conv = nn.Sequential(
            nn.Conv2d(c, channels, 3, stride=2, padding=1), nn.ELU(),
            nn.Conv2d(channels, channels, 3, stride=2, padding=1), nn.ELU(), nn.Flatten())
        flat = channels * math.ceil(math.ceil(h / 2) / 2) * math.ceil(math.ceil(w / 2) / 2)
        self.fc = mlp([flat, hidden, out_dim])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.conv(x.reshape(-1, *self.in_shape)))


class Encoder(nn.Module):
    """phi: x (B, *obs_shape) -> (B, out_dim); out_dim = n_z (AE) or 2 n_z (E2C)."""

    def __init__(self, obs_shape: tuple[int, ...], out_dim: int, hidden: int = 128, layers: int = 2):
        super().__init__()
        self.obs_shape = tuple(obs_shape)
        if uses_conv(self.obs_shape):
            self.net = ConvEncoder(self.obs_shape, out_dim, hidden)
        else:
            self.net = nn.Sequential(nn.Flatten(), mlp([math.prod(self.obs_shape)] + [hidden] * layers + [out_dim]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)
