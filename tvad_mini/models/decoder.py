"""The shared decoder psi: latent z -> observation logits.

An MLP for small observations such as the moving block's (8, 12) masks; a small
transposed-conv net for image-shaped observations larger than CONV_MIN_SIDE on both
spatial sides, e.g. (2, 25, 20) (channels first) or (25, 20) (one channel).
"""
from __future__ import annotations

import math

import torch
from torch import nn

CONV_MIN_SIDE = 16


def uses_conv(obs_shape: tuple[int, ...]) -> bool:
    """True for image-shaped observations, (H, W) or (C, H, W), with H, W > CONV_MIN_SIDE."""
    return len(obs_shape) in (2, 3) and min(obs_shape[-2:]) > CONV_MIN_SIDE


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of the given widths with ELU between them (none after the last)."""
    layers = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        if i < len(sizes) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class ConvDecoder(nn.Module):
    """z (B, n_z) -> logits (B, C, H, W): a linear map to a (width, H/4, W/4) grid, two
    upsample-and-conv stages, then a crop to (H, W)."""

    def __init__(self, latent_dim: int, obs_shape: tuple[int, ...], hidden: int, channels: int = 32):
        super().__init__()
        self.out_shape = obs_shape if len(obs_shape) == 3 else (1, *obs_shape)
        c, h, w = self.out_shape
        self.grid = (channels, math.ceil(h / 4), math.ceil(w / 4))
        self.fc = mlp([latent_dim, hidden, math.prod(self.grid)])
        self.up = nn.Sequential(
            nn.ELU(), nn.Upsample(scale_factor=2), nn.Conv2d(channels, channels, 3, padding=1),
            nn.ELU(), nn.Upsample(scale_factor=2), nn.Conv2d(channels, c, 3, padding=1))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        c, h, w = self.out_shape
        x = self.up(self.fc(z).view(-1, *self.grid))
        return x[:, :, :h, :w]


class Decoder(nn.Module):
    """psi: z (..., n_z) -> logits (..., *obs_shape); any leading batch dimensions."""

    def __init__(self, latent_dim: int, obs_shape: tuple[int, ...], hidden: int = 128, layers: int = 2):
        super().__init__()
        self.obs_shape = tuple(obs_shape)
        if uses_conv(self.obs_shape):
            self.net = ConvDecoder(latent_dim, self.obs_shape, hidden)
        else:
            self.net = mlp([latent_dim] + [hidden] * layers + [math.prod(self.obs_shape)])

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        lead = z.shape[:-1]
        return self.net(z.reshape(-1, z.shape[-1])).reshape(*lead, *self.obs_shape)
