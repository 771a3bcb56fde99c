"""Reconstruction and k-step prediction errors of a model (paper Table 1, right half).

The metric is the per-pixel MSE of decoded probabilities against the true observations,
the same as tvad_mini.aliasing.encoder_floor, so the two can be compared.
"""
from __future__ import annotations

import numpy as np
import torch

from .data import Trajectories
from .models.latent_models import LatentModel

NAMES = {"ae": "AE", "e2c": "E2C", "ad": "AD", "vad": "VAD (ours)"}


@torch.no_grad()
def rollout(model: LatentModel, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """z (..., n_z), actions (..., h, n_u) -> latents after 1..h steps of (A, B), (..., h, n_z)."""
    out = []
    for j in range(actions.shape[-2]):
        z = model.dynamics(z, actions[..., j, :])
        out.append(z)
    return torch.stack(out, dim=-2)


@torch.no_grad()
def prediction_errors(model: LatentModel, test_data: Trajectories, horizons=(1, 5, 10)) -> dict:
    """{"reconstruction": MSE of decode(embed(x_t)) to x_t over all test observations,
    h: MSE of the h-step prediction decode(A^h z_t + ...) to x_{t+h} over every start t
    with t + h <= T}, z_t = model.embed(x_t)."""
    n, t1 = test_data.obs.shape[:2]
    if max(horizons) > t1 - 1:
        raise ValueError(f"horizons must be <= the test horizon {t1 - 1}, got {max(horizons)}")
    obs = torch.as_tensor(test_data.obs, dtype=torch.float32)
    actions = torch.as_tensor(test_data.actions, dtype=torch.float32)
    z = model.embed(obs.reshape(n * t1, *model.obs_shape)).reshape(n, t1, -1)
    errors = {"reconstruction": mse(model, z, obs)}
    for h in horizons:
        starts = t1 - h                                                   # t = 0 .. T - h
        steps = torch.arange(starts)[:, None] + torch.arange(h)           # (starts, h)
        z_h = rollout(model, z[:, :starts], actions[:, steps])[..., -1, :]
        errors[h] = mse(model, z_h, obs[:, h:])
    return errors


def mse(model: LatentModel, z: torch.Tensor, target: torch.Tensor) -> float:
    """Per-pixel MSE of decode(z) (..., n_z) against target (..., *obs_shape)."""
    probs = model.decode(z.reshape(-1, z.shape[-1]))
    return float(torch.mean((probs - target.reshape(probs.shape)) ** 2))


def error_table(results: dict) -> str:
    """Markdown table, one row per model kind: {kind: prediction_errors(...)} -> str."""
    horizons = [h for h in next(iter(results.values())) if h != "reconstruction"]
    head = "| Method | Reconstruction Error | " + " | ".join(f"Prediction Error {h} step" for h in horizons) + " |"
    rule = "|---" * (2 + len(horizons)) + "|"
    rows = [f"| {NAMES.get(kind, kind)} | " + " | ".join(f"{errors[key]:.3e}" for key in ["reconstruction", *horizons])
            + " |" for kind, errors in results.items()]
    return "\n".join([head, rule, *rows])
