"""The training loss of appendices A.1 / B.1: L = a_rec L_rec + a_pred L_pred + a_cons L_cons + a_reg L_reg.

rec, pred: BCE (negative Bernoulli log-likelihood, summed over pixels) of the decoded
latent against x_t and x_{t+1..t+k}; M reparameterised samples for the variational models.
cons: KL(q_hat_{t+1} || q_{t+1}) (variational) or the MSE of A z_t + B u_t to z_{t+1}.
reg: KL(q || N(0, I)) (variational) or the L2 norm of z, for both t and t+1.
Every term is averaged over the batch (and the samples and rollout steps).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch.distributions import Independent, MultivariateNormal, Normal, kl_divergence

TERMS = ("rec", "pred", "cons", "reg")


def bce(logits: torch.Tensor, target: torch.Tensor, obs_ndim: int) -> torch.Tensor:
    """Per-item BCE summed over the last obs_ndim axes; target broadcasts over leading axes."""
    loss = F.binary_cross_entropy_with_logits(logits, target.expand_as(logits), reduction="none")
    return loss.flatten(start_dim=loss.ndim - obs_ndim).sum(-1)


def diag_gaussian(mean: torch.Tensor, log_var: torch.Tensor) -> MultivariateNormal:
    """N(mean, diag(exp(log_var))) as a MultivariateNormal, batch shape mean.shape[:-1]."""
    return MultivariateNormal(mean, scale_tril=torch.diag_embed(torch.exp(0.5 * log_var)))


def standard_normal_kl(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, diag exp(log_var)) || N(0, I)), (...,)."""
    q = Independent(Normal(mean, torch.exp(0.5 * log_var)), 1)
    prior = Independent(Normal(torch.zeros_like(mean), torch.ones_like(mean)), 1)
    return kl_divergence(q, prior)


def loss_terms(model, obs: torch.Tensor, actions: torch.Tensor, index: torch.Tensor, n_samples: int = 1) -> dict:
    """The four loss terms on a batch of windows of k transitions.

    obs (B, k+1, *obs_shape) x_t..x_{t+k}; actions (B, k, n_u) u_t..u_{t+k-1};
    index (B, k+1) codebook entries of those states. Returns {term: scalar tensor}.
    """
    mean, log_var = model.posterior(obs[:, :2], index[:, :2])   # (B, 2, n_z) each
    if model.variational:
        return variational_terms(model, obs, actions, mean, log_var, n_samples)
    return deterministic_terms(model, obs, actions, mean)


def deterministic_terms(model, obs, actions, z) -> dict:
    """AE/AD: z (B, 2, n_z) the latents of x_t and x_{t+1}."""
    nd = len(model.obs_shape)
    z_t, z_next = z[:, 0], z[:, 1]
    predicted, z_hat = [], z_t
    for j in range(actions.shape[1]):
        z_hat = model.dynamics(z_hat, actions[:, j])
        predicted.append(z_hat)
    predicted = torch.stack(predicted, dim=1)                    # (B, k, n_z)
    return {"rec": bce(model.decoder(z_t), obs[:, 0], nd).mean(),
            "pred": bce(model.decoder(predicted), obs[:, 1:], nd).mean(),
            "cons": F.mse_loss(predicted[:, 0], z_next),
            "reg": (z_t.norm(dim=-1) + z_next.norm(dim=-1)).mean()}


def variational_terms(model, obs, actions, mean, log_var, n_samples: int) -> dict:
    """E2C/VAD: q_t = N(mean[:, 0], diag exp(log_var[:, 0])), likewise q_{t+1};
    q_hat_{t+j} propagated by (A, B) as N(A mu + B u, A Sigma A^T)."""
    nd = len(model.obs_shape)
    q_t = diag_gaussian(mean[:, 0], log_var[:, 0])
    q_next = diag_gaussian(mean[:, 1], log_var[:, 1])
    mu, cov, q_hats = mean[:, 0], q_t.covariance_matrix, []
    for j in range(actions.shape[1]):
        q_hats.append(model.dynamics.gaussian(mu, cov, actions[:, j]))
        mu, cov = model.dynamics.propagate(mu, cov, actions[:, j])
    z_t = q_t.rsample((n_samples,))                                           # (M, B, n_z)
    z_hat = torch.stack([q.rsample((n_samples,)) for q in q_hats], dim=2)      # (M, B, k, n_z)
    return {"rec": bce(model.decoder(z_t), obs[:, 0], nd).mean(),
            "pred": bce(model.decoder(z_hat), obs[:, 1:], nd).mean(),
            "cons": kl_divergence(q_hats[0], q_next).mean(),
            "reg": (standard_normal_kl(mean[:, 0], log_var[:, 0]) + standard_normal_kl(mean[:, 1], log_var[:, 1])).mean()}
