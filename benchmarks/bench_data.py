"""Data and aliasing analysis timings: collect 500 trajectories of 20 steps, the encoder floor.

Run: python benchmarks/bench_data.py   (prints the median of several repeats)
"""
import time

import numpy as np

import tvad_mini as tv
from tvad_mini import aliasing


def median_time(fn, repeats: int = 7) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main():
    env = tv.make_env("moving_block")
    data = tv.collect(env, 500, 20, seed=0)
    print(f"collect 500 x 20 steps:          {1e3 * median_time(lambda: tv.collect(env, 500, 20, seed=0)):8.1f} ms")
    print(f"aliasing classes of 162 states:  {1e3 * median_time(lambda: aliasing.aliasing_classes(env.observe(env.all_states()))):8.1f} ms")
    print(f"encoder floor, history 1..5:     {1e3 * median_time(lambda: aliasing.encoder_floor_curve(data), 3):8.1f} ms")


if __name__ == "__main__":
    main()
