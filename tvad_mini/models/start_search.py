"""A search over the starts of a rollout codebook for a placement the trajectories share.

With a RolloutCodebook each training trajectory is a rigid path in the latent, fixed by its
start. Along a direction the imprint does not show, nothing in the reconstruction says where a
path belongs, so gradient training leaves the trajectories on several shifted copies of the
pose space, and the decoder learns each copy where it lies. The search moves each start to one of a few candidates: its own, and those that put
one of its entries on the latent of one of the `K_NEAR` training observations nearest to it
(L2, from other trajectories). A candidate is scored by its whole trajectory's reconstruction
(BCE, nats) plus `DENSITY_WEIGHT` times the sum over its entries of the mean distance to their
`K_DENSITY` nearest latents of other trajectories: among equally good copies the shared one wins.
It joins many trajectories but not every copy (issue 32's notes measure it on the rod worlds).

The alignment then places all starts at once: each distinctive observation (seen from few
places) is matched to its `K_MATCH` nearest distinctive observations of other trajectories, and
the starts are the least-squares solution that puts matched entries on one latent, each start
held to its own place with weight `ALIGN_PRIOR`. Run after a search, not before it: a search
scores by a decoder fitted to the old placement, and so reverts an alignment made just before.

The tangent alignment uses the same matches, but counts each one only along the action
dimensions where the trained decoder's tangents at its two entries both change the imprint and
point alike, and reweighs them robustly: where the imprint does not tell two places apart (the
two sides of the rod's collar), a move often does.
"""
from __future__ import annotations

import torch

from .codebook import RolloutCodebook
from .loss import bce

K_NEAR = 3              # candidates per entry: its nearest observations of other trajectories
K_DENSITY = 5           # a candidate entry's density: mean distance to its nearest other latents
DENSITY_WEIGHT = 5.0    # nats of reconstruction per unit of that distance, summed over a trajectory
CHUNK = 16              # trajectories scored at once (memory: CHUNK * candidates * (T+1) * C floats)


def powers(A: torch.Tensor, t1: int) -> torch.Tensor:
    """A^0 ... A^(t1-1), in A's dtype: (t1, n_z, n_z)."""
    stacked = [torch.eye(A.shape[0], dtype=A.dtype)]
    for _ in range(t1 - 1):
        stacked.append(A @ stacked[-1])
    return torch.stack(stacked)


