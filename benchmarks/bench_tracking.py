"""Benchmark: tracking accuracy on aliased starts for the four pretrained models, and what
limits it.

Run `python benchmarks/bench_tracking.py`. For every held-out trajectory (recipe_data's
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
from tvad_mini.evaluate import decodes_exactly, tracking_hits, true_state_hits
from tvad_mini.pretrained import recipe_data
from tvad_mini.tables import NAMES


class EdgelessBlock(MovingBlock):
    """The moving block without edges: states move by the applied action unclipped and are
    seen as the block clipped to the grid would be."""

    def step(self, states, actions):
        return np.asarray(states) + self.applied_actions(actions).astype(np.int64)

    def observe(self, states):
        return super().observe(np.clip(np.asarray(states), 0, self.state_high))


@torch.no_grad()
def unaliased_one_step(env, model, test) -> float:
    """Fraction of test transitions from an unaliased x_t whose prediction decode(A embed(x_t)
    + B u_t) > 0.5 equals x_{t+1} exactly."""
    obs = test.obs[:, :-1].reshape(-1, *model.obs_shape)
    keep = ~aliased_in_world(env, obs)
    u = torch.as_tensor(test.actions.reshape(-1, model.action_dim)[keep], dtype=torch.float32)
    predicted = model.dynamics(model.embed(obs[keep]), u)
    return float(decodes_exactly(model, predicted, test.obs[:, 1:].reshape(-1, *model.obs_shape)[keep]).float().mean())


def main() -> None:
    print(f"torch threads: {torch.get_num_threads()}")
    train, test = recipe_data("moving_block")
    env = tv.make_env("moving_block")
    index = np.flatnonzero(aliased_in_world(env, test.obs[:, 0]))
    print(f"{len(index)} of {test.n_traj} test trajectories start in an aliased state")
    for kind in ["vad", "ad", "ae", "e2c"]:
        model = tv.pretrained("moving_block", kind)
        start = time.perf_counter()
        hits, _ = tracking_hits(env, model, test, n_actions=3, seed=0)
        line = f"{NAMES[kind]:>10}: tracking accuracy {hits.mean():.3f}  ({time.perf_counter() - start:5.2f} s)"
        if model.decoder_only:
            line += f"; told the true state {np.nanmean(true_state_hits(model, train, test, index)):.3f}"
        print(line + f"; one step from unaliased x_t {unaliased_one_step(env, model, test):.3f}")
    print(f"true-dynamics filter: {history_oracle_hits(env, test, index).mean():.3f}")
    print(f"filter in the world without edges: {history_oracle_hits(EdgelessBlock(), test, index).mean():.3f}")


if __name__ == "__main__":
    main()
