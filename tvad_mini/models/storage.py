"""Model files: `save_model` writes one atomically, `load_model` reads it back safely.

A file is a torch.save'd dict of plain types and tensors, read with weights_only=True:
{"format": FORMAT, "version": 1, "kind", "env", "obs_shape", "action_dim", "config",
"state_dict"}. The state dict holds the codebook and the training observations of AD/VAD.
"""
from __future__ import annotations

import os
import tempfile

import torch

from .latent_models import LatentModel, build_model

FORMAT, VERSION = "tvad_mini.model", 1


def save_model(model: LatentModel, path) -> None:
    """Write `model` to `path` (a temporary file in the same folder, renamed into place)."""
    payload = {"format": FORMAT, "version": VERSION, "kind": model.kind, "env": model.env_name,
               "obs_shape": list(model.obs_shape), "action_dim": model.action_dim,
               "config": dict(model.config), "state_dict": model.state_dict(),
               "history": {name: [float(v) for v in values] for name, values in model.history.items()}}
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    with tempfile.NamedTemporaryFile(dir=folder, suffix=".pt.tmp", delete=False) as tmp:
        torch.save(payload, tmp)
    os.replace(tmp.name, path)


def read_payload(path) -> dict:
    """The checked dict of a model file; ValueError for an unreadable or foreign file."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as err:  # pickle, zip and unpickler errors all mean "not our file"
        raise ValueError(f"{path} is not a readable tvad_mini model file: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path} is not a tvad_mini model file (no {FORMAT!r} format tag)")
    if payload.get("version") != VERSION:
        raise ValueError(f"{path} has model file version {payload.get('version')!r}; this library reads {VERSION}")
    return payload


def load_model(path) -> LatentModel:
    """Rebuild the model saved at `path`: same kind, config, env name and weights."""
    payload = read_payload(path)
    try:
        model = build_model(payload["kind"], tuple(payload["obs_shape"]), payload["action_dim"],
                            payload["env"], **payload["config"])
        state = payload["state_dict"]
        if model.decoder_only and "train_obs" in state:
            model.attach_stored(state["codebook.mean"], state["train_obs"])
        model.load_state_dict(state)
        model.history = {str(name): [float(v) for v in values] for name, values in payload.get("history", {}).items()}
    except (KeyError, RuntimeError, TypeError, ValueError) as err:
        raise ValueError(f"{path} holds a damaged tvad_mini model: {err}") from err
    return model.eval()
