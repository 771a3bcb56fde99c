"""Input checks shared by the models: numpy or torch in, a finite float32 tensor out."""
from __future__ import annotations

import numpy as np
import torch


def as_tensor(value, name: str, shape: tuple[int, ...]) -> torch.Tensor:
    """Convert `value` to a float32 tensor of shape (B, *shape) with B >= 1.

    Raises ValueError naming `name` and the expected shape when the shape is wrong or a
    value is NaN/inf. A tensor that requires grad keeps its graph.
    """
    tensor = value if isinstance(value, torch.Tensor) else torch.as_tensor(np.asarray(value, dtype=np.float32))
    expected = "(B, " + ", ".join(str(s) for s in shape) + ")"
    if tensor.ndim != len(shape) + 1 or tuple(tensor.shape[1:]) != tuple(shape) or len(tensor) == 0:
        raise ValueError(f"{name} must have shape {expected}, got {tuple(tensor.shape)}")
    tensor = tensor.to(torch.float32)
    if not torch.isfinite(tensor).all():
        raise ValueError(f"{name} must be finite, got NaN or inf (expected shape {expected})")
    return tensor
