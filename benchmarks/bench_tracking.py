"""Benchmark: tracking accuracy on aliased starts for the four pretrained models, and what
limits it.

Run `python benchmarks/bench_tracking.py`. First the tracker's speed, in one run for the default
LatentTracker and for the full search (64 candidates, 40 Adam steps per update) it replaced:
tracking all 500 test trajectories for 20 steps in one batch (target <= 30 s on 2 cores), a
batch-1 update (target <= 10 ms: a 100 Hz control loop), and the accuracy each reaches (the
aliased-start score below and the 1-step error with history). Then, for every held-out trajectory (recipe_data's
test set) that starts in an aliased state, each model's tracker sees x_0 and 3 actions with
their observations, then predicts x_4; the score is the fraction predicted exactly (mask
thresholded at 0.5). Target: VAD >= 0.9, AE well below. Also prints the time tracking took,
and four references on the same trajectories:
- the Bayes filter with the world's true dynamics (aliasing.history_oracle_hits);
- the same filter in a world without edges, where a block moves by u wherever it is and
  looks as it would clipped to the grid: a model z' = z + u with a perfect decoder, whose
  candidates are scored on the whole window as LatentTracker scores them (the true world's
  edges stop blocks, which no linear latent dynamics can do);
- each decoder-only model told the true state s_3 (evaluate.true_state_hits);
- each model's one-step prediction from every unaliased test observation, where nothing
  needs disambiguating.
"""
import time

import numpy as np
import torch

import tvad_mini as tv
from tvad_mini.aliasing import aliased_in_world, history_oracle_hits
from tvad_mini.envs.moving_block import MovingBlock
from tvad_mini.evaluate import history_errors, tracking_hits, true_state_hits, unaliased_exactness
from tvad_mini.recipes import recipe_data
from tvad_mini.tables import NAMES
from tvad_mini.tracking import LatentTracker


class EdgelessBlock(MovingBlock):
    """The moving block without edges: states move by the applied action unclipped and are
    seen as the block clipped to the grid would be."""

    def step(self, states, actions):
        return np.asarray(states) + self.applied_actions(actions).astype(np.int64)

    def observe(self, states):
        return super().observe(np.clip(np.asarray(states), 0, self.state_high))


TRACKERS = {"default": {}, "full search": {"n_candidates": 64, "start_tol": 0.0, "update_steps": 40,
                                           "update_tol": 0.0}}


def track_all(model, test, options: dict) -> float:
    """Seconds to track every test trajectory for all its steps, in one batch."""
    start = time.perf_counter()
    tracker = LatentTracker(model, **options)
    tracker.reset(test.obs[:, 0])
    for t in range(test.horizon):
        tracker.update(test.actions[:, t], test.obs[:, t + 1])
    return time.perf_counter() - start


def batch1_update(model, test, options: dict, repeats: int = 3) -> float:
    """Median seconds of one update of a single trajectory, over its 20 steps, `repeats` times."""
    times = []
    for _ in range(repeats):
        tracker = LatentTracker(model, **options)
        tracker.reset(test.obs[:1, 0])
        for t in range(test.horizon):
            start = time.perf_counter()
            tracker.update(test.actions[:1, t], test.obs[:1, t + 1])
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def speed(env, test) -> None:
    for kind in ["vad", "ad"]:
        model = tv.pretrained("moving_block", kind)
        for name, options in TRACKERS.items():
            seconds, update = track_all(model, test, options), batch1_update(model, test, options)
            hits = tracking_hits(env, model, test, tracker=tv.TrackerConfig(**options))[0].mean()
            history = history_errors(model, test, horizons=(1,), tracker=tv.TrackerConfig(**options))[1]
            print(f"{NAMES[kind]:>10} {name:>11}: 500 x 20 steps in {seconds:5.1f} s (target <= 30 s), batch-1 update "
                  f"{1e3 * update:5.1f} ms (target <= 10 ms); aliased-start accuracy {hits:.3f}, 1-step error with "
                  f"history {1e3 * history:.2f}e-3")


def main() -> None:
    print(f"torch threads: {torch.get_num_threads()}")
    train, test = recipe_data("moving_block")
    env = tv.make_env("moving_block")
    speed(env, test)
    index = np.flatnonzero(aliased_in_world(env, test.obs[:, 0]))
    print(f"{len(index)} of {test.n_traj} test trajectories start in an aliased state")
    for kind in ["vad", "ad", "ae", "e2c"]:
        model = tv.pretrained("moving_block", kind)
        start = time.perf_counter()
        hits, _ = tracking_hits(env, model, test, n_actions=3)
        line = f"{NAMES[kind]:>10}: tracking accuracy {hits.mean():.3f}  ({time.perf_counter() - start:5.2f} s)"
        if model.decoder_only:
            line += f"; told the true state {np.nanmean(true_state_hits(model, train, test, index)):.3f}"
        print(line + f"; one step from unaliased x_t {unaliased_exactness(env, model, test):.3f}")
    print(f"true-dynamics filter: {history_oracle_hits(env, test, index).mean():.3f}")
    print(f"filter in the world without edges: {history_oracle_hits(EdgelessBlock(), test, index).mean():.3f}")


if __name__ == "__main__":
    main()
