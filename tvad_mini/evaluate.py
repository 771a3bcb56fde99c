"""Reconstruction and k-step prediction errors of a model (paper Table 1, right half), how
well a tracker disambiguates aliased starts, and how right the model is from the true state.

The error metric is the per-pixel MSE of decoded probabilities against the true observations,
the same as tvad_mini.aliasing.encoder_floor, so the two can be compared.
"""
from __future__ import annotations

import numpy as np
import torch

from .aliasing import aliased_in_world
from .data import Trajectories
from .models.latent_models import LatentModel
from .tracking import TRACKER, LatentTracker, TrackerConfig
from .training import same_obs

HORIZONS = (1, 5, 10)            # the k-step prediction errors of the paper's tables


@torch.no_grad()
def prediction_errors(model: LatentModel, test_data: Trajectories, horizons=HORIZONS) -> dict:
    """{"reconstruction": MSE of decode(embed(x_t)) to x_t over all test observations,
    h: MSE of the h-step prediction decode(A^h z_t + ...) to x_{t+h} over every start t
    with t + h <= T}, z_t = model.embed(x_t): the latent from x_t alone."""
    obs, actions = trajectory_tensors(model, test_data, horizons)
    n, t1 = obs.shape[:2]
    z = model.embed(obs.reshape(n * t1, *model.obs_shape)).reshape(n, t1, -1)
    return {"reconstruction": mse(model, z, obs), **rollout_errors(model, z, obs, actions, horizons)}


@torch.no_grad()
def history_errors(model: LatentModel, test_data: Trajectories, horizons=HORIZONS,
                   tracker: TrackerConfig = TRACKER) -> dict:
    """{h: MSE of the h-step prediction to x_{t+h} from the tracker's latent z_t} over every
    start t with t + h <= T: z_t is causal, from x_0..x_t and u_0..u_{t-1} (LatentTracker,
    all test trajectories at once, configured by `tracker`). For AE/E2C the tracker's latent
    is the encoder's, so these equal prediction_errors."""
    obs, actions = trajectory_tensors(model, test_data, horizons)
    tracking = LatentTracker(model, tracker)
    z = [tracking.reset(obs[:, 0])]
    for t in range(obs.shape[1] - 1 - min(horizons)):
        z.append(tracking.update(actions[:, t], obs[:, t + 1]))
    return rollout_errors(model, torch.stack(z, dim=1), obs, actions, horizons)


def trajectory_tensors(model: LatentModel, test_data: Trajectories, horizons) -> tuple[torch.Tensor, torch.Tensor]:
    """obs (N, T+1, *obs_shape) and actions (N, T, n_u) as float32 tensors; ValueError for a
    horizon outside 1..T."""
    if not isinstance(test_data, Trajectories):
        raise ValueError(f"test_data must be a tvad_mini Trajectories, got {type(test_data).__name__}")
    if tuple(test_data.obs.shape[2:]) != model.obs_shape or test_data.actions.shape[2] != model.action_dim:
        raise ValueError(f"test_data has observations {tuple(test_data.obs.shape[2:])} and actions of width "
                         f"{test_data.actions.shape[2]}, but the {model.kind} model was made for observations "
                         f"{model.obs_shape} and actions of width {model.action_dim} (world {model.world.name!r}, "
                         f"{model.world.settings})")
    horizon = test_data.horizon
    if min(horizons) < 1 or max(horizons) > horizon:
        raise ValueError(f"horizons must be in 1..{horizon} (the test horizon), got {list(horizons)}")
    return (torch.as_tensor(test_data.obs, dtype=torch.float32), torch.as_tensor(test_data.actions, dtype=torch.float32))


def rollout_errors(model: LatentModel, z: torch.Tensor, obs: torch.Tensor, actions: torch.Tensor, horizons) -> dict:
    """{h: MSE of decode(z_t rolled h steps) to x_{t+h}} for latents z (N, >= T+1-min(h), n_z)
    at t = 0.., over every start t with t + h <= T."""
    errors, t1 = {}, obs.shape[1]
    for h in horizons:
        starts = t1 - h                                                   # t = 0 .. T - h
        steps = torch.arange(starts)[:, None] + torch.arange(h)           # (starts, h)
        z_h = model.dynamics.rollout(z[:, :starts], actions[:, steps])[..., -1, :]
        errors[h] = mse(model, z_h, obs[:, h:])
    return errors


@torch.no_grad()
def decodes_exactly(model: LatentModel, z: torch.Tensor, target) -> torch.Tensor:
    """(B,) bool: decode(z) for z (B, n_z), thresholded at 0.5, equals target (B, *obs_shape)
    (thresholded likewise) in every pixel."""
    return ((model.decode(z) > 0.5) == (torch.as_tensor(target) > 0.5)).flatten(1).all(1)


