"""Benchmark: the rod world's renderers, model training and batch-1 embedding.

Run `python benchmarks/bench_rod.py [--train]`. Prints the batched numpy renderer's time for
10,000 imprints per sensor (target <= 0.3 s on 2 CPU cores) against pymunk's per-pixel point
queries, the VAD and AD batch-1 embedding latency (target <= 40 ms) with the cached seed-0
models, and with --train the training time of every model of both rod recipes (target <= 90 s
each; trains without caching).
"""
import sys
import time

import torch

import tvad_mini as tv
from tvad_mini.analysis import median_time
from tvad_mini.recipes import recipe
from tvad_mini.training import TrainConfig

SENSORS, KINDS = ("bubbles", "gelslim"), ("ae", "e2c", "ad", "vad")


def renderers() -> None:
    for sensor in SENSORS:
        env = tv.make_env("rod", sensor=sensor)
        states = env.sample_states(10_000, 0)
        fast, _ = median_time(lambda: env.observe(states), 5)
        start = time.perf_counter()
        env.reference_penetration(states[:200])
        slow = (time.perf_counter() - start) / 200 * 10_000
        print(f"{sensor}: 10,000 imprints in {fast:.3f} s with numpy (target <= 0.3 s); "
              f"pymunk point queries would take {slow:.1f} s")


def embedding() -> None:
    for sensor in SENSORS:
        env = tv.make_env("rod", sensor=sensor)
        obs = torch.as_tensor(env.observe(env.sample_states(1, 5)))
        for kind in ("ad", "vad"):
            model = tv.pretrained(f"rod_{sensor}", kind)
            seconds, _ = median_time(lambda: model.embed(obs), 30)
            print(f"{sensor} {kind}: batch-1 embed {1e3 * seconds:.1f} ms (target <= 40 ms)")


def training() -> None:
    for sensor in SENSORS:
        task = f"rod_{sensor}"
        env, (data, _) = tv.recipe_env(task), tv.recipe_data(task)
        for kind in KINDS:
            spec = recipe(task, kind)
            model = tv.make_model(kind, env, **spec["config"])
            start = time.perf_counter()
            tv.train(model, data, seed=0, config=TrainConfig.make(**spec["train"]))
            print(f"{task} {kind}: trained in {time.perf_counter() - start:.1f} s (target <= 90 s)")


if __name__ == "__main__":
    print(f"torch threads: {torch.get_num_threads()}")
    renderers()
    embedding()
    if "--train" in sys.argv:
        training()
