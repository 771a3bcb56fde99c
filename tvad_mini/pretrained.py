"""Reference recipes and cached pretrained models: `pretrained(task, kind)`.

A recipe fixes the data (paper appendix B.2 and Table 1: models train on 500 random
trajectories of 20 steps and are evaluated on 500 other test trajectories), each model's config and its training options. A trained
model is cached under $TVAD_CACHE (else ~/.cache/tvad_mini), in a file named by a hash of
the recipe and the library version, so a changed recipe never reuses a stale model.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .data import Trajectories, collect
from .envs import make_env
from .files import cache_dir
from .models.latent_models import LatentModel, load_model, make_model
from .train import TrainConfig, train
from .version import __version__

DATA = {"train": {"n_traj": 500, "horizon": 20, "seed": 0}, "test": {"n_traj": 500, "horizon": 20, "seed": 1}}
ENCODER_TRAINING = {"steps": 1000, "lr": 3e-3}
RECIPES = {
    "moving_block": {
        "world": {"name": "moving_block", "settings": {}},
        "data": DATA,
        "models": {
            "ae": {"config": {}, "train": ENCODER_TRAINING},
            "e2c": {"config": {}, "train": ENCODER_TRAINING},
            "ad": {"config": {}, "train": {"steps": 2000, "lr": 3e-3, "codebook_lr": 0.05, "w_cons": 10.0,
                                           "rollout_steps": 4, "batch_size": 512}},
            # measured (codebook entries decoded exactly / aliased-start tracking accuracy):
            # init_log_var -4, 1400 steps, w_cons 10: 0.43 / ~0.60; init_log_var -2: 0.68 / 0.62;
            # -1: 0.73 / 0.63; -1 with 2000 steps, w_cons 3 and w_rec 3: 0.84 / 0.67. A wider
            # posterior and a reconstruction weight above the consistency weight fit the decoder
            # best; w_cons 30 or rollouts of 8 steps were worse.
            "vad": {"config": {"init_log_var": -1.0},
                    "train": {"steps": 2000, "lr": 1e-2, "codebook_lr": 0.1, "w_rec": 3.0, "w_cons": 3.0,
                              "rollout_steps": 4, "batch_size": 512}},
        },
        "seed": 0,
    },
}


def recipe(task: str, kind: str) -> dict:
    """The world, data, model config, training options and seed of `task` for model `kind`."""
    if task not in RECIPES:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(RECIPES)}")
    models = RECIPES[task]["models"]
    if kind not in models:
        raise ValueError(f"unknown model kind {kind!r} for task {task!r}; expected one of {list(models)}")
    task_recipe = RECIPES[task]
    return {"task": task, "kind": kind, "world": task_recipe["world"], "data": task_recipe["data"],
            "seed": task_recipe["seed"], **models[kind]}


def recipe_env(task: str):
    """The world every model of `task` is made for."""
    if task not in RECIPES:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(RECIPES)}")
    world = RECIPES[task]["world"]
    return make_env(world["name"], **world["settings"])


def recipe_data(task: str) -> tuple[Trajectories, Trajectories]:
    """The (train, test) trajectories every model of `task` is trained and evaluated on."""
    if task not in RECIPES:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(RECIPES)}")
    env, d = recipe_env(task), RECIPES[task]["data"]
    return tuple(collect(env, d[part]["n_traj"], d[part]["horizon"], d[part]["seed"]) for part in ("train", "test"))


def cache_path(task: str, kind: str) -> Path:
    """The model file for this recipe and library version."""
    key = json.dumps({"recipe": recipe(task, kind), "version": __version__}, sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    return cache_dir() / f"{task}-{kind}-{digest}.pt"


def pretrained(task: str, kind: str, progress: bool = False) -> LatentModel:
    """The model of `kind` trained with `task`'s reference recipe, from the cache when it
    is there (trained and cached otherwise, also when the cached file is unreadable)."""
    spec, path = recipe(task, kind), cache_path(task, kind)
    if path.exists():
        try:
            return load_model(path)
        except ValueError:
            pass  # a damaged cache file: retrain and overwrite it
    train_data, _ = recipe_data(task)
    model = make_model(kind, recipe_env(task), **spec["config"])
    train(model, train_data, seed=spec["seed"], progress=progress, config=TrainConfig.make(**spec["train"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    return model
