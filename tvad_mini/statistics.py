"""Statistics over training seeds and trials: the median, the mean and a bootstrap 95% interval.

A cell of the paper's tables is, for us, one number per training seed (a mean over that seed's
trials, or a prediction error). The seeds stand in for the laptops students train on, so a
cell's uncertainty comes from both: `bootstrap_means` resamples the seeds and, within each
chosen seed, its trials. Everything is seeded: the same values give the same interval.
"""
from __future__ import annotations

import numpy as np

from .arrays import as_array

REPLICATES = 2000           # bootstrap replicates
LEVEL = 0.95                # the interval's coverage


def bootstrap_means(values, replicates: int = REPLICATES, seed: int = 0) -> np.ndarray:
    """values (S, n): n trials (n = 1 for a per-seed number) of each of S training seeds.

    Each replicate draws S seeds with replacement and, for each draw, n of that seed's trials
    with replacement, and takes the mean of all S x n: (replicates,)."""
    values = as_array(values, "values", (None, None))
    if values.size == 0:
        raise ValueError(f"values must hold at least one seed and one trial, got shape {values.shape}")
    rng = np.random.default_rng(seed)
    n_seeds, n_trials = values.shape
    seeds = rng.integers(0, n_seeds, (replicates, n_seeds, 1))
    trials = rng.integers(0, n_trials, (replicates, n_seeds, n_trials))
    return values[seeds, trials].mean(axis=(1, 2))


def interval(replicates: np.ndarray, level: float = LEVEL) -> tuple[float, float]:
    """The central `level` interval of bootstrap replicates: (low, high)."""
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(replicates, [tail, 100 - tail])
    return float(low), float(high)


def summary(values, seed: int = 0) -> dict:
    """values (S, n) as in bootstrap_means -> {"median", "mean", "min", "max": of the S seeds'
    means; "low", "high": the bootstrap 95% interval of the mean over seeds and trials}."""
    values = as_array(values, "values", (None, None))
    per_seed = values.mean(axis=1)
    low, high = interval(bootstrap_means(values, seed=seed))
    return {"median": float(np.median(per_seed)), "mean": float(per_seed.mean()), "min": float(per_seed.min()),
            "max": float(per_seed.max()), "low": low, "high": high}


def difference(a, b) -> dict:
    """Is method a's mean different from method b's? a, b (S, n) as in bootstrap_means (each
    bootstrapped on its own, from different random streams). Returns {"difference": mean a -
    mean b, "low", "high": its bootstrap 95% interval, "clear": whether that interval leaves
    out 0}."""
    gap = bootstrap_means(a, seed=1) - bootstrap_means(b, seed=2)
    low, high = interval(gap)
    a, b = as_array(a, "a", (None, None)), as_array(b, "b", (None, None))
    return {"difference": float(a.mean() - b.mean()), "low": low, "high": high, "clear": bool(low > 0 or high < 0)}
