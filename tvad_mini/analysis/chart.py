"""What a learned chart carries: how well each state coordinate is an affine function of the
latent a model gave its training entries, where the observation shows that coordinate and where
it does not.

A coordinate is *shown* at a state when no other state on the line through it along that
coordinate leaves the same observation (aliasing.axis_aliasing). Where no step of a trajectory
shows a coordinate, its absolute value cannot be learned from that trajectory; there the R^2 of
its step-to-step change from the latent's change says whether the chart still moves with it.
"""
from __future__ import annotations

import numpy as np

from ..aliasing import axis_aliasing
from .latents import training_latents, training_states


def affine_r2(latents, values) -> float:
    """R^2 of the least-squares affine fit of values (C,) from latents (C, n_z); nan when there
    are fewer than n_z + 2 points or the values do not vary."""
    latents, values = np.asarray(latents, dtype=np.float64), np.asarray(values, dtype=np.float64)
    if len(values) < latents.shape[1] + 2 or np.ptp(values) == 0:
        return float("nan")
    design = np.column_stack([latents, np.ones(len(latents))])
    fit, *_ = np.linalg.lstsq(design, values, rcond=None)
    residual = values - design @ fit
    return float(1.0 - residual.var() / values.var())


def shown(env, states) -> np.ndarray:
    """(C, state_dim) bool: whether the observation of each state (C, state_dim) shows each
    coordinate (no other state on the line along it looks the same)."""
    states = np.asarray(states, dtype=np.float64)
    return np.stack([~axis_aliasing(env, states, axis) for axis in range(env.state_dim)], axis=1)


def chart_measure(model, train_data, seen: np.ndarray) -> dict:
    """For each state coordinate j (keys 0 .. state_dim - 1) of the training entries of
    `train_data` (the model's training trajectories, N of T steps; `seen` (C, state_dim) is
    shown(env, their states), the same for every model of a recipe) and the latents `model`
    gave them: R^2 of s_j from z (affine) over "all" entries, over the entries whose
    observation shows j ("shown"), over the entries of the trajectories that show j at some
    step ("trajectories"), and over the other trajectories' transitions, of the change of s_j
    from the change of z ("change"); the shares of entries and trajectories that show j; and
    "B_columns", the norm of each column of B (n_u,)."""
    latents = training_latents(model, train_data)                     # (C, n_z)
    states = training_states(train_data)                               # (C, d_s)
    n, t1 = train_data.n_traj, train_data.horizon + 1
    if np.shape(seen) != states.shape:
        raise ValueError(f"seen must have the states' shape {states.shape} (shown(env, states)), got {np.shape(seen)}")
    seen_by_trajectory = seen.reshape(n, t1, -1).any(axis=1)           # (N, d_s)
    z, s = latents.reshape(n, t1, -1), states.reshape(n, t1, -1)
    dz, ds = np.diff(z, axis=1), np.diff(s, axis=1)                     # (N, T, n_z), (N, T, d_s)
    measure = {}
    for j in range(states.shape[1]):
        whole = np.repeat(seen_by_trajectory[:, j], t1)                  # (C,): the entry's trajectory shows j
        blind = ~seen_by_trajectory[:, j]
        measure[j] = {"all": affine_r2(latents, states[:, j]),
                      "shown": affine_r2(latents[seen[:, j]], states[seen[:, j], j]),
                      "trajectories": affine_r2(latents[whole], states[whole, j]),
                      "change": affine_r2(dz[blind].reshape(-1, dz.shape[-1]), ds[blind][..., j].ravel()),
                      "entries_shown": float(seen[:, j].mean()), "trajectories_shown": float(seen_by_trajectory[:, j].mean())}
    measure["B_columns"] = np.linalg.norm(model.B.detach().numpy(), axis=0).astype(float).tolist()
    return measure


def chart_metrics(measure: dict) -> dict:
    """A chart_measure as metrics of a results row: ("chart", j), the R^2 of coordinate j over
    the trajectories that show it; ("chart change", j), that of its change over the others (nan
    where every trajectory shows it); ("B column", i), the norm of B's column i."""
    coordinates = [j for j in measure if j != "B_columns"]
    return {**{("chart", j): measure[j]["trajectories"] for j in coordinates},
            **{("chart change", j): measure[j]["change"] for j in coordinates},
            **{("B column", i): norm for i, norm in enumerate(measure["B_columns"])}}
