"""Reference recipes and their trained models: `pretrained(name, kind)`.

A recipe (each world declares its own, tvad_mini.envs.RECIPES) fixes the world, the data, each
model's config and its training options. Training seed 0 of every recipe and kind ships with
the library (tvad_mini.shipped; `build_shipped`, `check_shipped`). Any other model is trained
here and cached under $TVAD_CACHE (else ~/.cache/tvad_mini), in a file named by a hash of the
recipe and the library version, so a changed recipe never reuses a stale model; models that are
missing train on every core at once (`prepare_models`).

`pretrained(name, kind, seed)`: the training seed, which also seeds the initial weights;
without one, $TVAD_SEED (default 0), so that `TVAD_SEED=1` runs every lesson on seed-1 models.
Results depend on the seed (and on the CPU), so the course asserts only what holds for seeds
0, 1 and 2, and `reproduce` reports over five.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:      # Windows
    fcntl = None

import numpy as np

from . import control, shipped
from .analysis.chart import chart_measure, shown
from .analysis.latents import training_latents, training_states
from .data import Trajectories, collect
from .envs import RECIPES, make_env
from .files import atomic_write, cache_dir
from .models.config import WorldSpec
from .models.latent_models import LatentModel, load_model, make_model
from .parallel import run_jobs
from .settings import check_count
from .training import TrainConfig, train
from .version import __version__


def default_seed() -> int:
    """The training seed of `pretrained` when none is given: $TVAD_SEED if set (a whole
    number >= 0), else 0. Read at every call, so a notebook's environment decides it."""
    value = os.environ.get("TVAD_SEED", "").strip() or "0"
    if not value.isdigit():
        raise ValueError(f"TVAD_SEED must be a whole number >= 0 (a training seed), got {value!r}")
    return int(value)


SEEDS = (0, 1, 2, 3, 4)         # the training seeds every table of `reproduce` reports over


def training_seeds(quick: bool) -> tuple[int, ...]:
    """SEEDS, or with `quick` the one default training seed ($TVAD_SEED, else 0)."""
    return (default_seed(),) if quick else SEEDS


MAX_SEED = 2 ** 32 - 1      # torch's and numpy's generators take any seed up to this


def training_seed(seed: int | None) -> int:
    """`seed` checked (an int from 0 to MAX_SEED), or default_seed() for None."""
    seed = default_seed() if seed is None else seed
    check_count("seed", seed, minimum=0)
    if seed > MAX_SEED:
        raise ValueError(f"seed must be at most {MAX_SEED}, got {seed}")
    return int(seed)


def known(name) -> dict:
    """RECIPES[name], or a ValueError listing the recipes."""
    if not isinstance(name, str) or name not in RECIPES:
        raise ValueError(f"unknown recipe {name!r}; expected one of {sorted(RECIPES)}")
    return RECIPES[name]


def recipe(name: str, kind: str, seed: int | None = None) -> dict:
    """The world, data, model config, training options and training seed (`seed`, an int >= 0,
    default $TVAD_SEED or 0; it also seeds the initial weights) of recipe `name` for `kind`."""
    seed, models = training_seed(seed), known(name)["models"]
    if not isinstance(kind, str) or kind not in models:
        raise ValueError(f"unknown model kind {kind!r} for recipe {name!r}; expected one of {list(models)}")
    return {"task": name, "kind": kind, "world": RECIPES[name]["world"], "data": RECIPES[name]["data"], "seed": seed,
            **models[kind]}


def recipe_env(name: str):
    """The world every model of recipe `name` is made for."""
    world = known(name)["world"]
    return make_env(world["name"], **world["settings"])


def recipe_part(name: str, part: str) -> Trajectories:
    """The "train" or "test" trajectories of recipe `name`, collected from its world."""
    if part not in ("train", "test"):
        raise ValueError(f"part must be 'train' or 'test', got {part!r}")
    env, d = recipe_env(name), known(name)["data"]
    return collect(env, d[part]["n_traj"], d[part]["horizon"], d[part]["seed"], policy=d["policy"])


