"""Benchmark: tracking accuracy on aliased starts for the four pretrained models.

Run `python benchmarks/bench_tracking.py`. For every held-out trajectory (recipe_data's
test set) that starts in an aliased state, each model's tracker sees x_0 and 3 actions with
their observations, then predicts x_4; the score is the fraction predicted exactly (mask
thresholded at 0.5). Target: VAD >= 0.9, AE well below. Also prints the time tracking took.
"""
import time

import tvad_mini as tv
from tvad_mini.aliasing import aliased_in_world
from tvad_mini.evaluate import NAMES, tracking_accuracy
from tvad_mini.pretrained import recipe_data
from tvad_mini.threads import use_fastest_threads


def main() -> None:
    print(f"torch threads: {use_fastest_threads()}")
    _, test = recipe_data("moving_block")
    n = int(aliased_in_world(tv.make_env("moving_block"), test.obs[:, 0]).sum())
    print(f"{n} of {test.n_traj} test trajectories start in an aliased state")
    for kind in ["vad", "ad", "ae", "e2c"]:
        model = tv.pretrained("moving_block", kind)
        start = time.perf_counter()
        accuracy = tracking_accuracy(model, test, n_actions=3, n_candidates=64, seed=0)
        print(f"{NAMES[kind]:>10}: tracking accuracy {accuracy:.3f}  ({time.perf_counter() - start:5.2f} s)")


if __name__ == "__main__":
    main()
