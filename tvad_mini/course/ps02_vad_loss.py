"""Problem set 02, the VAD loss: the predicted Gaussian, the consistency KL, the four loss terms.

Each check compares a student's function with the library's reference and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np
import torch
from torch.distributions import MultivariateNormal, kl_divergence

from ..envs import make_env
from ..models import make_model
from ..models.dynamics import LinearDynamics
from ..models.loss import bce, standard_normal_kl
from .grading import check_against_reference, describe_difference


def _random_gaussians(rng: np.random.Generator, batch: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Means (batch, n) and full SPD covariances (batch, n, n), float64."""
    mean = torch.as_tensor(rng.standard_normal((batch, n)))
    root = torch.as_tensor(rng.standard_normal((batch, n, n)))
    return mean, root @ root.transpose(-1, -2) + 0.1 * torch.eye(n, dtype=torch.float64)


def _dynamics(A: torch.Tensor, B: torch.Tensor) -> LinearDynamics:
    dynamics = LinearDynamics(A.shape[0], B.shape[1]).double()
    with torch.no_grad():
        dynamics.A.copy_(A)
        dynamics.B.copy_(B)
    return dynamics


def reference_predicted_gaussian(A, B, mean, var, u):
    """q_hat = N(A mean + B u, A diag(var) A^T): (b, n), (b, n, n)."""
    with torch.no_grad():
        return _dynamics(A, B).propagate(mean, torch.diag_embed(var), u)


def check_predicted_gaussian(predicted_gaussian, n_cases: int = 8, seed: int = 0) -> None:
    """predicted_gaussian(A, B, mean, var, u) -> (mean_hat, cov_hat) of the latent one step on."""
    rng = np.random.default_rng(seed)
    cases = []
    for n, m in [(2, 2)] * (n_cases - 2) + [(3, 2), (2, 1)]:
        cases.append((torch.as_tensor(rng.standard_normal((n, n))), torch.as_tensor(rng.standard_normal((n, m))),
                      torch.as_tensor(rng.standard_normal((5, n))), torch.as_tensor(rng.uniform(0.01, 2, (5, n))),
                      torch.as_tensor(rng.standard_normal((5, m)))))

    def difference(got, want):
        if not isinstance(got, tuple) or len(got) != 2:
            return "return a tuple (mean_hat, cov_hat)"
        for label, g, w in zip(("mean_hat", "cov_hat"), got, want):
            problem = describe_difference(g, w)
            if problem:
                return f"{label}: {problem}"
        return None

    check_against_reference(predicted_gaussian, reference_predicted_gaussian, cases, "predicted_gaussian",
                            hint="the mean moves like a latent, A mean + B u; the covariance is A Sigma A^T "
                                 "with Sigma = diag(var), and u adds no variance.", difference=difference)


def check_gaussian_kl(gaussian_kl, seed: int = 0) -> None:
    """gaussian_kl(mean_p, cov_p, mean_q, cov_q) -> KL(p || q) per row, against torch.distributions."""
    rng = np.random.default_rng(seed)
    cases = [(*_random_gaussians(rng, 6, n), *_random_gaussians(rng, 6, n)) for n in (2, 2, 3, 1)]
    p_equals_q = _random_gaussians(rng, 4, 2)
    cases.append((*p_equals_q, *p_equals_q))
    check_against_reference(
        gaussian_kl, lambda mp, cp, mq, cq: kl_divergence(MultivariateNormal(mp, cp), MultivariateNormal(mq, cq)),
        cases, "gaussian_kl",
        hint="KL(p||q) = 0.5 [tr(Sq^-1 Sp) + (mq - mp)^T Sq^-1 (mq - mp) - n + log det Sq - log det Sp], one value per row.")


def reference_vad_terms(decoder, A, B, batch: dict) -> dict:
    """The four VAD loss terms with the given reparameterisation noise (see problem set 02)."""
    with torch.no_grad():
        std_t = torch.exp(0.5 * batch["log_var_t"])
        z_t = batch["mean_t"] + std_t * batch["eps_t"]                                 # (M, b, n)
        z_hat = (batch["mean_t"] + std_t * batch["eps_hat"]) @ A.T + batch["u"] @ B.T  # A (mu + s eps) + B u
        q_hat = _dynamics(A, B).gaussian(batch["mean_t"], torch.diag_embed(std_t ** 2), batch["u"])
        q_next = MultivariateNormal(batch["mean_next"], torch.diag_embed(torch.exp(batch["log_var_next"])))
        return {"rec": bce(decoder(z_t), batch["x_t"], 2).mean(),
                "pred": bce(decoder(z_hat), batch["x_next"], 2).mean(),
                "cons": kl_divergence(q_hat, q_next).mean(),
                "reg": (standard_normal_kl(batch["mean_t"], batch["log_var_t"])
                        + standard_normal_kl(batch["mean_next"], batch["log_var_next"])).mean()}


def random_vad_batch(rng: np.random.Generator, b: int = 6, n_samples: int = 3) -> dict:
    """Inputs of vad_loss_terms: moving-block observations, actions, codebook Gaussians and noise."""
    env = make_env("moving_block")
    states = env.sample_states(b, rng)
    u = env.sample_actions(b, rng)
    t = lambda a: torch.as_tensor(a, dtype=torch.float64)   # noqa: E731
    return {"x_t": t(env.observe(states)), "x_next": t(env.observe(env.step(states, u))), "u": t(u),
            "mean_t": t(rng.standard_normal((b, 2))), "log_var_t": t(rng.uniform(-4, 0, (b, 2))),
            "mean_next": t(rng.standard_normal((b, 2))), "log_var_next": t(rng.uniform(-4, 0, (b, 2))),
            "eps_t": t(rng.standard_normal((n_samples, b, 2))), "eps_hat": t(rng.standard_normal((n_samples, b, 2)))}


def check_vad_loss_terms(vad_loss_terms, seed: int = 0) -> None:
    """vad_loss_terms(decoder, A, B, batch) -> {"rec", "pred", "cons", "reg"} scalars."""
    rng = np.random.default_rng(seed)
    decoder = make_model("vad", make_env("moving_block")).decoder.double()
    cases = [(decoder, torch.as_tensor(np.eye(2) + 0.2 * rng.standard_normal((2, 2))),
              torch.as_tensor(rng.standard_normal((2, 2))), random_vad_batch(rng)) for _ in range(4)]

    def difference(got, want):
        if not isinstance(got, dict) or set(got) != set(want):
            return f"return a dict with the keys {sorted(want)}"
        for term in ("rec", "pred", "cons", "reg"):
            problem = describe_difference(got[term], want[term], rtol=1e-4)
            if problem:
                return f"the term {term!r} is off: {problem}"
        return None

    check_against_reference(vad_loss_terms, reference_vad_terms, cases, "vad_loss_terms",
                            hint="average every term over the batch (and the M samples); BCE sums over pixels.",
                            difference=difference)
