"""Benchmark: the ideal controllers' bounds (tvad_mini.ideal) on the rod worlds.

Run `python benchmarks/bench_bounds.py`. Prints, per rod world (plain and collar, both sensors),
the time of the three bounds (the oracle, the perfect encoder and the perfect filter, each acting
on the member nearest the goal) for 100 random starts of Table 2's 20 steps (target <= 30 s for
the three on 2 CPU cores), and what each reached.
"""
import time

import tvad_mini as tv
from tvad_mini.protocols import rod


def main() -> None:
    for handle in ("plain", "collar"):
        for sensor in ("bubbles", "gelslim"):
            env = tv.make_env("rod", sensor=sensor, handle=handle)
            start, reached = time.perf_counter(), {}
            for knows in ("state", "observation", "history"):
                reached[knows] = rod.reached(rod.ideal_trials(env, knows, n_trials=100))
            seconds = time.perf_counter() - start
            print(f"{handle:6s} rod, {sensor:7s}: the three bounds for 100 starts in {seconds:.1f} s (target <= 30 s); "
                  "within 5 mm: " + ", ".join(f"{knows} {value:.0%}" for knows, value in reached.items()))


if __name__ == "__main__":
    main()