def recipe_data(name: str) -> tuple[Trajectories, Trajectories]:
    """The (train, test) trajectories every model of recipe `name` is trained and evaluated on."""
    return recipe_part(name, "train"), recipe_part(name, "test")


def shown_file(name: str) -> str:
    """The file name of recipe `name`'s training_shown array: a hash of the recipe's world and
    data and the library version, so that a file of another recipe or version is never read."""
    key = json.dumps({"world": known(name)["world"], "data": known(name)["data"], "version": __version__}, sort_keys=True)
    return f"{name}-shown-{hashlib.sha256(key.encode()).hexdigest()[:16]}.npy"


def read_shown(path: Path, shape: tuple) -> np.ndarray | None:
    """The bool array of `shape` in `path`; None when there is none, or (with a warning) when
    the file is damaged or holds another shape or type."""
    if not path.exists():
        return None
    try:
        seen = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        warnings.warn(f"{path} is damaged ({err}); computing it again", stacklevel=3)
        return None
    if seen.shape != shape or seen.dtype != bool:
        warnings.warn(f"{path} holds {seen.dtype} {seen.shape}, not bool {shape}; computing it again", stacklevel=3)
        return None
    return seen


def training_shown(name: str) -> np.ndarray:
    """Which state coordinates the observation of each training entry of recipe `name` shows,
    (C, state_dim) bool in the codebook's order (analysis.chart.shown; the same for every model
    of the recipe). Minutes to compute on a rod world, so it ships with the models
    (tvad_mini/weights, `models build`) and is else kept in the model cache (shown_file)."""
    states = training_states(recipe_part(name, "train"))
    for folder in (shipped.shipped_folder(), cache_dir()):
        seen = read_shown(folder / shown_file(name), states.shape)
        if seen is not None:
            return seen
    seen = shown(recipe_env(name), states)
    path = cache_dir() / shown_file(name)
    check_cache_writable(path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as file:
        np.save(file, seen, allow_pickle=False)
    return seen


def recipe_weights(name: str, model: LatentModel, r: float = control.PROTOCOL_R) -> tuple[np.ndarray, np.ndarray]:
    """The protocols' latent LQR weights (Q (n_z, n_z), R (n_u, n_u)) for `model`, trained by
    recipe `name`: control.spread_weights of its training latents, so that no choice of the
    latent's scale changes its actions."""
    if not isinstance(model, LatentModel):
        raise ValueError(f"model must be a tvad_mini model, got {type(model).__name__}")
    if model.world != WorldSpec.of(recipe_env(name)):
        raise ValueError(f"model: its world is {model.world}, not recipe {name!r}'s")
    train = recipe_part(name, "train")
    latents, n_entries = training_latents(model, train), len(training_states(train))
    if len(latents) != n_entries:
        raise ValueError(f"model: its codebook holds {len(latents)} entries, recipe {name!r} trains "
                         f"{n_entries}: it was not trained on this recipe's data")
    return control.spread_weights(latents, model.action_low, model.action_high, r)


def cache_path(name: str, kind: str, seed: int | None = None) -> Path:
    """The model file for this recipe, seed (default $TVAD_SEED or 0) and library version."""
    key = json.dumps({"recipe": recipe(name, kind, seed), "version": __version__}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    return cache_dir() / f"{name}-{kind}-{digest}.pt"


def train_recipe(name: str, kind: str, seed: int | None = None, progress: bool = False, **overrides) -> LatentModel:
    """A fresh model of `kind` trained by recipe `name` with training seed `seed` (default
    $TVAD_SEED or 0), not cached; `overrides` replace training options (e.g. fewer steps for a
    smoke run)."""
    spec = recipe(name, kind, seed)
    model = make_model(kind, recipe_env(name), **{"init_seed": spec["seed"], **spec["config"]})
    train(model, recipe_data(name)[0], seed=spec["seed"], progress=progress,
          config=TrainConfig.make(**spec["train"]), **overrides)
    return model


def matches(model: LatentModel, name: str, kind: str, seed: int) -> str | None:
    """None when `model` is what recipe `name`, `kind` and `seed` make, else what differs."""
    spec, world = recipe(name, kind, seed), WorldSpec.of(recipe_env(name))
    if model.kind != kind:
        return f"it holds an {model.kind} model, not {kind}"
    if model.world != world:
        return f"its world is {model.world}, not the recipe's {world}"
    expected = model.Config.make(**{"init_seed": spec["seed"], **spec["config"]})
    if expected.latent_dim is None:
        expected = expected.replace(latent_dim=world.action_dim)
    if model.config != expected:
        return f"its config {model.config} is not the recipe's {expected}"
    return None


def check_cache_writable(folder: Path) -> None:
    """ValueError before any training when the cache folder cannot hold a new model file."""
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"the model cache {folder} ($TVAD_CACHE) is a file, not a folder")
    probe = folder
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"the model cache {folder} ($TVAD_CACHE) cannot be written: no permission on {probe}")


