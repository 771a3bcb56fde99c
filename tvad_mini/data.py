"""Random-action trajectories of a world, and their storage as .npz files."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .envs.base import Env, as_rng
from .files import atomic_write
from .settings import check_count


@dataclass(frozen=True)
class Trajectories:
    """N trajectories of T steps.

    states  (N, T+1, state_dim)
    obs     (N, T+1, *obs_shape) float32
    actions (N, T, action_dim)
    """

    states: np.ndarray
    obs: np.ndarray
    actions: np.ndarray

    def __post_init__(self):
        shapes = [np.shape(a) for a in (self.states, self.obs, self.actions)]
        if len(shapes[0]) != 3 or len(shapes[1]) < 2 or len(shapes[2]) != 3 \
                or shapes[1][:2] != shapes[0][:2] or shapes[2][:2] != (shapes[0][0], shapes[0][1] - 1):
            raise ValueError(
                "Trajectories needs states (N, T+1, ds), obs (N, T+1, ...) and actions (N, T, du); "
                f"got states {shapes[0]}, obs {shapes[1]}, actions {shapes[2]}")

    @property
    def n_traj(self) -> int:
        return self.states.shape[0]

    @property
    def horizon(self) -> int:
        return self.actions.shape[1]

    def __len__(self) -> int:
        return self.n_traj

    def __getitem__(self, index) -> "Trajectories":
        """A subset of trajectories (index: slice, int array or bool mask)."""
        index = np.arange(self.n_traj)[index]
        index = np.atleast_1d(index)
        return Trajectories(self.states[index], self.obs[index], self.actions[index])

    def split(self, test_fraction: float = 0.2, seed: int = 0) -> tuple["Trajectories", "Trajectories"]:
        """Shuffle trajectories with `seed` and return (train, test)."""
        if not 0 < test_fraction < 1:
            raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
        order = np.random.default_rng(seed).permutation(self.n_traj)
        n_test = max(1, int(round(test_fraction * self.n_traj)))
        return self[order[n_test:]], self[order[:n_test]]

    def save(self, path) -> None:
        """Write an .npz file atomically (files.atomic_write)."""
        with atomic_write(path) as file:
            np.savez_compressed(file, states=self.states, obs=self.obs, actions=self.actions)

    @classmethod
    def load(cls, path) -> "Trajectories":
        """Read a file written by `save`; FileNotFoundError if missing, ValueError if it is not one."""
        try:
            with np.load(path, allow_pickle=False) as f:
                arrays = {name: f[name] for name in f.files}
        except FileNotFoundError:
            raise
        except Exception as err:      # zip, zlib, and the header parser's errors (a TokenError, too) all mean "damaged"
            raise ValueError(f"{path} is not a readable Trajectories file: {type(err).__name__}: {err}") from err
        missing = {"states", "obs", "actions"} - set(arrays)
        if missing:
            raise ValueError(f"{path} is not a Trajectories file: missing {sorted(missing)}")
        return cls(arrays["states"], arrays["obs"], arrays["actions"])


POLICIES = ("in_bounds", "uniform")


def collect(env: Env, n_traj: int, horizon: int, seed: int = 0, policy: str = "in_bounds") -> Trajectories:
    """Roll out `n_traj` trajectories of `horizon` random actions from random states.

    policy "in_bounds": each action is uniform among those that keep the state inside its
    bounds (env.sample_actions_in_bounds), so no step is stopped by a wall, which linear
    latent dynamics could not represent; "uniform": actions uniform in the whole box, and
    the world clips. All trajectories advance together, one batched `env.step` per time step.
    """
    if not isinstance(env, Env):
        raise ValueError(f"env must be a world made by tv.make_env, got {type(env).__name__} {env!r}")
    check_count("n_traj", n_traj)
    check_count("horizon", horizon)
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    rng = as_rng(seed, "seed")
    states = [env.sample_states(n_traj, rng)]
    actions = []
    for _ in range(horizon):
        if policy == "in_bounds":
            actions.append(env.sample_actions_in_bounds(states[-1], rng))
        else:
            actions.append(env.sample_actions(n_traj, rng))
        states.append(env.step(states[-1], actions[-1]))
    states = np.stack(states, axis=1)
    obs = env.observe(states.reshape(-1, env.state_dim)).reshape(n_traj, horizon + 1, *env.obs_shape)
    return Trajectories(states, obs, np.stack(actions, axis=1))
