"""Globally linear latent dynamics z' = A z + B u, and its action on Gaussians.

A Gaussian q_t = N(mu, Sigma) maps to q_hat_{t+1} = N(A mu + B u, A Sigma A^T)
(paper section 4.1); u enters as a known input, so it adds no variance.
"""
from __future__ import annotations

import torch
from torch import nn
from torch.distributions import MultivariateNormal

COV_JITTER = 1e-6  # added to the diagonal of A Sigma A^T so it stays positive definite


class LinearDynamics(nn.Module):
    """A (n_z, n_z) starts at the identity, B (n_z, n_u) small and random.

    With `column_norms` (n_u,), B's columns have those norms and only their directions are
    learned (`B_direction`): no action's move can shrink to nothing, however little the
    observation shows of it, and the latent's scale is fixed by the actions.
    """

    def __init__(self, latent_dim: int, action_dim: int, b_scale: float = 0.1, column_norms=None):
        super().__init__()
        self.A = nn.Parameter(torch.eye(latent_dim))
        start = b_scale * torch.randn(latent_dim, action_dim)
        if column_norms is None:
            self.B = nn.Parameter(start)
        else:
            self.B_direction = nn.Parameter(start)
            self.register_buffer("column_norms", torch.as_tensor(column_norms, dtype=torch.float32).reshape(action_dim))

    @property
    def B(self) -> torch.Tensor:
        """(n_z, n_u): the parameter itself, or its directions scaled to column_norms."""
        if "B_direction" in self._parameters:
            return self.B_direction / self.B_direction.norm(dim=0) * self.column_norms
        if "B" not in self._parameters:           # while __init__ registers it
            raise AttributeError("B")
        return self._parameters["B"]

    def forward(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """z (..., n_z), u (..., n_u) -> A z + B u (..., n_z)."""
        return z @ self.A.T + u @ self.B.T

    def rollout(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """z (..., n_z), actions (..., h, n_u) -> the latents after 1..h steps, (..., h, n_z)."""
        out = []
        for j in range(actions.shape[-2]):
            z = self(z, actions[..., j, :])
            out.append(z)
        return torch.stack(out, dim=-2)

    def propagate(self, mean: torch.Tensor, cov: torch.Tensor, u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """mean (..., n_z), cov (..., n_z, n_z), u (..., n_u) -> (A mean + B u, A cov A^T)."""
        return self(mean, u), self.A @ cov @ self.A.T

    def gaussian(self, mean: torch.Tensor, cov: torch.Tensor, u: torch.Tensor) -> MultivariateNormal:
        """q_hat_{t+1} = N(A mean + B u, A cov A^T) as a batched MultivariateNormal."""
        mean, cov = self.propagate(mean, cov, u)
        eye = torch.eye(cov.shape[-1], dtype=cov.dtype)
        return MultivariateNormal(mean, covariance_matrix=cov + COV_JITTER * eye, validate_args=False)

    def rollback(self, z: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """The latent one step earlier: z_t = A^{-1} (z_{t+1} - B u_t); (..., n_z), (..., n_u)."""
        rhs = (z - u @ self.B.T).unsqueeze(-1)
        return torch.linalg.solve(self.A, rhs).squeeze(-1)
