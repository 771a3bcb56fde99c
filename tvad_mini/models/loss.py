"""The training loss of appendices A.1 / B.1: L = a_rec L_rec + a_pred L_pred + a_cons L_cons + a_reg L_reg.

rec, pred: BCE (negative Bernoulli log-likelihood, summed over pixels) of the decoded
latent against x_t and x_{t+1..t+k}; M reparameterised samples for the variational models.
cons: KL(q_hat_{t+1} || q_{t+1}) (variational) or the MSE of A z_t + B u_t to z_{t+1}.
reg: KL(q || N(0, I)) (variational) or the L2 norm of z, for both t and t+1.
inv: the action read back from the latent's move, B^+ (z_{t+1} - A z_t) with the latents'
means, against u_t, squared in units of the action box's half-width (not in the paper). The
latent must move with every action, even where the observation does not change; cons alone
is met by a B column of zero.
Every term is averaged over the batch (and the samples and rollout steps).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

TERMS = ("rec", "pred", "cons", "reg")      # the paper's; "inv" is added where it is weighted


def bce(logits: torch.Tensor, target: torch.Tensor, obs_ndim: int) -> torch.Tensor:
    """Per-item BCE summed over the last obs_ndim axes; target broadcasts over leading axes."""
    loss = F.binary_cross_entropy_with_logits(logits, target.expand_as(logits), reduction="none")
    return loss.flatten(start_dim=loss.ndim - obs_ndim).sum(-1)


def standard_normal_kl(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, diag exp(log_var)) || N(0, I)) = 0.5 sum(var + mean^2 - 1 - log_var), (...,)."""
    return 0.5 * (torch.exp(log_var) + mean.square() - 1.0 - log_var).sum(-1)


def propagated_diag_kl(A: torch.Tensor, mean_hat: torch.Tensor, log_var: torch.Tensor,
                       mean_q: torch.Tensor, log_var_q: torch.Tensor) -> torch.Tensor:
    """KL(N(mean_hat, A diag(var) A^T) || N(mean_q, diag(var_q))) in closed form, (...,).

    = 0.5 [tr(Sq^-1 A S A^T) + (mq - m)^T Sq^-1 (mq - m) - n + log det Sq - log det(A S A^T)],
    with tr(Sq^-1 A S A^T) = sum_ij A_ij^2 var_j / var_q,i and
    log det(A S A^T) = 2 log |det A| + sum log var. A (n, n); the rest (..., n).
    """
    inv_var_q = torch.exp(-log_var_q)
    trace = (torch.exp(log_var) @ A.square().T * inv_var_q).sum(-1)
    mahalanobis = ((mean_q - mean_hat).square() * inv_var_q).sum(-1)
    log_det_ratio = log_var_q.sum(-1) - log_var.sum(-1) - 2.0 * torch.linalg.slogdet(A)[1]
    return 0.5 * (trace + mahalanobis - A.shape[-1] + log_det_ratio)


def loss_terms(model, obs: torch.Tensor, actions: torch.Tensor, index: torch.Tensor, n_samples: int = 1,
               inverse: bool = False) -> dict:
    """The four loss terms (TERMS) on a batch of windows of k transitions, and "inv" with `inverse`.

    obs (B, k+1, *obs_shape) x_t..x_{t+k}; actions (B, k, n_u) u_t..u_{t+k-1};
    index (B, k+1) codebook entries of those states. Returns {term: scalar tensor}.
    """
    mean, log_var = model.posterior(obs[:, :2], index[:, :2])   # (B, 2, n_z) each
    terms = (variational_terms(model, obs, actions, mean, log_var, n_samples) if model.variational
             else deterministic_terms(model, obs, actions, mean))
    if inverse:
        terms["inv"] = inverse_dynamics(model, mean[:, 0], mean[:, 1], actions[:, 0])
    return terms


def inverse_dynamics(model, z_t: torch.Tensor, z_next: torch.Tensor, u_t: torch.Tensor) -> torch.Tensor:
    """Mean squared error of B^+ (z_{t+1} - A z_t) to u_t (B, n_u), per action dimension in
    units of the action box's half-width; z_t, z_next (B, n_z)."""
    half_width = torch.as_tensor((model.action_high - model.action_low) / 2, dtype=torch.float32)
    read = (z_next - z_t @ model.A.T) @ torch.linalg.pinv(model.B).T
    return ((read - u_t) / half_width).square().sum(-1).mean()


def deterministic_terms(model, obs, actions, z) -> dict:
    """AE/AD: z (B, 2, n_z) the latents of x_t and x_{t+1}."""
    nd = len(model.obs_shape)
    z_t, z_next = z[:, 0], z[:, 1]
    predicted = model.dynamics.rollout(z_t, actions)             # (B, k, n_z)
    return {"rec": bce(model.decoder(z_t), obs[:, 0], nd).mean(),
            "pred": bce(model.decoder(predicted), obs[:, 1:], nd).mean(),
            "cons": F.mse_loss(predicted[:, 0], z_next),
            "reg": (z_t.norm(dim=-1) + z_next.norm(dim=-1)).mean()}


def variational_terms(model, obs, actions, mean, log_var, n_samples: int) -> dict:
    """E2C/VAD: q_t = N(mean[:, 0], diag exp(log_var[:, 0])), likewise q_{t+1};
    q_hat_{t+j} = N(A^j mu + sum_i A^(j-1-i) B u_i, A^j Sigma A^jT), propagated by (A, B).

    Closed-form KLs, and q_hat_{t+j} sampled as its mean plus A^j (std * eps): A^j Sigma^(1/2)
    is a square root of its covariance, so this is the same distribution as sampling
    MultivariateNormal(mean, A^j Sigma A^jT) (tests check both against torch.distributions).
    """
    nd, k = len(model.obs_shape), actions.shape[1]
    A = model.dynamics.A
    mu_t, std_t = mean[:, 0], torch.exp(0.5 * log_var[:, 0])
    means = model.dynamics.rollout(mu_t, actions)                             # (B, k, n_z)
    powers = [A]
    for _ in range(k - 1):
        powers.append(A @ powers[-1])
    powers = torch.stack(powers)                                              # (k, n_z, n_z): A^1..A^k
    eps = torch.randn(n_samples, len(mu_t), k + 1, mu_t.shape[-1])            # (M, B, k+1, n_z)
    noise = std_t[:, None] * eps[:, :, 1:]                                    # (M, B, k, n_z)
    z_t = mu_t + std_t * eps[:, :, 0]                                         # (M, B, n_z)
    z_hat = means + (powers @ noise.unsqueeze(-1)).squeeze(-1)                # (M, B, k, n_z)
    return {"rec": bce(model.decoder(z_t), obs[:, 0], nd).mean(),
            "pred": bce(model.decoder(z_hat), obs[:, 1:], nd).mean(),
            "cons": propagated_diag_kl(A, means[:, 0], log_var[:, 0], mean[:, 1], log_var[:, 1]).mean(),
            "reg": (standard_normal_kl(mean[:, 0], log_var[:, 0]) + standard_normal_kl(mean[:, 1], log_var[:, 1])).mean()}