def cached_model(path: Path, name: str, kind: str, seed: int) -> tuple[LatentModel | None, str | None]:
    """(the model cached at `path`, None) when it is what recipe `name`, `kind` and `seed` make;
    else (None, what is wrong with the file, or None when there is none)."""
    if not path.exists():
        return None, None
    try:
        model = load_model(path)
        problem = matches(model, name, kind, seed)
    except ValueError as err:
        return None, str(err)
    return (model, None) if problem is None else (None, problem)


@contextmanager
def training_lock(path: Path):
    """Hold an exclusive lock while this process trains the model of `path`, so that processes
    that need the same model at once (test workers, reproduce jobs) wait for its file instead
    of training it again. The lock file goes when training ends. POSIX only (fcntl); without
    it, no lock."""
    if fcntl is None:
        yield
        return
    lock = path.with_name(f".{path.name}.lock")
    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            lock.unlink(missing_ok=True)


SOURCES = ("auto", "shipped", "train")


def model_source(source: str | None) -> str:
    """`source` checked, or for None "train" when $TVAD_TRAIN is 1, else "auto"."""
    if source is None:
        value = os.environ.get("TVAD_TRAIN", "").strip()
        if value not in ("", "0", "1"):
            raise ValueError(f"TVAD_TRAIN must be 1 (train locally) or 0 (use the shipped models), got {value!r}")
        source = "train" if value == "1" else "auto"
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    return source


def shipped_spec(name: str, kind: str) -> dict:
    """The recipe spec of the shipped model of recipe `name` and `kind` (training seed shipped.SEED)."""
    return recipe(name, kind, shipped.SEED)


@functools.lru_cache(maxsize=2)
def training_obs(name: str) -> np.ndarray:
    """The training observations (N, T+1, *obs_shape) of recipe `name`, read-only and computed
    once per process for the last two recipes asked (every decoder-only model of a recipe
    indexes them)."""
    obs = recipe_part(name, "train").obs
    obs.flags.writeable = False
    return obs


def recipe_chart_measure(model: LatentModel, name: str) -> dict:
    """analysis.chart_measure of `model` on the training data of its recipe `name`."""
    return chart_measure(model, recipe_part(name, "train"), training_shown(name))


def load_shipped(name: str, kind: str, folder: Path | None = None) -> LatentModel:
    """The shipped model of recipe `name` and `kind`, checked (shipped.read_shipped)."""
    return shipped.read_shipped(shipped.shipped_path(name, kind, folder), shipped_spec(name, kind),
                                lambda: training_obs(name))


