"""Input checks at the public boundary: a numpy array, torch tensor or nested list in, a
validated array out, or a ValueError that names the argument and says what was expected.

`as_array` gives float64 numpy arrays (worlds, controllers, analyses); `as_tensor` gives
float32 torch tensors with a leading batch axis (models).
"""
from __future__ import annotations

import numpy as np
import torch

from . import runtime  # noqa: F401  (torch's thread count and denormal flush, set once)


def describe(shape) -> str:
    """A shape spec as text: (None, 2) -> "(n, 2)"; str entries name a free axis."""
    return "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"


def numbers(value, name: str) -> np.ndarray:
    """`value` as a real numeric numpy array (torch tensors are detached); ValueError otherwise."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an array of numbers, got {type(value).__name__}: {err}") from None
    if np.iscomplexobj(array):
        raise ValueError(f"{name} must be real, got complex values")
    if not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise ValueError(f"{name} must be numeric, got dtype {array.dtype}")
    return array


def as_array(value, name: str, shape: tuple, dtype=np.float64) -> np.ndarray:
    """`value` as a finite array of `shape`, where None (or a str label) matches any size.

    e.g. as_array(states, "states", (None, 2)) accepts (n, 2) for any n >= 0.
    """
    array = numbers(value, name)
    if array.ndim != len(shape) or any(isinstance(s, int) and s != n for s, n in zip(shape, array.shape)):
        raise ValueError(f"{name} must have shape {describe(shape)}, got {array.shape}")
    array = array.astype(dtype, copy=False)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got NaN or inf")
    return array


def as_tensor(value, name: str, shape: tuple[int, ...]) -> torch.Tensor:
    """`value` as a finite float32 tensor of shape (B, *shape) with B >= 1.

    A float tensor that requires grad keeps its graph.
    """
    expected = "(B, " + ", ".join(str(s) for s in shape) + ")"
    if isinstance(value, torch.Tensor):
        if value.is_complex():
            raise ValueError(f"{name} must be real, got complex values")
        tensor = value
    else:
        tensor = torch.as_tensor(numbers(value, name).astype(np.float32))
    if tensor.ndim != len(shape) + 1 or tuple(tensor.shape[1:]) != tuple(shape) or len(tensor) == 0:
        raise ValueError(f"{name} must have shape {expected}, got {tuple(tensor.shape)}")
    tensor = tensor.to(torch.float32)
    if not torch.isfinite(tensor).all():
        raise ValueError(f"{name} must be finite, got NaN or inf (expected shape {expected})")
    return tensor
