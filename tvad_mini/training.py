"""Train a latent dynamics model on trajectories with Adam: `train(model, data, ...)`.

Each step draws a minibatch of windows (trajectory n, start t) of `rollout_steps`
transitions from all N * (T + 1 - k) windows, without any per-sample Python loop.
The codebook of AD/VAD (one entry per training state n * (T + 1) + t) has its own
learning rate in its own optimiser parameter group. With `rollout_codebook` only each
trajectory's first entry is free and the others are rolled out from it by the model's (A, B)
(models.codebook.RolloutCodebook), so the chart moves with every action; `start_search_rounds`
then first runs that many rounds of `start_search_steps` steps, each followed by a search over
the starts for a placement the trajectories share (models.start_search); `tangent_rounds`
follows the steps with that many rounds of a tangent-checked alignment of the starts, each
followed by the steps again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from tqdm.auto import tqdm

from .data import Trajectories
from .models.codebook import RolloutCodebook
from .models.latent_models import LatentModel
from .models.loss import TERMS, loss_terms
from .models.start_search import align_starts, search_starts, tangent_align
from .settings import Settings, count, flag, positive, real


@dataclass(frozen=True)
class TrainConfig(Settings):
    """The optimiser and the loss weights of one training run."""

    steps: int = count(1000)                          # optimiser steps
    batch_size: int | None = count(1024, optional=True)   # windows per step; None for full batch
    lr: float = positive(1e-3)                        # decoder, encoder and (A, B)
    cosine: bool = flag(True)                         # anneal both learning rates to 0 along a cosine
    codebook_lr: float = positive(1e-2)               # codebook entries (AD/VAD)
    w_rec: float = real(1.0, minimum=0.0)
    w_pred: float = real(1.0, minimum=0.0)
    w_cons: float = real(1.0, minimum=0.0)
    w_reg: float = real(1e-3, minimum=0.0)
    w_inv: float = real(0.0, minimum=0.0)            # inverse dynamics (models.loss.inverse_dynamics)
    n_samples: int = count(1)                         # M reparameterised samples (E2C/VAD)
    rollout_steps: int = count(1)                     # k: prediction loss on k-step rollouts of (A, B)
    rollout_codebook: bool = flag(False)              # AD/VAD: entries rolled out from per-trajectory starts
    start_search_rounds: int = count(0, minimum=0)    # with rollout_codebook: rounds of steps + start search
    start_search_steps: int = count(500)              # steps of each such round (constant lr), before `steps`
    align_starts: bool = flag(False)                  # each round ends aligning the starts by distinctive matches
    tangent_rounds: int = count(0, minimum=0)         # after the steps: rounds of a tangent-checked alignment + the steps


def check_data(model: LatentModel, data: Trajectories, rollout_steps: int) -> None:
    if not isinstance(data, Trajectories):
        raise ValueError(f"data must be a tvad_mini Trajectories, got {type(data).__name__}")
    if tuple(data.obs.shape[2:]) != model.obs_shape or data.actions.shape[2] != model.action_dim:
        raise ValueError(f"data has obs {data.obs.shape[2:]} and actions of width {data.actions.shape[2]}; "
                         f"the model expects obs {model.obs_shape} and actions of width {model.action_dim}")
    if data.n_traj < 1:
        raise ValueError("data must hold at least one trajectory")
    if rollout_steps > data.horizon:
        raise ValueError(f"rollout_steps={rollout_steps} exceeds the trajectories' horizon {data.horizon}")
    if not (np.isfinite(data.obs).all() and np.isfinite(data.actions).all()):
        raise ValueError("data.obs and data.actions must be finite")


def windows(n_traj: int, horizon: int, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """All (trajectory, start time) pairs of k-transition windows: two (N * (T + 1 - k),) int64."""
    n, t = torch.meshgrid(torch.arange(n_traj), torch.arange(horizon + 1 - k), indexing="ij")
    return n.reshape(-1), t.reshape(-1)


def optimizer_for(model: LatentModel, config: TrainConfig) -> torch.optim.Adam:
    """Adam with the codebook (if any) in its own parameter group at codebook_lr."""
    codebook = list(model.codebook.parameters()) if model.decoder_only else []
    ids = {id(p) for p in codebook}
    groups = [{"params": [p for p in model.parameters() if id(p) not in ids], "lr": config.lr}]
    if codebook:
        groups.append({"params": codebook, "lr": config.codebook_lr})
    return torch.optim.Adam(groups)


def check_finite(terms: dict, step: int) -> None:
    """FloatingPointError naming the first NaN/inf loss term and the step."""
    for name, value in terms.items():
        if not torch.isfinite(value):
            raise FloatingPointError(f"loss term {name!r} is {value.item()} at step {step}")


def train(model: LatentModel, data: Trajectories, seed: int = 0, progress: bool = True,
          config: TrainConfig | None = None, **overrides) -> dict:
    """Fit `model` to `data` (N trajectories of T steps) in place.

    config: a TrainConfig (default TrainConfig()), with `overrides` (its field names)
    replacing some fields. The same model, data and seed give identical weights.
    Returns the history {"loss", "rec", "pred", "cons", "reg" (and "inv" where w_inv > 0): list
    of floats, one per step, start_search_rounds * start_search_steps + (1 + tangent_rounds) *
    steps in all}, also kept as `model.history` (saved with the model).
    """
    cfg = (config or TrainConfig()).replace(**overrides)
    check_data(model, data, cfg.rollout_steps)
    if cfg.rollout_codebook and not model.decoder_only:
        raise ValueError(f"rollout_codebook is for the decoder-only models (ad, vad), not {model.kind}: "
                         "an encoder has no codebook")
    if cfg.start_search_rounds and not cfg.rollout_codebook:
        raise ValueError("start_search_rounds needs rollout_codebook=True: the search moves each trajectory's start")
    if cfg.align_starts and not cfg.start_search_rounds:
        raise ValueError("align_starts needs start_search_rounds >= 1: the alignment ends each round of the start search")
    if cfg.tangent_rounds and not cfg.rollout_codebook:
        raise ValueError("tangent_rounds needs rollout_codebook=True: the alignment moves each trajectory's start")
    obs = torch.as_tensor(data.obs, dtype=torch.float32)                     # (N, T+1, *obs_shape)
    actions = torch.as_tensor(data.actions, dtype=torch.float32)             # (N, T, n_u)
    terms_used = (*TERMS, "inv") if cfg.w_inv > 0 else TERMS
    history = {name: [] for name in ("loss", *terms_used)}
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        if model.decoder_only and not same_obs(model, obs):
            model.attach_training_data(obs, actions)
        if cfg.rollout_codebook:
            model.codebook = RolloutCodebook(model.codebook, actions, model.dynamics)
        try:
            for _ in range(cfg.start_search_rounds):
                fit(model, data, obs, actions, cfg.replace(steps=cfg.start_search_steps, cosine=False), progress, history)
                search_starts(model, model.codebook)
                if cfg.align_starts:       # after the search: a search right after it reverts it (issue 32's notes)
                    align_starts(model, model.codebook)
            fit(model, data, obs, actions, cfg, progress, history)
            for _ in range(cfg.tangent_rounds):     # the decoder's tangents, once it has learned; no search after it
                tangent_align(model, model.codebook)
                fit(model, data, obs, actions, cfg, progress, history)
        finally:
            if cfg.rollout_codebook:
                model.codebook = model.codebook.entries()
    model.eval()
    model.history = history
    return history


def fit(model: LatentModel, data: Trajectories, obs: torch.Tensor, actions: torch.Tensor, cfg: TrainConfig,
        progress: bool, history: dict) -> None:
    """The optimiser loop of `train`: cfg.steps Adam steps on minibatches of windows, each
    step's weighted loss and terms appended to `history` (its keys: "loss" and the terms)."""
    k = cfg.rollout_steps
    n_all, t_all = windows(data.n_traj, data.horizon, k)
    batch = len(n_all) if cfg.batch_size is None else min(cfg.batch_size, len(n_all))
    per_epoch = math.ceil(len(n_all) / batch)
    terms_used = [name for name in history if name != "loss"]
    weights = {name: getattr(cfg, f"w_{name}") for name in terms_used}
    optimizer = optimizer_for(model, cfg)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, cfg.steps) if cfg.cosine else None
    model.train()
    # one bar update a second: a faster bar floods a notebook kernel's output channel while it trains
    for step in tqdm(range(cfg.steps), disable=not progress, desc=f"train {model.kind}", mininterval=1.0):
        if step % per_epoch == 0:
            order = torch.randperm(len(n_all))
        pick = order[(step % per_epoch) * batch:(step % per_epoch + 1) * batch]
        n, t = n_all[pick, None], t_all[pick, None] + torch.arange(k + 1)   # (b, 1), (b, k+1)
        terms = loss_terms(model, obs[n, t], actions[n, t[:, :-1]], n * (data.horizon + 1) + t, cfg.n_samples,
                           inverse=cfg.w_inv > 0)
        check_finite(terms, step)
        loss = sum(weights[name] * terms[name] for name in terms_used)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if schedule is not None:
            schedule.step()
        history["loss"].append(loss.item())
        for name in terms_used:
            history[name].append(terms[name].item())


def same_obs(model: LatentModel, obs: torch.Tensor) -> bool:
    """True when the model's codebook already indexes exactly these training observations."""
    flat = obs.reshape(-1, *model.obs_shape)
    return model.train_obs is not None and model.train_obs.shape == flat.shape and torch.equal(model.train_obs, flat)
