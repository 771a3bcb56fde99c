"""Model files: a torch.save'd dict of plain types and tensors, written atomically and read
with weights_only=True.

{"format": FORMAT, "version": VERSION, "kind", "world" (WorldSpec.as_dict), "config",
"state_dict", "history", "checksum"}: the checksum is a SHA-256 of what changes the model's
behaviour: its kind, world (the action box included) and config, and every tensor's name,
dtype, shape and bytes (torch's zip reader does not notice damaged tensor bytes). A model that
ships with the library (tvad_mini.shipped) also has a "shipped" entry, which the checksum covers.
"""
from __future__ import annotations

import hashlib
import json

import torch

from ..files import atomic_write

FORMAT, VERSION = "tvad_mini.model", 3
BEHAVIOUR = ("kind", "world", "config")       # the payload's entries, besides the tensors, that the checksum covers
SHIPPED = "shipped"                           # ... and this one, where a file has it


def checksum(payload: dict) -> str:
    """SHA-256 (hex) of a payload's BEHAVIOUR entries and SHIPPED entry if any (as sorted JSON)
    and its state dict's tensors, in key order."""
    entries = [payload.get(key) for key in BEHAVIOUR] + ([payload[SHIPPED]] if SHIPPED in payload else [])
    digest = hashlib.sha256(json.dumps(entries, sort_keys=True).encode())
    state = payload["state_dict"]
    for name in sorted(state):
        tensor = state[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def write_payload(payload: dict, path) -> None:
    """Write a model's payload (without format tags) to `path` atomically."""
    with atomic_write(path) as file:
        torch.save({"format": FORMAT, "version": VERSION, **payload, "checksum": checksum(payload)}, file)


def read_payload(path) -> dict:
    """The checked payload of a model file; FileNotFoundError for a missing file, ValueError
    for an unreadable, foreign or damaged one."""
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
    state = payload.get("state_dict")
    if not isinstance(state, dict) or not all(isinstance(t, torch.Tensor) for t in state.values()):
        raise ValueError(f"{path} holds a damaged tvad_mini model: no state dict of tensors")
    try:
        expected = checksum(payload)
    except TypeError as err:                      # metadata that JSON cannot hold
        raise ValueError(f"{path} holds a damaged tvad_mini model: {err}") from err
    if payload.get("checksum") != expected:
        raise ValueError(f"{path} holds a damaged tvad_mini model: its kind, world, config or weights do not match "
                         f"their checksum")
    return payload
