"""Embedding cost, encoder against inference search (paper Table 4, appendix B.1.1)."""
from __future__ import annotations

import time

import numpy as np
import torch

from ..evaluate import exact_fraction
from ..models.search import SearchConfig

# Table 4's search: the full search, with the candidates per batch size of BATCH_CANDIDATES.
TABLE4_SEARCH = SearchConfig()
BATCH_CANDIDATES = {1: 64, 10: 64, 100: 64, 1000: 16, 10000: 4}


def median_time(fn, repeats: int, warm_up: bool = True, clock=time.perf_counter) -> tuple[float, object]:
    """Median seconds of `repeats` calls of fn() (after one untimed warm-up call if warm_up),
    and fn()'s last value. `clock()` returns seconds."""
    value = fn() if warm_up else None
    times = []
    for _ in range(repeats):
        begin = clock()
        value = fn()
        times.append(clock() - begin)
    return float(np.median(times)), value


def embedding_cost(models: dict, observations, batch_sizes=(1, 10, 100, 1000, 10000), candidates=None,
                   repeats=None, seed: int = 0) -> dict:
    """Table 4 (appendix B.1.1): seconds to embed a batch of B observations, in one run.

    observations (N, *obs_shape) (e.g. held-out test observations); each batch is a seeded
    sample of B of them (with replacement if B > N). Encoder models (AE, E2C) time one
    no-grad forward pass `model.embed`; decoder-only models (AD, VAD) time the inference
    search `model.search` (TABLE4_SEARCH) on all B observations (model.embed would search each
    distinct observation once, which makes big batches look free), with
    candidates[B] candidates (default BATCH_CANDIDATES).
    Times are medians of repeats[B] calls (default 10 for B <= 10, 3 for B <= 100, 1 above;
    at least 20 for encoders), after an untimed warm-up call for B <= 100 (the bigger
    batches run after the small ones, so torch is warm already). Accuracy: fraction of the batch whose embedding decodes (> 0.5) to
    exactly its observation.
    Returns {"batch_sizes": [...], "candidates": [...], kind: {"seconds": [...],
    "accuracy": [...]}, "threads": int, "total_seconds": float}.
    """
    candidates = {**BATCH_CANDIDATES, **(candidates or {})}
    observations = np.asarray(observations, dtype=np.float32)
    batch_sizes = [int(b) for b in batch_sizes]
    if not batch_sizes or min(batch_sizes) < 1:
        raise ValueError(f"batch_sizes must be integers >= 1, got {batch_sizes}")
    missing = [b for b in batch_sizes if b not in candidates]
    if missing:
        raise ValueError(f"no candidate count for batch size(s) {missing}: pass candidates={{B: K}}")
    threads = torch.get_num_threads()
    begin = time.perf_counter()
    rng = np.random.default_rng(seed)
    batches = [torch.as_tensor(observations[rng.choice(len(observations), b, replace=b > len(observations))])
               for b in batch_sizes]
    result = {"batch_sizes": batch_sizes, "candidates": [candidates[b] for b in batch_sizes]}
    for kind, model in models.items():
        seconds, accuracy = [], []
        for b, obs in zip(batch_sizes, batches):
            n = (repeats or {}).get(b, 10 if b <= 10 else 3 if b <= 100 else 1)
            if model.decoder_only:
                config = TABLE4_SEARCH.replace(n_candidates=candidates[b], seed=seed)
                search = lambda: model.search(obs, config)  # noqa: E731
                t, (z, _, _) = median_time(search, n, warm_up=b <= 100)
            else:
                t, z = median_time(lambda: model.embed(obs), max(n, 20))
            seconds.append(t)
            accuracy.append(exact_fraction(model, z, obs))
        result[kind] = {"seconds": seconds, "accuracy": accuracy}
    result["threads"], result["total_seconds"] = threads, time.perf_counter() - begin
    return result
