"""Latent-space analyses of paper appendix B.1: topology (Fig. B.4), noise sensitivity of the
inference search (Table 5) and embedding cost, encoder against search (Table 4).

Plain functions on arrays. Neighbour scores use the latents as they are (Euclidean kNN does
not change under a common scale); latent steps and Table 5 errors are measured in units of
the latents' dispersion (their standard deviation) so models with different latent scales
are comparable. States are moving-block cells.
"""
from __future__ import annotations

import time

import numpy as np
import torch

from .evaluate import decodes_exactly
from .inference import SEARCH_DEFAULTS, embed_search, refine
from .threads import use_fastest_threads

NOISE_LEVELS = (0.001, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)
BATCH_CANDIDATES = {1: 64, 10: 64, 100: 64, 1000: 16, 10000: 4}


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
    states, latents = np.asarray(states, dtype=np.float64), np.asarray(latents, dtype=np.float64)
    if states.ndim != 2 or latents.ndim != 2 or len(states) != len(latents) or len(states) < 2:
        raise ValueError(f"states (C, d_s) and latents (C, n_z) need the same C >= 2, got "
                         f"{states.shape} and {latents.shape}")
    if not (np.isfinite(states).all() and np.isfinite(latents).all()):
        raise ValueError("states and latents must be finite")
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


