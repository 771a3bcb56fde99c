"""Noise sensitivity of the inference search (paper Table 5, appendix B.1.2): recover known
codebook entries from noisy starts."""
from __future__ import annotations

import time

import torch

from ..evaluate import exact_fraction
from ..models.search import SearchConfig, refine

NOISE_LEVELS = (0.001, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)


def noise_sensitivity(models: dict, levels=NOISE_LEVELS, n_entries: int = 500, seed: int = 0,
                      steps: int | None = None, lr: float | None = None) -> dict:
    """Table 5 (appendix B.1.2): recover known codebook entries from noisy starts.

    For each decoder-only model, a seeded sample of n_entries codebook entries z_gth (VAD:
    the means mu_i) starts the gradient search (`models.search.refine`, one candidate, against
    the entry's training observation x_gth) at z_gth + level * std * eps, std the codebook's
    per-dimension std, eps ~ N(0, I) (the same eps for every level and model). Per level:
      "latent": mean over entries of sum_d ((z*_d - z_gth_d) / std_d)^2, the squared L2
                distance in dispersion units (the value at the start is about level^2 n_z);
      "state":  mean over entries of sum over pixels of (psi(z*) - x_gth)^2, psi(z*) the
                decoded probabilities;
      "exact":  fraction whose psi(z*) > 0.5 equals x_gth in every pixel.
    "state_at_gth", "exact_at_gth": the same two for psi(z_gth) itself, without search;
    "_z_gth" (n_entries, n_z) and "_inferred" (one (n_entries, n_z) array per level) for plots.
    steps and lr default to the full search's (models.search.SearchConfig()).
    Returns {"levels": [...], kind: {"latent": [...], "state": [...], "exact": [...],
    "state_at_gth": float, "exact_at_gth": float}, "seconds": float}.
    """
    levels = [float(level) for level in levels]
    if not levels or min(levels) < 0:
        raise ValueError(f"levels must be a non-empty list of values >= 0, got {levels}")
    if n_entries < 1:
        raise ValueError(f"n_entries must be >= 1, got {n_entries}")
    steps = SearchConfig().steps if steps is None else int(steps)
    lr = SearchConfig().lr if lr is None else float(lr)
    start = time.perf_counter()
    result = {"levels": levels}
    for kind, model in models.items():
        if not model.decoder_only or model.codebook is None:
            raise ValueError(f"noise_sensitivity needs trained decoder-only models (AD, VAD), got {kind!r}")
        codebook = model.codebook.mean.detach()
        gen = torch.Generator().manual_seed(int(seed))
        index = torch.randperm(len(codebook), generator=gen)[:n_entries]
        eps = torch.randn(len(index), codebook.shape[1], generator=gen)
        z_gth, obs, std = codebook[index], model.train_obs[index], codebook.std(0)
        with torch.no_grad():
            decoded = model.decode(z_gth)
        scores = {"latent": [], "state": [], "exact": [], "state_at_gth": pixel_error(decoded, obs),
                  "exact_at_gth": exact_fraction(model, z_gth, obs), "_z_gth": z_gth.numpy(), "_inferred": []}
        for level in levels:
            z = refine(model.decoder, (z_gth + level * std * eps)[:, None], obs, steps, lr)[:, 0]
            with torch.no_grad():
                decoded = model.decode(z)
            scores["latent"].append(float(((z - z_gth) / std).square().sum(1).mean()))
            scores["state"].append(pixel_error(decoded, obs))
            scores["exact"].append(exact_fraction(model, z, obs))
            scores["_inferred"].append(z.numpy())
        result[kind] = scores
    result["seconds"] = time.perf_counter() - start
    return result


def pixel_error(decoded: torch.Tensor, obs: torch.Tensor) -> float:
    """Squared error summed over pixels, averaged over rows: (B, *obs_shape) twice -> float."""
    return float((decoded - obs).square().flatten(1).sum(1).mean())
