"""The four latent linear dynamics models of the paper (section 5.1) and `make_model`.

All share the decoder psi and the dynamics z' = A z + B u. They differ in where the latent
of a training observation comes from:
  AE   encoder, z = phi(x)                          (deterministic)
  E2C  encoder, q(z | x) = N(mu(x), diag var(x))    (variational)
  AD   codebook entry z_i per training state        (deterministic, decoder-only)
  VAD  codebook entry N(mu_i, diag var_i)           (variational, decoder-only)
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..arrays import as_tensor
from .codebook import Codebook
from .config import CodebookConfig, ModelConfig, VariationalCodebookConfig, WorldSpec
from .decoder import Decoder
from .dynamics import LinearDynamics
from .encoder import Encoder
from .search import EMBED_SEARCH, SearchConfig, embed_search
from .storage import read_payload, write_payload


class LatentModel(nn.Module):
    """Base: decoder psi, dynamics (A, B), the world it was made for, input checks, decode."""

    kind: str
    variational: bool
    decoder_only: bool
    Config: type[ModelConfig] = ModelConfig

    def __init__(self, world: WorldSpec, config: ModelConfig):
        super().__init__()
        self.world, self.config = world, config
        self.obs_shape, self.action_dim, self.latent_dim = world.obs_shape, world.action_dim, config.latent_dim
        self.decoder = Decoder(self.latent_dim, self.obs_shape, config.hidden, config.layers)
        self.dynamics = LinearDynamics(self.latent_dim, self.action_dim, column_norms=None if config.action_step is None
                                       else config.action_step * 2 / (np.array(world.action_high) - np.array(world.action_low)))
        self.history: dict[str, list[float]] = {}   # training curves, set by tvad_mini.training.train

    @property
    def env_name(self) -> str:
        return self.world.name

    @property
    def action_low(self) -> np.ndarray:
        """(n_u,) low end of the world's action box."""
        return np.array(self.world.action_low)

    @property
    def action_high(self) -> np.ndarray:
        """(n_u,) high end of the world's action box."""
        return np.array(self.world.action_high)

    @property
    def A(self) -> torch.Tensor:
        """(n_z, n_z) latent transition matrix."""
        return self.dynamics.A

    @property
    def B(self) -> torch.Tensor:
        """(n_z, n_u) latent input matrix."""
        return self.dynamics.B

    def check_obs(self, obs, name: str = "obs") -> torch.Tensor:
        """A batch of observations (B, *obs_shape) with values in [0, 1] (the decoder's are
        Bernoulli probabilities: a 0/255 image is refused, not silently rescaled)."""
        obs = as_tensor(obs, name, self.obs_shape)
        if obs.min() < 0 or obs.max() > 1:
            raise ValueError(f"{name} must hold values in [0, 1], got values from {float(obs.min()):g} "
                             f"to {float(obs.max()):g}")
        return obs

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

    def payload(self) -> dict:
        """What a model file holds (models.storage): kind, world, config, weights (codebook
        included) and training history."""
        return {"kind": self.kind, "world": self.world.as_dict(), "config": self.config.as_dict(),
                "state_dict": self.state_dict(),
                "history": {name: [float(v) for v in values] for name, values in self.history.items()}}

    def save(self, path) -> None:
        """Write the model's payload to a model file, atomically."""
        write_payload(self.payload(), path)

    def extra_repr(self) -> str:
        return f"kind={self.kind!r}, env={self.env_name!r}, latent_dim={self.latent_dim}"