def neighbour_ranks(states: np.ndarray, latents: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """For each point i, its k nearest neighbours in latent space (Euclidean, self excluded,
    ties by index) and their tie-aware state-space rank r(i, j) = 1 + the number of other
    points strictly closer to i in state space: both (n, k)."""
    s, z = torch.as_tensor(states), torch.as_tensor(latents)
    n = len(s)
    eye = torch.eye(n, dtype=torch.bool)
    d_z = torch.cdist(z, z).masked_fill(eye, torch.inf)
    d_s = torch.cdist(s, s).masked_fill(eye, torch.inf)
    nearest = torch.sort(d_z, dim=1, stable=True).indices[:, :k]                     # (n, k)
    sorted_s = torch.sort(d_s, dim=1).values                                         # (n, n)
    d_near = torch.gather(d_s, 1, nearest).contiguous()
    ranks = torch.searchsorted(sorted_s.contiguous(), d_near - 1e-9, right=True) + 1  # strictly closer + 1
    return nearest.numpy(), ranks.numpy()


def neighbour_preservation(states, latents, k: int = 10, n_points: int | None = 1500, seed: int = 0,
                           distinct: bool = False) -> float:
    """Mean fraction of each point's k nearest latent neighbours that are among its k nearest
    neighbours in state space, ties included (state rank <= k). 1 = perfectly preserved,
    about k / n for a random latent.

    states (C, d_s) in cells, latents (C, n_z), both Euclidean; a seeded
    subsample of n_points entries is scored among themselves. distinct=True scores the
    distinct states with the mean latent of their entries instead (duplicates merged).
    """
    states, latents = prepare(states, latents, k, n_points, seed, distinct)
    _, ranks = neighbour_ranks(states, latents, k)
    return float((ranks <= k).mean())


def trustworthiness(states, latents, k: int = 10, n_points: int | None = 1500, seed: int = 0,
                    distinct: bool = False) -> float:
    """Trustworthiness of the latent map (Venna and Kaski 2001) in [0, 1], 1 = no latent
    neighbour is far in state space: 1 - 2 / (n k (2n - 3k - 1)) * sum_i sum_{j in latent
    kNN(i)} max(0, r(i, j) - k), with the tie-aware state rank r. Arguments as
    `neighbour_preservation`; needs k < n / 2."""
    states, latents = prepare(states, latents, k, n_points, seed, distinct)
    n = len(states)
    if 2 * n - 3 * k - 1 <= 0:
        raise ValueError(f"trustworthiness needs k < n / 2, got k = {k} for n = {n} points")
    _, ranks = neighbour_ranks(states, latents, k)
    return float(1 - 2 / (n * k * (2 * n - 3 * k - 1)) * np.maximum(ranks - k, 0).sum())


def prepare(states, latents, k: int, n_points, seed: int, distinct: bool) -> tuple[np.ndarray, np.ndarray]:
    """Checked, optionally merged by state, subsampled (states, latents)."""
    states, latents = check_pairs(states, latents)
    if distinct:
        states, latents = distinct_states(states, latents)
    index = subsample(len(states), n_points, seed)
    states, latents = states[index], latents[index]
    if not 1 <= k < len(states):
        raise ValueError(f"k must be in [1, n - 1] for n = {len(states)} points, got {k}")
    return states, latents


def latent_step_jump(states, latents, step: float = 0.1, n_points: int | None = 1500, seed: int = 0,
                     distinct: bool = False) -> dict:
    """How far the true state moves when a latent moves by a fixed step.

    Each of a seeded subsample of n_points entries is moved by `step` * `dispersion`
    (latent units) in a uniformly random direction; the entry whose latent is nearest to
    the moved point, among all C, is looked up (distinct=True: among the distinct states
    with the mean latent of their entries, and the points are those states). Returns {"jump": mean Manhattan
    distance (cells) between its state and the start entry's state, "chance": the same
    for a random entry (the no-structure level), "stay": fraction of steps whose nearest
    entry has the start state}. states (C, d_s) in cells, latents (C, n_z).
    """
    states, latents = check_pairs(states, latents)
    if step < 0:
        raise ValueError(f"step must be >= 0, got {step}")
    if distinct:
        states, latents = distinct_states(states, latents)
    z = torch.as_tensor(latents)
    index = subsample(len(z), n_points, seed)
    gen = torch.Generator().manual_seed(int(seed))
    direction = torch.randn(len(index), z.shape[1], generator=gen, dtype=torch.float64)
    moved = z[index] + step * dispersion(latents) * direction / direction.norm(dim=1, keepdim=True)
    landed = torch.cdist(moved, z).argmin(dim=1).numpy()
    jumps = np.abs(states[landed] - states[index]).sum(1)
    random = torch.randint(len(z), (len(index),), generator=gen).numpy()
    return {"jump": float(jumps.mean()), "chance": float(np.abs(states[random] - states[index]).sum(1).mean()),
            "stay": float((jumps == 0).mean())}


def duplicate_spread(states, latents) -> float:
    """How scattered the entries of one state are: the mean distance of each entry's latent
    to the mean latent of its state, over the mean distance between the mean latents of
    states one cell apart (Manhattan). 0 = duplicates coincide; > 1 = they spread over
    more than a cell's spacing. states (C, d_s) in cells, latents (C, n_z)."""
    states, latents = check_pairs(states, latents)
    unique, inverse = np.unique(states, axis=0, return_inverse=True)
    _, means = distinct_states(states, latents)
    within = np.linalg.norm(latents - means[inverse.ravel()], axis=1).mean()
    adjacent = np.abs(unique[:, None] - unique[None]).sum(-1) == 1
    if not adjacent.any():
        raise ValueError("duplicate_spread needs at least two states one cell apart")
    return float(within / np.linalg.norm(means[:, None] - means[None], axis=-1)[adjacent].mean())


def latent_topology(models: dict, train_data, k: int = 10, steps=(0.05, 0.1, 0.2), n_points: int = 1500,
                    seed: int = 0) -> dict:
    """Topology scores of each model's training latents against the true states:
    {kind: {"neighbours", "trust" (per entry), "neighbours_distinct", "trust_distinct"
    (distinct states, mean latents), "spread": duplicate_spread, "jump": {step:
    latent_step_jump per entry}, "jump_distinct": {step: the same on distinct states}}}."""
    states = training_states(train_data)
    result = {}
    for kind, model in models.items():
        latents = training_latents(model, train_data)
        scores = {}
        for suffix, distinct in (("", False), ("_distinct", True)):
            scores["neighbours" + suffix] = neighbour_preservation(states, latents, k, n_points, seed, distinct)
            scores["trust" + suffix] = trustworthiness(states, latents, k, n_points, seed, distinct)
        scores["spread"] = duplicate_spread(states, latents)
        scores["jump"] = {s: latent_step_jump(states, latents, s, n_points, seed) for s in steps}
        scores["jump_distinct"] = {s: latent_step_jump(states, latents, s, n_points, seed, True) for s in steps}
        result[kind] = scores
    return result


def topology_markdown(result: dict) -> str:
    """The `latent_topology` scores as a markdown table, one row per model."""
    steps = list(next(iter(result.values()))["jump"])
    head = ("| Model | kNN kept | Trust | kNN kept (distinct) | Trust (distinct) | Duplicate spread | "
            + " | ".join(f"Jump @ {s} [cells]" for s in steps) + " | "
            + " | ".join(f"Jump @ {s} (distinct)" for s in steps) + " |")
    rows = [head, "|" + "---|" * (6 + 2 * len(steps))]
    for kind, r in result.items():
        jumps = " | ".join(f"{r['jump'][s]['jump']:.2f}" for s in steps)
        jumps_distinct = " | ".join(f"{r['jump_distinct'][s]['jump']:.2f}" for s in steps)
        rows.append(f"| {kind.upper()} | {r['neighbours']:.3f} | {r['trust']:.3f} | {r['neighbours_distinct']:.3f} | "
                    f"{r['trust_distinct']:.3f} | {r['spread']:.2f} | {jumps} | {jumps_distinct} |")
    chance = next(iter(result.values()))["jump"][steps[0]]["chance"]
    rows.append(f"\nJumps: mean Manhattan move of the true state [cells] per latent step (x dispersion); "
                f"a random entry moves {chance:.1f} cells.")
    return "\n".join(rows)


def noise_sensitivity(models: dict, levels=NOISE_LEVELS, n_entries: int = 500, seed: int = 0,
                      steps: int | None = None, lr: float | None = None) -> dict:
    """Table 5 (appendix B.1.2): recover known codebook entries from noisy starts.

    For each decoder-only model, a seeded sample of n_entries codebook entries z_gth (VAD:
    the means mu_i) starts the gradient search (`inference.refine`, one candidate, against
    the entry's training observation x_gth) at z_gth + level * std * eps, std the codebook's
    per-dimension std, eps ~ N(0, I) (the same eps for every level and model). Per level:
      "latent": mean over entries of sum_d ((z*_d - z_gth_d) / std_d)^2, the squared L2
                distance in dispersion units (the value at the start is about level^2 n_z);
      "state":  mean over entries of sum over pixels of (psi(z*) - x_gth)^2, psi(z*) the
                decoded probabilities;
      "exact":  fraction whose psi(z*) > 0.5 equals x_gth in every pixel.
    "state_at_gth", "exact_at_gth": the same two for psi(z_gth) itself, without search;
    "_z_gth" (n_entries, n_z) and "_inferred" (one (n_entries, n_z) array per level) for plots.
    steps and lr default to the search's (inference.SEARCH_DEFAULTS).
    Returns {"levels": [...], kind: {"latent": [...], "state": [...], "exact": [...],
    "state_at_gth": float, "exact_at_gth": float}, "seconds": float}.
    """
    levels = [float(level) for level in levels]
    if not levels or min(levels) < 0:
        raise ValueError(f"levels must be a non-empty list of values >= 0, got {levels}")
    if n_entries < 1:
        raise ValueError(f"n_entries must be >= 1, got {n_entries}")
    steps = int(SEARCH_DEFAULTS["steps"] if steps is None else steps)
    lr = float(SEARCH_DEFAULTS["lr"] if lr is None else lr)
    use_fastest_threads()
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
            z = refine(model, (z_gth + level * std * eps)[:, None], obs, steps, lr)[:, 0]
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


def sci(x: float) -> str:
    """A number the way the paper's tables print it: 0.1693, 3.963e-04."""
    return f"{x:.4f}" if 0.01 <= abs(x) < 1000 or x == 0 else f"{x:.3e}"


def table5_markdown(result: dict, kinds=("ad", "vad")) -> str:
    """Table 5 layout: Noise Level | Latent Similarity AD | VAD | State Similarity AD | VAD."""
    kinds = [k for k in kinds if k in result]
    if not kinds:
        raise ValueError(f"result holds none of the kinds {kinds}")
    names = [k.upper() for k in kinds]
    rows = ["| Noise Level | " + " | ".join(f"Latent Similarity {n}" for n in names) + " | "
            + " | ".join(f"State Similarity {n}" for n in names) + " |",
            "|" + "---|" * (1 + 2 * len(kinds))]
    for i, level in enumerate(result["levels"]):
        cells = [sci(result[k]["latent"][i]) for k in kinds] + [sci(result[k]["state"][i]) for k in kinds]
        rows.append(f"| {level:g} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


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


def exact_fraction(model, z: torch.Tensor, obs: torch.Tensor) -> float:
    """Fraction of rows whose decoding z (B, n_z), thresholded at 0.5, equals obs (B, *obs_shape)."""
    return float(decodes_exactly(model, z, obs).float().mean())


def embedding_cost(models: dict, observations, batch_sizes=(1, 10, 100, 1000, 10000), candidates=None,
                   repeats=None, seed: int = 0) -> dict:
    """Table 4 (appendix B.1.1): seconds to embed a batch of B observations, in one run.

    observations (N, *obs_shape) (e.g. held-out test observations); each batch is a seeded
    sample of B of them (with replacement if B > N). Encoder models (AE, E2C) time one
    no-grad forward pass `model.embed`; decoder-only models (AD, VAD) time the inference
    search `inference.embed_search` on all B observations (model.embed would search each
    distinct observation once, which makes big batches look free), with
    candidates[B] candidates (default BATCH_CANDIDATES) and the search's other defaults.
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
    threads = use_fastest_threads()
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
                search = lambda: embed_search(model, obs, n_candidates=candidates[b], seed=seed)  # noqa: E731
                t, (z, _, _) = median_time(search, n, warm_up=b <= 100)
            else:
                t, z = median_time(lambda: model.embed(obs), max(n, 20))
            seconds.append(t)
            accuracy.append(exact_fraction(model, z, obs))
        result[kind] = {"seconds": seconds, "accuracy": accuracy}
    result["threads"], result["total_seconds"] = threads, time.perf_counter() - begin
    return result


def table4_markdown(result: dict, encoder: str = "ae") -> str:
    """Table 4 layout: one row per model with the seconds per batch at each batch size, then
    the candidates, accuracy and the time ratio to the encoder model for decoder-only rows."""
    sizes = result["batch_sizes"]
    kinds = [k for k in result if isinstance(result[k], dict) and "seconds" in result[k]]
    rows = ["| Method | " + " | ".join(f"B = {b}" for b in sizes) + " |", "|" + "---|" * (1 + len(sizes))]
    for kind in kinds:
        r, name = result[kind], kind.upper()
        label = f"Decoder-only ({name})" if kind in ("ad", "vad") else f"Encoder-decoder ({name})"
        rows.append(f"| {label} time [s] | " + " | ".join(sci(t) for t in r["seconds"]) + " |")
        if kind in ("ad", "vad"):
            rows.append(f"| {name} candidates | " + " | ".join(str(c) for c in result["candidates"]) + " |")
            if encoder in result:
                ratios = [t / e for t, e in zip(r["seconds"], result[encoder]["seconds"])]
                rows.append(f"| {name} / {encoder.upper()} time | " + " | ".join(f"{x:,.0f}x" for x in ratios) + " |")
        rows.append(f"| {name} accuracy | " + " | ".join(f"{a:.3f}" for a in r["accuracy"]) + " |")
    return "\n".join(rows)
