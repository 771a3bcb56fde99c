"""What a model is made from: the world it serves (`WorldSpec`) and its settings (`ModelConfig`).

AE and E2C take a `ModelConfig`; AD adds the codebook's start (`CodebookConfig`); VAD adds
the start of each entry's log-variance (`VariationalCodebookConfig`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..settings import Settings, count, positive, real


@dataclass(frozen=True)
class WorldSpec:
    """What a model records of its world: the name and options make_env takes, the
    observation shape and the action box (low, high), each of length action_dim."""

    name: str
    settings: dict = field(default_factory=dict)
    obs_shape: tuple[int, ...] = ()
    action_low: tuple[float, ...] = ()
    action_high: tuple[float, ...] = ()

    def __post_init__(self):
        if len(self.action_low) != len(self.action_high) or not self.action_low:
            raise ValueError(f"the action box needs low and high of one length >= 1, got {self.action_low} "
                             f"and {self.action_high}")
        if any(lo > hi for lo, hi in zip(self.action_low, self.action_high)):
            raise ValueError(f"the action box's low end {self.action_low} is above its high end {self.action_high}")

    @property
    def action_dim(self) -> int:
        return len(self.action_low)

    @classmethod
    def of(cls, env) -> "WorldSpec":
        """The spec of a world made by make_env."""
        return cls(env.name, dict(env.settings), tuple(int(s) for s in env.obs_shape),
                   tuple(float(v) for v in np.ravel(env.action_low)), tuple(float(v) for v in np.ravel(env.action_high)))

    def as_dict(self) -> dict:
        return {"name": self.name, "settings": dict(self.settings), "obs_shape": list(self.obs_shape),
                "action_low": list(self.action_low), "action_high": list(self.action_high)}

    @classmethod
    def from_dict(cls, value: dict) -> "WorldSpec":
        return cls(str(value["name"]), dict(value["settings"]), tuple(int(s) for s in value["obs_shape"]),
                   tuple(float(v) for v in value["action_low"]), tuple(float(v) for v in value["action_high"]))


@dataclass(frozen=True)
class ModelConfig(Settings):
    """The decoder (and encoder) of every model, and the latent size."""

    latent_dim: int | None = count(None, optional=True)   # None: the world's action_dim
    hidden: int = count(128)                               # width of the hidden layers
    layers: int = count(2)                                 # hidden layers of the decoder and encoder
    init_seed: int = count(0, minimum=0)                   # the initial weights are a function of it
    action_step: float | None = positive(None, optional=True)   # None: B free; else |B column j| = step / half-width j


@dataclass(frozen=True)
class CodebookConfig(ModelConfig):
    """AD: the codebook's entries start at small random latents of this scale."""

    codebook_init_scale: float = real(0.1, minimum=0.0)


@dataclass(frozen=True)
class VariationalCodebookConfig(CodebookConfig):
    """VAD: each entry's log-variance starts here."""

    init_log_var: float = real(-4.0)
