"""tvad-mini: geometric aliasing in tactile control, after the TactileVAD paper."""
from . import aliasing
from .data import Trajectories, collect
from .envs import make_env

__version__ = "0.1.0"
__all__ = ["Trajectories", "aliasing", "collect", "make_env"]
