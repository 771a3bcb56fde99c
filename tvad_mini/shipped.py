"""The reference models that ship with the library: the files, and how they are checked.

A shipped file, tvad_mini/weights/<recipe>-<kind>.pt, is a model file (models.storage) without
the codebook's training observations (most of an AD or VAD file's bytes), which the recipe's
data gives back in under a second, and with its training curves rounded to bfloat16. Its "shipped" entry, covered by the file's checksum, holds
the hash of the recipe that trained it and, for a decoder-only model, the sum of each training
trajectory's observations, against which the recomputed observations are checked (to float
rounding: another CPU's numpy may differ in the last bits).

`tv.pretrained` reads these files (tvad_mini.recipes); `python -m tvad_mini models build`
writes them and `models check` verifies them.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from .models.latent_models import LatentModel, model_from_payload
from .models.storage import SHIPPED, read_payload, write_payload

FOLDER = Path(__file__).resolve().parent / "weights"
SEED = 0                    # the training seed of every shipped model
OBS_RTOL = 1e-5             # on a trajectory's observation sum (~1e3-1e4): float rounding is ~1e-8 of it


def shipped_folder(folder: Path | None = None) -> Path:
    """`folder`, or FOLDER for None."""
    return Path(FOLDER if folder is None else folder)


def shipped_path(name: str, kind: str, folder: Path | None = None) -> Path:
    """Where the shipped model of recipe `name` and `kind` lives (in `folder`, default FOLDER)."""
    return shipped_folder(folder) / f"{name}-{kind}.pt"


def recipe_hash(spec: dict) -> str:
    """SHA-256 (hex, 16 digits) of a recipe spec (tvad_mini.recipes.recipe): the world, data,
    config, training options and seed that make a model."""
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def obs_sums(obs, n_traj: int) -> list[float]:
    """The sum of each trajectory's observations: (n_traj * (T+1), *obs_shape) -> n_traj floats
    (summed in float64)."""
    obs = torch.as_tensor(obs)
    return obs.reshape(n_traj, -1).to(torch.float64).sum(1).tolist()


def write_shipped(model: LatentModel, spec: dict, path: Path) -> None:
    """Write `model`, trained by recipe `spec` (on spec["data"]["train"]["n_traj"] trajectories),
    as a shipped file at `path` (atomically)."""
    payload = model.payload()
    state = dict(payload["state_dict"])
    obs = state.pop("codebook.obs", None)
    payload["state_dict"] = state
    # the training curves, which only figures use, rounded to bfloat16 (3 significant digits): a
    # sixth of the bytes of the lists of floats, which would take the shipped set over 20 MB
    payload["history"] = {name: torch.tensor(values, dtype=torch.bfloat16) for name, values in payload["history"].items()}
    payload[SHIPPED] = {"recipe": spec["task"], "recipe_hash": recipe_hash(spec),
                        "codebook_obs_sums": None if obs is None else obs_sums(obs, spec["data"]["train"]["n_traj"])}
    write_payload(payload, path)


def read_shipped(path: Path, spec: dict, training_obs: Callable[[], np.ndarray]) -> LatentModel:
    """The model of the shipped file `path`, checked against recipe `spec`; `training_obs()`
    gives the recipe's training observations (N, T+1, *obs_shape) for a decoder-only model's
    codebook. FileNotFoundError when there is no file; ValueError naming the file when it is
    damaged, was made by another recipe, or the recomputed observations differ from its sums."""
    payload = read_payload(path)
    shipped = payload.get(SHIPPED)
    if not isinstance(shipped, dict):
        raise ValueError(f"{path} is a model file, not a shipped one (no {SHIPPED!r} entry)")
    if shipped.get("recipe_hash") != recipe_hash(spec):
        raise ValueError(f"{path} was trained by another version of recipe {spec['task']!r} ({spec['kind']}); "
                         f"`python -m tvad_mini models build` trains it again")
    obs = None
    if shipped.get("codebook_obs_sums") is not None:
        trajectories = torch.tensor(training_obs(), dtype=torch.float32)   # a copy: the recipe's array is read-only
        obs = trajectories.reshape(-1, *trajectories.shape[2:])
        stored = np.asarray(shipped["codebook_obs_sums"])
        found = np.asarray(obs_sums(obs, len(trajectories)))
        if stored.shape != found.shape or not np.allclose(found, stored, rtol=OBS_RTOL, atol=0):
            raise ValueError(f"{path}: the training observations recomputed from recipe {spec['task']!r} are not "
                             f"the ones its codebook was trained on (their checksum differs)")
    return model_from_payload(payload, path, codebook_obs=obs)
