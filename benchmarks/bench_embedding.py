"""Benchmark: embedding cost, encoder against inference search (paper Table 4).

Run `python benchmarks/bench_embedding.py` (uses the cached pretrained moving-block models).
Prints Table 4 measured on held-out test observations in one run, then the batch-1
search latency with the full search (SearchConfig()), 32 candidates, and the early-stopping
EMBED_SEARCH that model.embed uses,
each with its ratio to one AE encoder forward pass and the accuracy it reaches.
Targets on 2 CPU cores: batch-1 search <= 40 ms and <= 200x the encoder.
"""
import torch

import tvad_mini as tv
from tvad_mini import tables
from tvad_mini.analysis import embedding_cost, median_time
from tvad_mini.evaluate import exact_fraction
from tvad_mini.models.search import EMBED_SEARCH, SearchConfig


def main() -> None:
    models = {kind: tv.pretrained("moving_block", kind) for kind in ("ae", "ad", "vad")}
    _, test = tv.recipe_data("moving_block")
    observations = test.obs.reshape(-1, *models["ae"].obs_shape)
    result = embedding_cost(models, observations)
    print(tables.table4(result))
    print(f"torch threads: {result['threads']}; table took {result['total_seconds']:.0f} s")

    obs = torch.as_tensor(observations[:1])
    with torch.no_grad():
        encoder, _ = median_time(lambda: models["ae"].embed(obs), 200)
    held_out = torch.as_tensor(observations[::37][:200])          # 200 held-out observations, one at a time
    settings = {"full": SearchConfig(), "32 candidates": SearchConfig(n_candidates=32), f"embed {EMBED_SEARCH}": EMBED_SEARCH}
    for kind in ("ad", "vad"):
        for name, config in settings.items():
            search, _ = median_time(lambda: models[kind].search(obs, config), 30)
            z = torch.cat([models[kind].search(x[None], config)[0] for x in held_out])
            print(f"embed {kind:>3} batch 1, {name}: {1e3 * search:5.1f} ms (target <= 40 ms), "
                  f"{search / encoder:,.0f}x the AE encoder's {1e6 * encoder:.0f} us (target <= 200x), "
                  f"exact on {exact_fraction(models[kind], z, held_out):.3f} of 200 held-out observations")


if __name__ == "__main__":
    main()
