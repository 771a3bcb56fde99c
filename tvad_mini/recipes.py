"""Reference recipes and cached pretrained models: `pretrained(name, kind)`.

A recipe fixes the world, the data (paper appendix B.2 and Table 1: models train on 500
random trajectories of 20 steps and are evaluated on 500 other test trajectories, collected
with a policy), each model's config and its training options. A trained model is cached
under $TVAD_CACHE (else ~/.cache/tvad_mini), in a file named by a hash of the recipe and the
library version, so a changed recipe never reuses a stale model.

Tasks: "moving_block" (moves inside the grid, the reference), "moving_block_walls" (actions
uniform in the box, so 31% of the moves hit a wall: the lesson on what walls do to linear
latent dynamics), "moving_block_full" (the sensor sees the whole grid: no aliasing), and
"rod_bubbles" and "rod_gelslim" (paper section 5.3: 500 trajectories of 10 regrasps on the
20 mm rod), and "rod_collar_bubbles" and "rod_collar_gelslim" (the same on the rod with a
collar, where aliasing costs control; the rod recipes unchanged). `pretrained(name, kind, seed)`: the training seed, which also seeds the initial
weights; without one, $TVAD_SEED (default 0), so that `TVAD_SEED=1` runs every lesson on
seed-1 models. Results depend on the seed (and on the CPU), so the course asserts only what
holds for seeds 0, 1 and 2, and `reproduce` reports over five.
"""
from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

from .data import Trajectories, collect
from .envs import make_env
from .files import cache_dir
from .models.config import WorldSpec
from .models.latent_models import LatentModel, load_model, make_model
from .settings import check_count
from .training import TrainConfig, train
from .version import __version__

DATA = {"train": {"n_traj": 500, "horizon": 20, "seed": 0}, "test": {"n_traj": 500, "horizon": 20, "seed": 1}}
MOVING_BLOCK = {"name": "moving_block", "settings": {}}
# Recipes searched on in-bounds data, each model within 30 s of training on one core, and
# checked on several data seeds: the decoder-only models' fit varies with the dataset. Measured
# (reconstruction MSE; 1/5/10-step MSE; one-step exactness from unaliased x_t, the issue's >= 95%):
# AE: 1000 steps at batch 1024: rec 8.4e-3; 4000 steps at batch 256: 1.7e-3 (the paper's 2.2e-3).
# E2C: w_cons 1 keeps rec near 1e-2 whatever the steps; w_cons 0.1: rec 5.5e-3, 1-step 12e-3;
#   w_cons 0.01 lets A contract (eigenvalue 0.53) and the 5/10-step errors triple.
# AD: rollouts of 4 steps, lr 3e-3 (the earlier recipe): exact 0.79; rollouts of 8-16 worse
#   (0.52-0.68); 1-step rollouts, lr 1e-2, codebook_lr 0.1, 5500 steps: exact 0.978 on one
#   dataset, 0.78-0.79 on two others (the codebook's chart folds; more steps or batch 128 do
#   not unfold it).
# VAD: with init_log_var -1 the outcome depends on the dataset: exact 0.967 on one, 0.75 and
#   0.52-0.57 (five training seeds) on others, whose charts fold. A wide start, init_log_var 1
#   (the search sees blurred latents first and settles the chart before the variance shrinks),
#   gives 0.86-0.89 at 4500 steps and 0.92-0.95 at 6000 on three datasets; init_log_var 2:
#   0.87-0.88; w_cons 10: 0.84-0.87; 2-step rollouts: 0.88-1.00 but 40 s; batch 128 x 9000
#   steps: 0.91-0.95 in 37 s.
MODELS = {
    "ae": {"config": {}, "train": {"steps": 4000, "lr": 3e-3, "batch_size": 256}},
    "e2c": {"config": {}, "train": {"steps": 4000, "lr": 3e-3, "batch_size": 256, "w_cons": 0.1}},
    "ad": {"config": {}, "train": {"steps": 5500, "lr": 1e-2, "codebook_lr": 0.1, "w_cons": 10.0,
                                   "batch_size": 256}},
    "vad": {"config": {"init_log_var": 1.0},
            "train": {"steps": 5500, "lr": 1e-2, "codebook_lr": 0.1, "w_rec": 3.0, "w_cons": 3.0,
                      "batch_size": 256}},
}
# The full window's 20 x 20 images cost more per step: fewer steps keep each model within 30 s
# (all four still reach the goal in every trial; 4000-5500 steps fit better but take 38-48 s).
FULL_WINDOW_MODELS = {
    "ae": {"config": {}, "train": {**MODELS["ae"]["train"], "steps": 2000}},
    "e2c": {"config": {}, "train": {**MODELS["e2c"]["train"], "steps": 2000}},
    "ad": {"config": {}, "train": {**MODELS["ad"]["train"], "steps": 3500}},
    "vad": {"config": MODELS["vad"]["config"], "train": {**MODELS["vad"]["train"], "steps": 3000}},
}
ROD_DATA = {"train": {"n_traj": 500, "horizon": 10, "seed": 0}, "test": {"n_traj": 500, "horizon": 10, "seed": 1}}
# The rod recipes, measured on the 20 mm rod (LQR from 50 random starts, 20 steps, mean pose
# error in mm; each 3000-step run 45-75 s on one core):
# - without rollouts the codebook's chart folds: VAD 19.7 mm (bubbles) whatever the steps (5000),
#   the width (256), the latent size (6) or init_log_var (0); the pose is not an affine function
#   of the latent (R^2 0.01 for x). Prediction on 3-step rollouts ties each trajectory's entries
#   together: VAD 2.2 and 2.7 mm (bubbles, seeds 0 and 1); 6-step rollouts: 43 mm (gelslim).
# - VAD with init_log_var 1: gelslim 22.0 and 1.6 mm (seeds 0 and 2); init_log_var -1: bubbles
#   10.1 and 11.2, gelslim 2.9, 10.2, 9.9 (seeds 0, 1, 3). w_cons 10: gelslim 24.0.
# - Failures are the starts far off in x and theta: the pose runs into the box at y = 50 or
#   -20, where the world stops it and the linear latent model no longer holds.
# - `reproduce rod` with this recipe (seeds 0, 1, 2; 50 starts from seed 0), 20 mm rod: VAD 2.8,
#   2.6, 5.0 mm (bubbles) and 16.3, 6.6, 64.7 (gelslim); see README for every model and rod.
ROD_TRAIN = {"steps": 3000, "lr": 1e-2, "codebook_lr": 0.1, "w_rec": 3.0, "w_cons": 3.0, "batch_size": 256,
             "rollout_steps": 3}
