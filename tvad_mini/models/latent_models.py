"""The four latent linear dynamics models of the paper (section 5.1) and `make_model`.

All share the decoder psi and the dynamics z' = A z + B u. They differ in where the latent
of a training observation comes from:
  AE   encoder, z = phi(x)                          (deterministic)
  E2C  encoder, q(z | x) = N(mu(x), diag var(x))    (variational)
  AD   codebook entry z_i per training state        (deterministic, decoder-only)
  VAD  codebook entry N(mu_i, diag var_i)           (variational, decoder-only)
"""
from __future__ import annotations

import torch
from torch import nn

from .checks import as_tensor
from .codebook import Codebook
from .decoder import Decoder
from .dynamics import LinearDynamics
from .encoder import Encoder

COMMON_DEFAULTS = {"latent_dim": None, "hidden": 128, "layers": 2, "init_seed": 0}
CODEBOOK_DEFAULTS = {"codebook_init_scale": 0.1}
VARIATIONAL_CODEBOOK_DEFAULTS = {"init_log_var": -4.0}


class LatentModel(nn.Module):
    """Base: decoder psi, dynamics (A, B), input checks, decode and save."""

    kind: str
    variational: bool
    decoder_only: bool

    def __init__(self, obs_shape: tuple[int, ...], action_dim: int, env_name: str, config: dict):
        super().__init__()
        self.obs_shape, self.action_dim, self.env_name = tuple(obs_shape), int(action_dim), env_name
        self.config = dict(config)
        self.latent_dim = int(config["latent_dim"])
        self.decoder = Decoder(self.latent_dim, self.obs_shape, config["hidden"], config["layers"])
        self.dynamics = LinearDynamics(self.latent_dim, self.action_dim)
        self.history: dict[str, list[float]] = {}   # training curves, set by tvad_mini.train.train

    @property
    def A(self) -> torch.Tensor:
        """(n_z, n_z) latent transition matrix."""
        return self.dynamics.A

    @property
    def B(self) -> torch.Tensor:
        """(n_z, n_u) latent input matrix."""
        return self.dynamics.B

    def check_obs(self, obs, name: str = "obs") -> torch.Tensor:
        return as_tensor(obs, name, self.obs_shape)

    def check_latent(self, z, name: str = "z") -> torch.Tensor:
        return as_tensor(z, name, (self.latent_dim,))

    def check_action(self, u, name: str = "action") -> torch.Tensor:
        return as_tensor(u, name, (self.action_dim,))

    def decode(self, z) -> torch.Tensor:
        """z (B, n_z) -> observation probabilities sigmoid(psi(z)), (B, *obs_shape)."""
        return torch.sigmoid(self.decoder(self.check_latent(z)))

    def posterior(self, obs: torch.Tensor, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Training latents of observations obs (..., *obs_shape) with codebook entries
        index (...,): mean (..., n_z) and log-variance (..., n_z) or None if deterministic."""
        raise NotImplementedError

    def embed(self, obs) -> torch.Tensor:
        """obs (B, *obs_shape) -> latent (B, n_z), without gradient."""
        raise NotImplementedError

    def save(self, path) -> None:
        """Write kind, config, env name, weights (codebook and training obs included) and history."""
        from .storage import save_model
        save_model(self, path)

    def extra_repr(self) -> str:
        return f"kind={self.kind!r}, env={self.env_name!r}, latent_dim={self.latent_dim}"


class EncoderModel(LatentModel):
    """AE and E2C: the latent of x is a forward pass of the encoder phi."""

    decoder_only = False

    def __init__(self, *args):
        super().__init__(*args)
        out_dim = 2 * self.latent_dim if self.variational else self.latent_dim
        self.encoder = Encoder(self.obs_shape, out_dim, self.config["hidden"], self.config["layers"])

    def encode(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """obs (..., *obs_shape) -> mean (..., n_z), log_var (..., n_z) or None."""
        lead = obs.shape[:obs.ndim - len(self.obs_shape)]
        out = self.encoder(obs.reshape(-1, *self.obs_shape)).reshape(*lead, -1)
        if not self.variational:
            return out, None
        mean, log_var = out.chunk(2, dim=-1)
        return mean, log_var

    def posterior(self, obs, index):
        return self.encode(obs)

    @torch.no_grad()
    def embed(self, obs) -> torch.Tensor:
        """phi(x), the mean for E2C: (B, *obs_shape) -> (B, n_z)."""
        return self.encode(self.check_obs(obs))[0]


class DecoderOnlyModel(LatentModel):
    """AD and VAD: one codebook entry per training state; embedding by inference search."""

    decoder_only = True

    def __init__(self, *args):
        super().__init__(*args)
        self.codebook: Codebook | None = None
        self.register_buffer("train_obs", None)

    def attach_training_data(self, obs: torch.Tensor, actions: torch.Tensor) -> None:
        """Start a fresh codebook for trajectories obs (N, T+1, *obs_shape), actions (N, T, n_u).

        Entry n * (T + 1) + t starts at z_n0 + sum_{s<t} B u_s: a small random start per
        trajectory rolled forward with the initial dynamics (A = I), so every trajectory's
        entries begin consistent with the actions taken.
        """
        n, t1 = obs.shape[:2]
        with torch.no_grad():
            start = self.config["codebook_init_scale"] * torch.randn(n, 1, self.latent_dim)
            moves = torch.cumsum(actions.to(torch.float32) @ self.B.T, dim=1)
            mean = start + torch.cat([torch.zeros(n, 1, self.latent_dim), moves], dim=1)
        self.codebook = Codebook(mean.reshape(n * t1, -1), self.config.get("init_log_var") if self.variational else None)
        self.train_obs = obs.reshape(n * t1, *self.obs_shape).to(torch.float32).clone()

    def attach_stored(self, mean: torch.Tensor, train_obs: torch.Tensor) -> None:
        """Make room for a saved codebook (C, n_z) and its training observations (C, *obs_shape)."""
        self.codebook = Codebook(mean, 0.0 if self.variational else None)
        self.train_obs = train_obs.clone()

    def posterior(self, obs, index):
        if self.codebook is None:
            raise RuntimeError(f"{self.kind} model has no codebook yet: train it first")
        return self.codebook(index)

    def embed(self, obs, **search) -> torch.Tensor:
        """Inference search (tvad_mini.inference.embed_search, FAST_SEARCH unless `search`
        says otherwise): (B, *obs_shape) -> (B, n_z). Identical observations are searched once
        and share the result."""
        from ..inference import FAST_SEARCH, embed_search
        obs = self.check_obs(obs)
        unique, inverse = torch.unique(obs.flatten(1), dim=0, return_inverse=True)
        return embed_search(self, unique.view(-1, *self.obs_shape), **{**FAST_SEARCH, **search})[0][inverse]


class AE(EncoderModel):
    kind, variational = "ae", False


class E2C(EncoderModel):
    kind, variational = "e2c", True


class AD(DecoderOnlyModel):
    kind, variational = "ad", False


class VAD(DecoderOnlyModel):
    kind, variational = "vad", True


MODELS = {"ae": AE, "e2c": E2C, "ad": AD, "vad": VAD}


def default_config(kind: str) -> dict:
    """The config keys a kind accepts, with their defaults."""
    if kind not in MODELS:
        raise ValueError(f"unknown model kind {kind!r}; expected one of {list(MODELS)}")
    cls = MODELS[kind]
    return {**COMMON_DEFAULTS, **(CODEBOOK_DEFAULTS if cls.decoder_only else {}),
            **(VARIATIONAL_CODEBOOK_DEFAULTS if cls.decoder_only and cls.variational else {})}


def build_model(kind: str, obs_shape: tuple[int, ...], action_dim: int, env_name: str, **config) -> LatentModel:
    """make_model without an env: the world given by its obs_shape, action_dim and name."""
    defaults = default_config(kind)
    unknown = sorted(set(config) - set(defaults))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown} for kind {kind!r}; allowed: {sorted(defaults)}")
    config = {**defaults, **config}
    if config["latent_dim"] is None:
        config["latent_dim"] = int(action_dim)
    with torch.random.fork_rng():
        torch.manual_seed(int(config["init_seed"]))
        return MODELS[kind](tuple(obs_shape), action_dim, env_name, config)


def make_model(kind: str, env, **config) -> LatentModel:
    """A fresh model of `kind` ("ae", "e2c", "ad", "vad") for world `env`.

    config: latent_dim (default env.action_dim), hidden (decoder/encoder width), layers,
    init_seed (weights are a function of it), and for AD/VAD codebook_init_scale and
    init_log_var (VAD). Unknown keys raise ValueError.
    """
    return build_model(kind, env.obs_shape, env.action_dim, env.name, **config)
