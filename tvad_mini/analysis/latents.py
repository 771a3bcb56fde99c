"""The latents a model gave its training states, and the checks the analyses share.

States are moving-block cells; latent scales are compared in units of the latents'
dispersion (their standard deviation), so models with different latent scales compare.
"""
from __future__ import annotations

import numpy as np

from ..arrays import as_array


def training_latents(model, train_data) -> np.ndarray:
    """The latent of every training entry i = n * (T+1) + t, (C, n_z) float32: codebook means
    for AD/VAD, the encoder's latent (mean for E2C) of train_data.obs for AE/E2C."""
    if model.decoder_only:
        if model.codebook is None:
            raise RuntimeError(f"{model.kind} model has no codebook yet: train it first")
        return model.codebook.mean.detach().numpy().copy()
    return model.embed(np.asarray(train_data.obs).reshape(-1, *model.obs_shape)).numpy()


def training_states(train_data) -> np.ndarray:
    """The state of every training entry, (C, state_dim), in the codebook's order."""
    states = np.asarray(train_data.states)
    return states.reshape(-1, states.shape[-1])


def dispersion(latents: np.ndarray) -> float:
    """One scale of a latent cloud (C, n_z): sqrt of the mean per-dimension variance."""
    return float(np.sqrt(np.asarray(latents, dtype=np.float64).var(0).mean()))


def check_pairs(states, latents) -> tuple[np.ndarray, np.ndarray]:
    """Validate states (C, d_s) and latents (C, n_z) with the same C >= 2 and finite values."""
    states, latents = as_array(states, "states", ("C", "d_s")), as_array(latents, "latents", ("C", "n_z"))
    if len(states) != len(latents) or len(states) < 2:
        raise ValueError(f"states (C, d_s) and latents (C, n_z) need the same C >= 2, got "
                         f"{states.shape} and {latents.shape}")
    return states, latents


def distinct_states(states, latents) -> tuple[np.ndarray, np.ndarray]:
    """Group entries by state: distinct states (S, d_s) and the mean latent of each (S, n_z)."""
    states, latents = check_pairs(states, latents)
    unique, inverse = np.unique(states, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    sums = np.zeros((len(unique), latents.shape[1]))
    np.add.at(sums, inverse, latents)
    return unique, sums / np.bincount(inverse)[:, None]


def subsample(n: int, n_points: int | None, seed: int) -> np.ndarray:
    """Indices of a seeded subsample of min(n, n_points) of n points (all if n_points is None)."""
    if n_points is None or n_points >= n:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=n_points, replace=False))