ROD_MODELS = {
    "ae": {"config": {}, "train": {"steps": 3000, "lr": 3e-3, "batch_size": 256, "rollout_steps": 3}},
    "e2c": {"config": {}, "train": {"steps": 3000, "lr": 3e-3, "batch_size": 256, "w_cons": 0.1, "rollout_steps": 3}},
    "ad": {"config": {}, "train": ROD_TRAIN},
    "vad": {"config": {"init_log_var": 1.0}, "train": ROD_TRAIN},
}
RECIPES = {
    "moving_block": {"world": MOVING_BLOCK, "data": {**DATA, "policy": "in_bounds"}, "models": MODELS},
    "moving_block_walls": {"world": MOVING_BLOCK, "data": {**DATA, "policy": "uniform"}, "models": MODELS},
    "moving_block_full": {"world": {"name": "moving_block", "settings": {"window": "full"}},
                          "data": {**DATA, "policy": "in_bounds"}, "models": FULL_WINDOW_MODELS},
    **{f"rod_{sensor}": {"world": {"name": "rod", "settings": {"sensor": sensor, "rod_diameter_mm": 20.0,
                                                               "handle": "plain"}},
                         "data": {**ROD_DATA, "policy": "in_bounds"}, "models": ROD_MODELS}
       for sensor in ("bubbles", "gelslim")},
    **{f"rod_collar_{sensor}": {"world": {"name": "rod", "settings": {"sensor": sensor, "rod_diameter_mm": 20.0,
                                                                      "handle": "collar"}},
                                "data": {**ROD_DATA, "policy": "in_bounds"}, "models": ROD_MODELS}
       for sensor in ("bubbles", "gelslim")},
}


def default_seed() -> int:
    """The training seed of `pretrained` when none is given: $TVAD_SEED if set (a whole
    number >= 0), else 0. Read at every call, so a notebook's environment decides it."""
    value = os.environ.get("TVAD_SEED", "").strip() or "0"
    if not value.isdigit():
        raise ValueError(f"TVAD_SEED must be a whole number >= 0 (a training seed), got {value!r}")
    return int(value)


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


def recipe_data(name: str) -> tuple[Trajectories, Trajectories]:
    """The (train, test) trajectories every model of recipe `name` is trained and evaluated on."""
    env, d = recipe_env(name), known(name)["data"]
    return tuple(collect(env, d[part]["n_traj"], d[part]["horizon"], d[part]["seed"], policy=d["policy"])
                 for part in ("train", "test"))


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


def pretrained(name: str, kind: str, seed: int | None = None, progress: bool = False) -> LatentModel:
    """The model of `kind` trained by recipe `name` with training seed `seed` (default
    $TVAD_SEED, else 0), from the cache when it is there; trained by train_recipe and cached
    otherwise, with a warning naming the file when a cached one is damaged or is not this
    recipe's model. A cache folder that cannot be written is refused before any training."""
    seed = training_seed(seed)
    path = cache_path(name, kind, seed)
    if path.exists():
        try:
            model = load_model(path)
            problem = matches(model, name, kind, seed)
        except ValueError as err:
            problem = str(err)
        if problem is None:
            return model
        warnings.warn(f"retraining {path}: {problem}", stacklevel=2)
    check_cache_writable(path.parent)
    model = train_recipe(name, kind, seed, progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return model
