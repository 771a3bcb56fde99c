"""tvad-mini: geometric aliasing in tactile control, after the TactileVAD paper."""
__version__ = "0.1.0"

from . import aliasing  # noqa: E402
from .closed_loop import ClosedLoopResult, closed_loop  # noqa: E402
from .control import LQR, MPC  # noqa: E402
from .data import Trajectories, collect  # noqa: E402
from .envs import make_env  # noqa: E402
from .evaluate import error_table, prediction_errors  # noqa: E402
from .inference import LatentTracker  # noqa: E402
from .models import load_model, make_model  # noqa: E402
from .pretrained import pretrained, recipe_data  # noqa: E402
from .train import train  # noqa: E402

__all__ = ["ClosedLoopResult", "LQR", "LatentTracker", "MPC", "Trajectories", "aliasing", "closed_loop", "collect",
           "error_table", "load_model", "make_env", "make_model", "prediction_errors", "pretrained", "recipe_data",
           "train"]
