"""tvad-mini: geometric aliasing in tactile control, after the TactileVAD paper.

The public names below load their module on first use, so `import tvad_mini` (and
`python -m tvad_mini --help`) stays fast. torch's process-wide settings are made once, when
tvad_mini first loads torch (tvad_mini.runtime).
"""
import importlib

from .version import __version__

# public name -> the module that defines it
_EXPORTS = {
    "Trials": "trials", "LatentController": "trials", "closed_loop": "trials", "starts_and_goals": "trials",
    "cartpole_trials": "protocols.cartpole",
    "IdealController": "ideal", "ideal_closed_loop": "ideal",
    "LQR": "control", "MPC": "control", "latent_lqr": "control", "spread_weights": "control",
    "Trajectories": "data", "collect": "data",
    "make_env": "envs",
    "prediction_errors": "evaluate",
    "SearchConfig": "models", "load_model": "models", "make_model": "models",
    "pretrained": "recipes", "prepare_models": "recipes", "recipe_data": "recipes", "recipe_weights": "recipes",
    "error_table": "tables",
    "LatentTracker": "tracking", "TrackerConfig": "tracking",
    "TrainConfig": "training", "train": "training",
}
_SUBMODULES = ("aliasing", "analysis", "course", "evaluate", "ideal", "protocols", "tables", "viz", "widgets")

__all__ = sorted([*_EXPORTS, *_SUBMODULES, "__version__"])


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'tvad_mini' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
