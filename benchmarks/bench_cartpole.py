"""Benchmark: the tactile cartpole's physics and the cost of a learned low level.

Run `python benchmarks/bench_cartpole.py`. Prints the physics' steps per second on one core
without a model (target >= 500; one step is 225 substeps of 4 ms), for the oracle and for no
correction, and the wall time of 20 trials of at most 200 steps with each cached seed-0 rod
model of one sensor as the low level (the rows of `reproduce cartpole`).
"""
import sys
import time

import tvad_mini as tv


def physics() -> None:
    env = tv.make_env("cartpole")
    for controller in ("oracle", "none"):
        start = time.perf_counter()
        result = tv.cartpole_trials(env, controller, n_trials=10, max_steps=200, seed=0)
        seconds = time.perf_counter() - start
        print(f"{controller}: {result.steps.sum()} steps in {seconds:.2f} s = "
              f"{result.steps.sum() / seconds:.0f} steps per second (target >= 500)")


def models(sensor: str) -> None:
    env = tv.make_env("cartpole", sensor=sensor)
    for kind in ("ae", "e2c", "ad", "vad"):
        model = tv.pretrained(f"rod_{sensor}", kind)
        start = time.perf_counter()
        result = tv.cartpole_trials(env, model, n_trials=20, max_steps=200, seed=0)
        seconds = time.perf_counter() - start
        print(f"{sensor} {kind}: 20 trials, {result.steps.sum()} steps survived in all, {seconds:.1f} s "
              f"({seconds / max(result.steps.max(), 1) * 1e3:.0f} ms per batched step)")


if __name__ == "__main__":
    physics()
    models(sys.argv[1] if len(sys.argv) > 1 else "bubbles")
