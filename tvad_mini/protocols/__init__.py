"""Each world's protocol, one module per world: how its trials start, what its controllers do
and how long they run (each taking a world and returning tvad_mini.trials.Trials), and the
tables `reproduce` measures there (TASKS). A world's module also declares WORLD (its name for
make_env) and BOUNDS (the settings its ideal controllers are measured on). Nothing lists the
modules: they are found here."""
import importlib
import pkgutil


def modules() -> list:
    """Every module of this folder, in the order of their names."""
    return [importlib.import_module(f"{__name__}.{info.name}") for info in pkgutil.iter_modules(__path__)]


def world_protocols() -> list:
    """The modules that are a world's protocol (they declare WORLD)."""
    return [module for module in modules() if getattr(module, "WORLD", None)]


def tasks() -> dict:
    """{name: tasks.Task} of every module's TASKS."""
    return {name: task for module in modules() for name, task in getattr(module, "TASKS", {}).items()}