class EncoderModel(LatentModel):
    """AE and E2C: the latent of x is a forward pass of the encoder phi."""

    decoder_only = False

    def __init__(self, world: WorldSpec, config: ModelConfig):
        super().__init__(world, config)
        out_dim = 2 * self.latent_dim if self.variational else self.latent_dim
        self.encoder = Encoder(self.obs_shape, out_dim, config.hidden, config.layers)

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
    Config = CodebookConfig

    def __init__(self, world: WorldSpec, config: CodebookConfig):
        super().__init__(world, config)
        self.codebook: Codebook | None = None

    @property
    def train_obs(self) -> torch.Tensor | None:
        """(C, *obs_shape) the training observation of every codebook entry, None before training."""
        return None if self.codebook is None else self.codebook.obs

    def attach_training_data(self, obs: torch.Tensor, actions: torch.Tensor) -> None:
        """Start a fresh codebook for trajectories obs (N, T+1, *obs_shape), actions (N, T, n_u).

        Entry n * (T + 1) + t starts at z_n0 + sum_{s<t} B u_s: a small random start per
        trajectory rolled forward with the initial dynamics (A = I), so every trajectory's
        entries begin consistent with the actions taken.
        """
        n, t1 = obs.shape[:2]
        with torch.no_grad():
            start = self.config.codebook_init_scale * torch.randn(n, 1, self.latent_dim)
            moves = torch.cumsum(actions.to(torch.float32) @ self.B.T, dim=1)
            mean = start + torch.cat([torch.zeros(n, 1, self.latent_dim), moves], dim=1)
        init_log_var = self.config.init_log_var if self.variational else None
        self.codebook = Codebook(mean.reshape(n * t1, -1), obs.reshape(n * t1, *self.obs_shape), init_log_var)

    def attach_stored(self, mean: torch.Tensor, obs: torch.Tensor) -> None:
        """Make room for a saved codebook: latents (C, n_z) and observations (C, *obs_shape)."""
        self.codebook = Codebook(mean, obs, 0.0 if self.variational else None)

    def require_codebook(self) -> Codebook:
        if self.codebook is None:
            raise RuntimeError(f"{self.kind} model has no codebook yet: train it first")
        return self.codebook

    def posterior(self, obs, index):
        return self.require_codebook()(index)

    def search(self, obs, config: SearchConfig = SearchConfig()) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Inference search (models.search.embed_search) for obs (B, *obs_shape): the best
        latent (B, n_z), every refined candidate (B, K, n_z) and their losses (B, K)."""
        return embed_search(self.decoder, self.require_codebook(), self.check_obs(obs), config)

    def embed(self, obs, config: SearchConfig = EMBED_SEARCH) -> torch.Tensor:
        """The best latent of the inference search: (B, *obs_shape) -> (B, n_z). Identical
        observations are searched once and share the result."""
        obs = self.check_obs(obs)
        unique, inverse = torch.unique(obs.flatten(1), dim=0, return_inverse=True)
        return self.search(unique.view(-1, *self.obs_shape), config)[0][inverse]


class AE(EncoderModel):
    kind, variational = "ae", False


class E2C(EncoderModel):
    kind, variational = "e2c", True


class AD(DecoderOnlyModel):
    kind, variational = "ad", False


class VAD(DecoderOnlyModel):
    kind, variational, Config = "vad", True, VariationalCodebookConfig


MODELS = {"ae": AE, "e2c": E2C, "ad": AD, "vad": VAD}
KINDS = tuple(MODELS)          # the four models, in the paper's order


def model_class(kind: str) -> type[LatentModel]:
    if kind not in MODELS:
        raise ValueError(f"unknown model kind {kind!r}; expected one of {list(MODELS)}")
    return MODELS[kind]


def build_model(kind: str, world: WorldSpec, **config) -> LatentModel:
    """make_model for a world given by its spec."""
    cls = model_class(kind)
    settings = cls.Config.make(**config)
    if settings.latent_dim is None:
        settings = settings.replace(latent_dim=world.action_dim)
    with torch.random.fork_rng():
        torch.manual_seed(settings.init_seed)
        return cls(world, settings)


def make_model(kind: str, env, **config) -> LatentModel:
    """A fresh model of `kind` ("ae", "e2c", "ad", "vad") for world `env`; the model records
    what it needs of the world (models.config.WorldSpec).

    config: the fields of the kind's Config (models.config): latent_dim (default
    env.action_dim), hidden, layers, init_seed, and for AD/VAD codebook_init_scale, for VAD
    init_log_var. An unknown key or a bad value raises ValueError.
    """
    return build_model(kind, WorldSpec.of(env), **config)


def load_model(path) -> LatentModel:
    """Rebuild the model saved at `path`: same kind, world, config, weights and history.
    FileNotFoundError for a missing file, ValueError for a foreign or damaged one (and for a
    shipped file, whose codebook observations come from its recipe: tv.pretrained loads it)."""
    return model_from_payload(read_payload(path), path)


def model_from_payload(payload: dict, path, codebook_obs: torch.Tensor | None = None) -> LatentModel:
    """The model of a checked payload (models.storage.read_payload) read from `path`; a
    decoder-only payload stored without its codebook's observations takes `codebook_obs`
    (C, *obs_shape). ValueError naming `path` when the payload does not make a model."""
    state = dict(payload["state_dict"])
    if codebook_obs is not None:
        state["codebook.obs"] = codebook_obs
    if "codebook.mean" in state and "codebook.obs" not in state:
        raise ValueError(f"{path} is a shipped model without its codebook's training observations: "
                         f"load it with tv.pretrained(recipe, kind)")
    try:
        model = build_model(payload["kind"], WorldSpec.from_dict(payload["world"]), **payload["config"])
        if model.decoder_only and "codebook.mean" in state:
            model.attach_stored(state["codebook.mean"], state["codebook.obs"])
        model.load_state_dict(state)
        model.history = {str(name): [float(v) for v in (values.tolist() if torch.is_tensor(values) else values)]
                         for name, values in payload.get("history", {}).items()}
    except (KeyError, RuntimeError, TypeError, ValueError) as err:
        raise ValueError(f"{path} holds a damaged tvad_mini model: {err}") from err
    return model.eval()
