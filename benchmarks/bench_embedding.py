"""Benchmark: embedding cost, encoder against inference search (paper Table 4).

Run `python benchmarks/bench_embedding.py` (uses the cached pretrained moving-block models).
Prints Table 4 measured on held-out test observations in one run, then the batch-1
search latency with 32 and 64 candidates and its ratio to one AE encoder forward pass.
Targets on 2 CPU cores: batch-1 search <= 40 ms and <= 200x the encoder.
"""
import torch

import tvad_mini as tv
from tvad_mini.analysis import embedding_cost, median_time, table4_markdown
from tvad_mini.inference import embed_search


def main() -> None:
    models = {kind: tv.pretrained("moving_block", kind) for kind in ("ae", "ad", "vad")}
    _, test = tv.recipe_data("moving_block")
    observations = test.obs.reshape(-1, *models["ae"].obs_shape)
    result = embedding_cost(models, observations)
    print(table4_markdown(result))
    print(f"torch threads: {result['threads']}; table took {result['total_seconds']:.0f} s")

    obs = torch.as_tensor(observations[:1])
    with torch.no_grad():
        encoder, _ = median_time(lambda: models["ae"].embed(obs), 200)
    for kind in ("ad", "vad"):
        for n_candidates in (32, 64):
            search, _ = median_time(lambda: embed_search(models[kind], obs, n_candidates=n_candidates), 20)
            print(f"embed {kind:>3} batch 1, {n_candidates} candidates: {1e3 * search:6.1f} ms (target <= 40 ms), "
                  f"{search / encoder:,.0f}x the AE encoder's {1e6 * encoder:.0f} us (target <= 200x)")


if __name__ == "__main__":
    main()
