"""tvad-mini: geometric aliasing in tactile control, after the TactileVAD paper.

Importing tvad_mini sets torch's process-wide settings once: 1 thread (or $TVAD_THREADS),
because these small models run slower on 2 threads as soon as anything else (a browser, a
second kernel) uses a core; and denormal floats flushed to zero, because tiny Adam moments
late in training otherwise make each CPU op several times slower. No library function
changes either setting afterwards.
"""
import os

import torch

from .version import __version__


def _torch_threads() -> int:
    value = os.environ.get("TVAD_THREADS", "1")
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"TVAD_THREADS must be a whole number >= 1, got {value!r}")
    return int(value)


torch.set_flush_denormal(True)   # first: torch's worker threads copy the flag when they start
torch.set_num_threads(_torch_threads())

from . import aliasing  # noqa: E402
from .closed_loop import ClosedLoopResult, closed_loop  # noqa: E402
from .control import LQR, MPC, latent_lqr  # noqa: E402
from .data import Trajectories, collect  # noqa: E402
from .envs import make_env  # noqa: E402
from .evaluate import prediction_errors  # noqa: E402
from .models import SearchConfig, load_model, make_model  # noqa: E402
from .pretrained import pretrained, recipe_data  # noqa: E402
from .tables import error_table  # noqa: E402
from .tracking import LatentTracker  # noqa: E402
from .train import TrainConfig, train  # noqa: E402

__all__ = ["ClosedLoopResult", "LQR", "LatentTracker", "MPC", "SearchConfig", "TrainConfig", "Trajectories",
           "__version__", "aliasing", "closed_loop", "collect", "error_table", "latent_lqr", "load_model", "make_env",
           "make_model", "prediction_errors", "pretrained", "recipe_data", "train"]