def pretrained(name: str, kind: str, seed: int | None = None, progress: bool = False,
               source: str | None = None) -> LatentModel:
    """The model of `kind` trained by recipe `name` with training seed `seed` (default
    $TVAD_SEED, else 0).

    source "auto" (the default): for seed 0, the model that ships with the library when the
    current recipe made it; otherwise (another seed, or a shipped file of an older recipe, with
    a warning) the cached model, trained by train_recipe and cached when the cache lacks it or
    holds a damaged one (with a warning naming the file). "train": never the shipped model, as
    $TVAD_TRAIN=1 makes the default. "shipped": only the shipped model, a ValueError otherwise.
    A cache folder that cannot be written is refused before any training; a process that finds
    another one training the same model waits for it and loads its file."""
    seed, source = training_seed(seed), model_source(source)
    if source != "train":
        if seed == shipped.SEED:
            try:
                return load_shipped(name, kind)
            except (FileNotFoundError, ValueError) as err:
                if source == "shipped":
                    raise ValueError(f"no shipped model of recipe {name!r} ({kind}): {err}") from err
                warnings.warn(f"{err}; using the local cache instead", stacklevel=2)
        elif source == "shipped":
            raise ValueError(f"only training seed {shipped.SEED} ships; seed {seed} is trained locally "
                             f"(source='auto' or 'train')")
    path = cache_path(name, kind, seed)
    model, _ = cached_model(path, name, kind, seed)
    if model is not None:
        return model
    check_cache_writable(path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    with training_lock(path):
        model, problem = cached_model(path, name, kind, seed)    # trained meanwhile by another process?
        if model is not None:
            return model
        if problem:
            warnings.warn(f"retraining {path}: {problem}", stacklevel=2)
        model = train_recipe(name, kind, seed, progress)
        model.save(path)
    return model


def at_hand(name: str, kind: str, seed: int | None, source: str) -> bool:
    """Whether pretrained(name, kind, seed, source=source) finds its model without training."""
    seed = training_seed(seed)
    if source != "train" and seed == shipped.SEED and shipped.shipped_path(name, kind).exists():
        return True
    return cache_path(name, kind, seed).exists()


def cached_file(name: str, kind: str, seed: int | None = None, source: str = "auto", progress: bool = False) -> str:
    """pretrained(name, kind, seed, source=source), for its side effect: the cached file."""
    pretrained(name, kind, seed, progress, source)
    return str(cache_path(name, kind, seed))


def train_missing(todo: list, jobs: int | None = None, progress: bool = True, source: str | None = None) -> list[str]:
    """Train and cache every model of `todo` [(recipe, kind, seed or None)] that is neither
    shipped (seed 0, unless `source` or $TVAD_TRAIN says "train") nor cached, `jobs` (default:
    every core, os.cpu_count()) at a time in worker processes of one torch thread each, under
    one progress bar (the models are the same as one at a time); returns the files written."""
    source = model_source(source)
    check_count("jobs", jobs, optional=True)
    missing = [(name, kind, seed, source) for name, kind, seed in todo if not at_hand(name, kind, seed, source)]
    jobs = min(os.cpu_count() or 1, max(1, len(missing))) if jobs is None else jobs
    return run_jobs(cached_file, missing, jobs, "train models", progress) if missing else []


def prepare_models(names, seed: int | None = None, jobs: int | None = None, progress: bool = True) -> list[str]:
    """Make every model of the recipes `names` (a name or a list) at hand for pretrained():
    nothing to do for the shipped seed 0; for another seed (default $TVAD_SEED, else 0) or with
    $TVAD_TRAIN=1, the models the cache lacks train on every core (train_missing). Returns
    the files trained."""
    names = [names] if isinstance(names, str) else list(names)
    return train_missing([(name, kind, seed) for name in names for kind in known(name)["models"]], jobs, progress)


def shipped_models() -> list[tuple[str, str]]:
    """Every (recipe, kind) whose training-seed-0 model ships with the library: all of them."""
    return [(name, kind) for name in RECIPES for kind in RECIPES[name]["models"]]


def build_shipped(jobs: int | None = None, progress: bool = True, folder: Path | None = None,
                  stale_only: bool = False) -> list[Path]:
    """Train every shipped model by its recipe (source "train": from the local cache where it
    holds the recipe's model, which is the same model, else trained, `jobs` at a time), write
    them and every recipe's training_shown array to `folder`, and remove the files of recipes
    that are gone; returns the files written. With `stale_only`, only the files that
    check_shipped finds missing or not current are trained and written; the others stay."""
    report = check_shipped(folder) if stale_only else {}
    wanted = lambda path: not stale_only or report[path.name][0] is not None
    todo = [(name, kind) for name, kind in shipped_models() if wanted(shipped.shipped_path(name, kind, folder))]
    shipped.shipped_folder(folder).mkdir(parents=True, exist_ok=True)
    train_missing([(name, kind, shipped.SEED) for name, kind in todo], jobs, progress, source="train")
    written = []
    for name, kind in todo:
        path = shipped.shipped_path(name, kind, folder)
        shipped.write_shipped(pretrained(name, kind, shipped.SEED, source="train"), shipped_spec(name, kind), path)
        written.append(path)
    shown_paths = [shipped.shipped_folder(folder) / shown_file(name) for name in RECIPES]
    for name, path in zip(RECIPES, shown_paths):
        if wanted(path):
            with atomic_write(path) as file:
                np.save(file, training_shown(name), allow_pickle=False)
            written.append(path)
    kept = {shipped.shipped_path(name, kind, folder) for name, kind in shipped_models()} | set(shown_paths)
    for stale in set(shipped.shipped_folder(folder).glob("*.pt")) | set(shipped.shipped_folder(folder).glob("*.npy")):
        if stale not in kept:
            stale.unlink()
    return written


def check_shipped(folder: Path | None = None) -> dict[str, tuple[str | None, float]]:
    """{file name: (None when it loads and is current, else what is wrong; seconds its load
    took)} for every shipped model and training_shown array, and every file in `folder` that no
    recipe makes."""
    report = {}
    for name, kind in shipped_models():
        path, start, problem = shipped.shipped_path(name, kind, folder), time.perf_counter(), None
        try:
            load_shipped(name, kind, folder)
        except FileNotFoundError:
            problem = "missing (`python -m tvad_mini models build` writes it)"
        except ValueError as err:
            problem = str(err)
        report[path.name] = (problem, time.perf_counter() - start)
    for name in RECIPES:
        path, start = shipped.shipped_folder(folder) / shown_file(name), time.perf_counter()
        report[path.name] = (shown_problem(name, path), time.perf_counter() - start)
    expected = {shipped.shipped_path(name, kind, folder) for name, kind in shipped_models()}
    expected |= {shipped.shipped_folder(folder) / shown_file(name) for name in RECIPES}
    found = set(shipped.shipped_folder(folder).glob("*.pt")) | set(shipped.shipped_folder(folder).glob("*.npy"))
    for extra in sorted(found - expected):
        report[extra.name] = ("no recipe (of this library version) makes this file", 0.0)
    return report


SHOWN_SPOT_CHECK = 8        # entries of a shipped training_shown array computed again by check_shipped


def shown_problem(name: str, path: Path) -> str | None:
    """None when `path` holds recipe `name`'s training_shown array, else what is wrong; its first
    SHOWN_SPOT_CHECK entries are computed again (a change of the world's imprint shows there)."""
    if not path.exists():
        return "missing (`python -m tvad_mini models build` writes it)"
    states = training_states(recipe_part(name, "train"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        seen = read_shown(path, states.shape)
    if seen is None:
        return str(caught[0].message) if caught else "unreadable"
    if not np.array_equal(seen[:SHOWN_SPOT_CHECK], shown(recipe_env(name), states[:SHOWN_SPOT_CHECK])):
        return "its first entries differ from the world's imprints now (`models build` writes it again)"
    return None