def mse(model: LatentModel, z: torch.Tensor, target: torch.Tensor) -> float:
    """Per-pixel MSE of decode(z) (..., n_z) against target (..., *obs_shape)."""
    probs = model.decode(z.reshape(-1, z.shape[-1]))
    return float(torch.mean((probs - target.reshape(probs.shape)) ** 2))


@torch.no_grad()
def tracking_hits(env, model: LatentModel, test_data: Trajectories, n_actions: int = 3,
                  tracker: TrackerConfig = TRACKER) -> tuple[np.ndarray, np.ndarray]:
    """Track every test trajectory whose start is aliased in the discrete world `env` for
    `n_actions` actions, then predict.

    tracker.reset(x_0), tracker.update(u_t, x_{t+1}) for t < n_actions, then the selected
    latent is rolled one step with u_{n_actions}, decoded and thresholded at 0.5. Returns
    (hit (M,) bool: the prediction equals x_{n_actions + 1} in every pixel, index (M,) int64:
    the trajectories used). All M trajectories are tracked in one batch, configured by `tracker`.
    """
    if n_actions + 1 > test_data.horizon:
        raise ValueError(f"n_actions + 1 must be <= the test horizon {test_data.horizon}, got {n_actions + 1}")
    index = np.flatnonzero(aliased_in_world(env, test_data.obs[:, 0]))
    obs = torch.as_tensor(test_data.obs[index], dtype=torch.float32)
    actions = torch.as_tensor(test_data.actions[index], dtype=torch.float32)
    tracking = LatentTracker(model, tracker)
    z = tracking.reset(obs[:, 0])
    for t in range(n_actions):
        z = tracking.update(actions[:, t], obs[:, t + 1])
    hit = decodes_exactly(model, model.dynamics(z, actions[:, n_actions]), obs[:, n_actions + 1])
    return hit.numpy(), index


@torch.no_grad()
def true_state_hits(model: LatentModel, train_data: Trajectories, test_data: Trajectories, index,
                    n_actions: int = 3) -> np.ndarray:
    """How right a decoder-only model is when told the hidden state (discrete worlds).

    For test trajectory n in `index`, every codebook entry whose training state equals the
    true s_{n_actions} (one per visit of that state in train_data, which must be the model's
    training data) is rolled one step with u_{n_actions}, decoded and thresholded at 0.5.
    Returns (len(index),) float64: the fraction of those entries whose prediction equals
    x_{n_actions + 1} in every pixel, NaN where the state never occurs in train_data. It is
    what a tracker that finds the right state, but not which of its latents, can expect.
    """
    if not model.decoder_only:
        raise ValueError(f"true_state_hits needs a decoder-only model (ad, vad), got {model.kind!r}")
    if not same_obs(model, torch.as_tensor(train_data.obs, dtype=torch.float32)):
        raise ValueError("train_data must be the trajectories the model was trained on (its codebook indexes them)")
    if n_actions + 1 > test_data.horizon:
        raise ValueError(f"n_actions + 1 must be <= the test horizon {test_data.horizon}, got {n_actions + 1}")
    index = np.asarray(index, dtype=np.int64)
    states = train_data.states.reshape(-1, train_data.states.shape[-1])                  # (C, ds), entry order
    rows, entries = np.nonzero(np.all(states[None] == test_data.states[index, n_actions][:, None], axis=2))
    z = model.codebook.mean.detach()[torch.as_tensor(entries)]
    u = torch.as_tensor(test_data.actions[index[rows], n_actions], dtype=torch.float32)
    right = decodes_exactly(model, model.dynamics(z, u), test_data.obs[index[rows], n_actions + 1]).numpy()
    counts = np.bincount(rows, minlength=len(index))
    return np.where(counts > 0, np.bincount(rows, weights=right, minlength=len(index)) / np.maximum(counts, 1), np.nan)


def exact_fraction(model: LatentModel, z: torch.Tensor, obs) -> float:
    """Fraction of rows whose decoding z (B, n_z), thresholded at 0.5, equals obs (B, *obs_shape)."""
    return float(decodes_exactly(model, z, obs).float().mean())


@torch.no_grad()
def unaliased_exactness(env, model: LatentModel, test_data: Trajectories) -> float:
    """Where nothing is aliased, is the model right? Over the test transitions (x_t, u_t,
    x_{t+1}) whose x_t no other state of the discrete world `env` shares: the fraction whose
    one-step prediction decode(A embed(x_t) + B u_t), thresholded at 0.5, equals x_{t+1}."""
    obs = test_data.obs[:, :-1].reshape(-1, *model.obs_shape)
    keep = ~aliased_in_world(env, obs)
    u = torch.as_tensor(test_data.actions.reshape(-1, model.action_dim)[keep], dtype=torch.float32)
    predicted = model.dynamics(model.embed(obs[keep]), u)
    return exact_fraction(model, predicted, test_data.obs[:, 1:].reshape(-1, *model.obs_shape)[keep])
