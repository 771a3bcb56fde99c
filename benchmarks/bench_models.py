"""Benchmark: training time of each reference recipe, and embedding latency.

Run `python benchmarks/bench_models.py`. Also prints, for AD/VAD, the fraction of codebook
entries that decode exactly to their training observation. Targets on 2 CPU cores: each model trains in
< 30 s; embedding one observation with 64 candidates takes <= 40 ms. The ratio to one
encoder forward pass (AE) is measured in the same run.
"""
import time

import torch

import tvad_mini as tv
from tvad_mini.models import make_model
from tvad_mini.models.search import SearchConfig
from tvad_mini.recipes import recipe, recipe_data
from tvad_mini.training import train


def best_time(fn, repeats: int = 20) -> float:
    """Median seconds of fn() over `repeats` calls, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return sorted(times)[repeats // 2]


@torch.no_grad()
def codebook_note(model) -> str:
    """For AD/VAD: the fraction of codebook entries whose decoded mean, thresholded at 0.5,
    equals its training observation in every pixel."""
    if not model.decoder_only:
        return ""
    exact = ((model.decode(model.codebook.mean) > 0.5) == (model.train_obs > 0.5)).flatten(1).all(1)
    return f", codebook entries decoded exactly: {exact.float().mean():.3f}"


def main() -> None:
    print(f"torch threads: {torch.get_num_threads()}")
    env = tv.make_env("moving_block")
    train_data, _ = recipe_data("moving_block")
    models = {}
    for kind in ["ae", "e2c", "ad", "vad"]:
        spec = recipe("moving_block", kind)
        models[kind] = make_model(kind, env, **spec["config"])
        start = time.perf_counter()
        train(models[kind], train_data, seed=spec["seed"], progress=False, **spec["train"])
        print(f"train {kind:>3}: {time.perf_counter() - start:6.1f} s (target < 30 s)" + codebook_note(models[kind]))
    obs = torch.as_tensor(train_data.obs[:1, 0])
    with torch.no_grad():
        encoder = best_time(lambda: models["ae"].embed(obs), repeats=200)
    for kind in ["ad", "vad"]:
        search = best_time(lambda: models[kind].search(obs, SearchConfig(n_candidates=64)))
        print(f"embed {kind:>3} batch 1, 64 candidates: {1e3 * search:6.1f} ms (target <= 40 ms), "
              f"{search / encoder:,.0f} x the AE encoder's {1e6 * encoder:.0f} us")


if __name__ == "__main__":
    main()
