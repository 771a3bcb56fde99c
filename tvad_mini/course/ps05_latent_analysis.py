"""Problem set 05, latent analysis: noisy starts, neighbour preservation, timing fairly.

Each check compares a student's function with the library's reference and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np
import torch

from ..analysis import median_time as reference_median_time
from ..analysis import neighbour_preservation as reference_neighbour_preservation
from .grading import check_against_reference


def check_noise_start(noise_start, seed: int = 0) -> None:
    """noise_start(codebook, z_gth, level, eps) -> z_gth + level * (per-dimension std of the codebook) * eps."""
    rng = np.random.default_rng(seed)
    cases = []
    for level in (0.0, 0.02, 0.5):
        codebook = torch.as_tensor(rng.standard_normal((200, 2)) * [3.0, 0.5])
        cases.append((codebook, codebook[:7], level, torch.as_tensor(rng.standard_normal((7, 2)))))
    check_against_reference(noise_start, lambda c, z, level, eps: z + level * c.std(0) * eps, cases,
                            "noise_start", hint="the noise is proportional to the latent dispersion: scale "
                            "each dimension by that dimension's std over the codebook (codebook.std(0)).")


def check_neighbour_preservation(neighbour_preservation, seed: int = 0) -> None:
    """neighbour_preservation(states, latents, k) on points without ties, against the library's."""
    rng = np.random.default_rng(seed)
    states = rng.uniform(0, 10, (80, 2))
    cases = [(states, states * [2.0, 0.5], 5), (states, rng.standard_normal((80, 2)), 5),
             (states, states + 0.5 * rng.standard_normal((80, 2)), 10), (states, states[::-1].copy(), 3)]
    check_against_reference(neighbour_preservation, lambda s, z, k: reference_neighbour_preservation(s, z, k, n_points=None), cases,
                            "neighbour_preservation", hint="for each point, take its k nearest OTHER points "
                            "in latent space and in state space; score |common| / k; average over points.")


def check_median_time(median_time, seed: int = 0) -> None:
    """median_time(fn, repeats, clock) -> the median of `repeats` timed calls after one untimed warm-up."""
    rng = np.random.default_rng(seed)

    def fake(durations):
        """fn, repeats and a fake clock that advances by durations[i] during fn's i-th call (0: the warm-up)."""
        state = {"now": 0.0, "calls": 0}

        def fn():
            state["now"] += durations[min(state["calls"], len(durations) - 1)]
            state["calls"] += 1

        return fn, len(durations) - 1, lambda: state["now"]

    def timed(timer):
        return lambda durations: timer(*fake(durations))

    cases = [([5.0, 1.0, 2.0, 3.0],), ([9.0, *rng.uniform(0, 1, 7)],), ([100.0, 0.1, 0.3],)]
    check_against_reference(timed(median_time), timed(lambda fn, r, clock: reference_median_time(fn, r, clock=clock)[0]),
                            cases, "median_time (on a fake clock; the argument lists each call's duration)",
                            hint="call fn() once before timing (the first call pays for warm-up), then time "
                                 "each of the `repeats` calls with clock() and return the median.")
