"""The worlds: one module each, declaring its class as WORLD and its reference recipes as
RECIPES (if it has any). `make_env(name)` builds one by name; nothing else lists them."""
import importlib
import pkgutil

from .base import Env

MODULES = [importlib.import_module(f"{__name__}.{info.name}") for info in pkgutil.iter_modules(__path__)
           if info.name != "base"]
WORLDS = {module.WORLD.name: module.WORLD for module in MODULES}
RECIPES = {name: recipe for module in MODULES for name, recipe in getattr(module, "RECIPES", {}).items()}


def make_env(name: str, **options) -> Env:
    """Build a world by name: one of WORLDS' keys."""
    if not isinstance(name, str) or name not in WORLDS:
        raise ValueError(f"unknown world {name!r}; expected one of {sorted(WORLDS)}")
    return WORLDS[name](**options)


__all__ = ["Env", "RECIPES", "WORLDS", "make_env"]
