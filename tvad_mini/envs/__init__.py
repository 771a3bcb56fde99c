"""The worlds. `make_env(name)` builds one by name."""
from .base import Env
from .cartpole import TactileCartpole
from .moving_block import MovingBlock
from .rod import RodGrasp

WORLDS = {"moving_block": MovingBlock, "rod": RodGrasp, "cartpole": TactileCartpole}


def make_env(name: str, **options) -> Env:
    """Build a world by name: one of WORLDS' keys."""
    if not isinstance(name, str) or name not in WORLDS:
        raise ValueError(f"unknown world {name!r}; expected one of {sorted(WORLDS)}")
    return WORLDS[name](**options)


__all__ = ["Env", "MovingBlock", "RodGrasp", "TactileCartpole", "WORLDS", "make_env"]