def drift_of(model, starts: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """Each trajectory's rollout of its actions from a zero start, so that its latents are
    z_{n,t} = A^t c_n + drift_{n,t}: (N, T+1, n_z)."""
    return torch.cat([torch.zeros(starts.shape[0], 1, starts.shape[1]),
                      model.dynamics.rollout(torch.zeros_like(starts), actions)], 1)


@torch.no_grad()
def search_starts(model, codebook: RolloutCodebook) -> int:
    """Move each start of `codebook` (the model's, in training form) to its best candidate in
    place; returns how many starts moved. Deterministic; no gradients."""
    starts, actions, obs = codebook.start, codebook.actions, codebook.obs
    n, t1, nd = starts.shape[0], actions.shape[1] + 1, len(model.obs_shape)
    traj = torch.arange(n).repeat_interleave(t1)                              # (C,) trajectory of each entry
    flat = obs.reshape(n * t1, -1)
    gaps = torch.cdist(flat, flat)
    gaps[traj[:, None] == traj[None, :]] = float("inf")
    near = gaps.topk(K_NEAR, largest=False).indices                         # (C, K)
    del gaps
    P, drift = powers(model.dynamics.A, t1), drift_of(model, starts, actions)
    latents = torch.einsum("tij,nj->nti", P, starts) + drift                # (N, T+1, n_z)
    every = latents.reshape(n * t1, -1)
    goal = every[near].reshape(n, t1, K_NEAR, -1) - drift[:, :, None]        # A^t c = target - drift
    candidates = torch.linalg.solve(P[None, :, None], goal.unsqueeze(-1)).squeeze(-1)   # (N, T+1, K, n_z)
    candidates = torch.cat([starts[:, None], candidates.reshape(n, t1 * K_NEAR, -1)], 1)  # (N, M, n_z)
    best = starts.clone()
    for s in range(0, n, CHUNK):
        c = candidates[s:s + CHUNK]                                           # (b, M, n_z)
        paths = torch.einsum("tij,bmj->bmti", P, c) + drift[s:s + CHUNK, None]   # (b, M, T+1, n_z)
        rec = bce(model.decoder(paths), obs.reshape(n, t1, *model.obs_shape)[s:s + CHUNK, None], nd).sum(-1)
        dist = torch.cdist(paths.reshape(-1, paths.shape[-1]), every).reshape(*paths.shape[:3], -1)
        own = traj[None, :] == torch.arange(s, s + len(c))[:, None]           # (b, C)
        dist = dist.masked_fill(own[:, None, None, :], float("inf"))
        density = dist.topk(K_DENSITY, largest=False).values.mean(-1).sum(-1)   # (b, M)
        pick = (rec + DENSITY_WEIGHT * density).argmin(1)
        best[s:s + CHUNK] = c[torch.arange(len(c)), pick]
    moved = int((best != starts).any(1).sum())
    starts.copy_(best)
    return moved


K_SPREAD = 10           # an entry's spread: distance to its K_SPREAD-th nearest observation of other trajectories
DISTINCT_QUANTILE = 0.25  # entries with a spread above this quantile are distinctive (seen from few places)
K_MATCH = 3             # matches per distinctive entry: its nearest distinctive observations of other trajectories
ALIGN_PRIOR = 0.01      # weight of each start's own place in the alignment's least squares
CAUCHY = 2.385          # a robust alignment's Cauchy scale, in median absolute residuals of its first solve


@torch.no_grad()
def distinctive_matches(obs: torch.Tensor, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """align_starts' matches among the observations (C, *obs) of n trajectories (entry
    n * (T+1) + t): each distinctive entry i with each of its K_MATCH nearest distinctive entries
    j of other trajectories, as two index tensors (M,)."""
    t1 = obs.shape[0] // n
    traj = torch.arange(n).repeat_interleave(t1)
    flat = obs.reshape(n * t1, -1)
    gaps = torch.cdist(flat, flat)
    gaps[traj[:, None] == traj[None, :]] = float("inf")
    spread = gaps.topk(K_SPREAD, largest=False).values[:, -1]
    distinct = torch.nonzero(spread > spread.quantile(DISTINCT_QUANTILE)).squeeze(1)
    near = gaps[distinct][:, distinct].topk(K_MATCH, largest=False).indices           # (D, K)
    return distinct.repeat_interleave(K_MATCH), distinct[near.reshape(-1)]


@torch.no_grad()
def place_starts(model, codebook: RolloutCodebook, i: torch.Tensor, j: torch.Tensor,
                 use: torch.Tensor | None = None, robust_rounds: int = 0) -> float:
    """Move the starts of `codebook` in place to the least-squares placement (a pose graph) that
    puts each matched pair of entries i[m], j[m] (indices n * (T+1) + t, (M,) each) on one latent,
    each start held to its own place with weight ALIGN_PRIOR.

    By default a match's residual is measured in the latent. With `use` (M, n_u) bool, the
    action dimensions along which each match counts, or with robust_rounds > 0, it is measured
    in B's coordinates instead (B^+ z, each times its column's norm; the latent directions no
    action moves always count), and so is each start's hold on its place: then a match that
    counts only along u_k moves the starts only along u_k (exactly where A = I).
    robust_rounds rounds of iteratively reweighted least squares follow the first solve: along
    each action dimension, each match weighs 1 / (1 + (r / s)^2) for its residual r there, with
    s = CAUCHY times the median |r| of the first solve (scale-free), so that the matches the
    others contradict lose their pull; each dimension's weights keep their sum, so that the
    starts' hold on their places does not gain.
    Returns the mean distance a start moved."""
    starts, actions = codebook.start, codebook.actions
    n, t1, nz = starts.shape[0], actions.shape[1] + 1, starts.shape[1]
    traj, time = torch.arange(n).repeat_interleave(t1), torch.arange(t1).repeat(n)
    P, drift = powers(model.dynamics.A.double(), t1), drift_of(model, starts, actions).reshape(n * t1, nz).double()
    # residual of a match: P[t_i] c[n_i] + drift_i - P[t_j] c[n_j] - drift_j; normal equations by blocks
    Pi, Pj, goal = P[time[i]], P[time[j]], drift[j] - drift[i]
    B = model.B.detach().double()
    along = torch.linalg.pinv(B) * B.norm(dim=0)[:, None]                      # (n_u, n_z) B's coordinates
    unmoved = torch.eye(nz, dtype=torch.float64) - B @ torch.linalg.pinv(B)
    by_action = use is not None or robust_rounds > 0
    weight = torch.ones(len(i), B.shape[1], dtype=torch.float64) if use is None else use.double()
    hold = along.T @ along + unmoved if by_action else torch.eye(nz, dtype=torch.float64)
    old, scale = starts.double(), None
    for solved in range(robust_rounds + 1):
        W = along.T @ (weight[:, :, None] * along) + unmoved if by_action else hold.expand(len(i), nz, nz)
        H = torch.zeros(n, n, nz, nz, dtype=torch.float64)
        for a, Pa, sa in ((traj[i], Pi, 1.0), (traj[j], Pj, -1.0)):
            for b, Pb, sb in ((traj[i], Pi, 1.0), (traj[j], Pj, -1.0)):
                H.index_put_((a, b), sa * sb * Pa.transpose(1, 2) @ W @ Pb, accumulate=True)
        g = torch.zeros(n, nz, dtype=torch.float64)
        g.index_add_(0, traj[i], (Pi.transpose(1, 2) @ W @ goal[..., None]).squeeze(-1))
        g.index_add_(0, traj[j], -(Pj.transpose(1, 2) @ W @ goal[..., None]).squeeze(-1))
        H = H.permute(0, 2, 1, 3).reshape(n * nz, n * nz) + ALIGN_PRIOR * torch.block_diag(*[hold] * n)
        placed = torch.linalg.solve(H, (g + ALIGN_PRIOR * old @ hold.T).reshape(-1)).reshape(n, nz)
        if solved == robust_rounds:          # the last solve: no weights to set
            break
        residual = ((Pi @ placed[traj[i], :, None] - Pj @ placed[traj[j], :, None]).squeeze(-1) - goal) @ along.T
        if scale is None:          # fixed by the first solve: later ones fit the kept matches ever closer
            scale = CAUCHY * torch.stack([r[u].abs().median() if u.any() else r.new_ones(())
                                          for r, u in zip(residual.T, (weight > 0).T)]).clamp_min(1e-12)   # (n_u,)
        weight = (weight > 0) / (1.0 + (residual / scale) ** 2)
        weight = weight * (weight > 0).sum(0) / weight.sum(0).clamp_min(1e-300)
    starts.copy_(placed.float())
    return float((placed - old).norm(dim=1).mean())


@torch.no_grad()
def align_starts(model, codebook: RolloutCodebook) -> float:
    """Move the starts of `codebook` in place so that matched entries share their latent:
    place_starts over distinctive_matches of its observations. Returns the mean distance a
    start moved. Deterministic; no gradients."""
    return place_starts(model, codebook, *distinctive_matches(codebook.obs, codebook.start.shape[0]))


TANGENT_STEP = 0.5      # a tangent's central difference: this many standard deviations of the training actions
TANGENT_COS = 0.5       # two entries' tangents along a dimension agree above this cosine
SENSITIVE = 0.5         # an entry sees a dimension where its tangent's norm passes this share of the 90th percentile
ROBUST_ROUNDS = 5       # tangent_align's rounds of reweighting


@torch.no_grad()
def tangent_agreement(model, codebook: RolloutCodebook, i: torch.Tensor, j: torch.Tensor) -> torch.Tensor:
    """(M, n_u) bool: for each match i[m], j[m] and action dimension k, whether the decoder's
    tangents along u_k at the two entries' latents both pass SENSITIVE times the 90th percentile
    of the entries' tangent norms along u_k (the imprint changes there) and point alike (cosine
    above TANGENT_COS). Where an imprint does not tell two places apart, a move tells them apart
    when it changes their imprints differently (the two sides of a collar)."""
    latents, width = codebook.mean, codebook.actions.reshape(-1, codebook.actions.shape[-1]).std(0)
    agree = []
    for k in range(width.shape[0]):
        step = TANGENT_STEP * width[k] * model.B[:, k]
        tangent = (model.decode(latents + step) - model.decode(latents - step)).flatten(1)     # (C, D)
        norm = tangent.norm(dim=1)
        cos = (tangent[i] * tangent[j]).sum(1) / (norm[i] * norm[j]).clamp_min(1e-12)
        sees = norm > SENSITIVE * norm.quantile(0.9)
        agree.append(sees[i] & sees[j] & (cos > TANGENT_COS))
    return torch.stack(agree, dim=1)


@torch.no_grad()
def tangent_align(model, codebook: RolloutCodebook) -> float:
    """Move the starts of `codebook` in place by distinctive_matches, each counted only along the
    action dimensions where the two entries' decoder tangents agree (tangent_agreement), with
    ROBUST_ROUNDS rounds of reweighting (place_starts). Returns the mean distance a start moved.
    Deterministic; no gradients."""
    i, j = distinctive_matches(codebook.obs, codebook.start.shape[0])
    return place_starts(model, codebook, i, j, use=tangent_agreement(model, codebook, i, j),
                        robust_rounds=ROBUST_ROUNDS)
