"""torch's process-wide settings, applied once, when tvad_mini first loads torch.

1 thread (or $TVAD_THREADS): these small models run slower on 2 threads as soon as anything
else (a browser, a second kernel) uses a core. Denormal floats flushed to zero: tiny Adam
moments late in training otherwise make each CPU op several times slower. arrays.py, the
bottom module of every part of tvad_mini that uses torch, imports this module; no library
function changes either setting afterwards.
"""
import os

import torch


def torch_threads() -> int:
    """The thread count: $TVAD_THREADS if set (a whole number >= 1), else 1."""
    value = os.environ.get("TVAD_THREADS", "1")
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"TVAD_THREADS must be a whole number >= 1, got {value!r}")
    return int(value)


torch.set_flush_denormal(True)   # first: torch's worker threads copy the flag when they start
torch.set_num_threads(torch_threads())
