"""Ideal controllers: bounds on what aliasing lets any controller do.

They know the world's true dynamics and differ only in what they are told. Each acts as the
oracle would, u = goal - s (the world clips it to the action box and, on the moving block,
rounds it), on one member of its belief:

- knows "state": the state itself (the oracle);
- knows "observation": the class of the current observation, every state whose observation is
  within ALIAS_EPS of it (the *perfect encoder*: the best any memoryless encoder-based
  controller can do, since an encoder gives the whole class one latent);
- knows "history": the states consistent with every observation and applied action so far
  under the true dynamics (the *perfect filter*: the best a model with history can do).

The member acted on is the one nearest the goal ("nearest") or the members' mean ("mean"):
a belief with members on both sides of the goal has its mean on the goal, and then the
controller does nothing.
"""
from __future__ import annotations

import numpy as np

from .aliasing import ALIAS_EPS
from .settings import check_count
from .trials import Trials, starts_and_goals

KNOWS = ("state", "observation", "history")
REPRESENTATIVES = ("nearest", "mean")


def alike(env, states, candidates, eps: float = ALIAS_EPS, chunk: int = 20_000) -> np.ndarray:
    """(n, m) bool: which candidates (n, m, state_dim) look like their row's state (n, state_dim),
    their observations within eps of its own in max-abs over all pixels (exactly equal for a
    binary observation); observed at most `chunk` candidates at a time."""
    n, m = candidates.shape[:2]
    seen = env.observe(states).reshape(n, 1, -1)
    out = np.empty((n, m), dtype=bool)
    rows = max(1, chunk // max(m, 1))
    for start in range(0, n, rows):
        block = candidates[start:start + rows]
        obs = env.observe(block.reshape(-1, env.state_dim)).reshape(len(block), m, -1)
        out[start:start + rows] = np.abs(obs - seen[start:start + rows]).max(axis=2) < eps
    return out


class IdealController:
    """An ideal controller for n trials at once (see the module): `reset(states, goals)`, then
    `act()` and `observe(actions, states)` in turn. Its belief is `candidates` (n, m, state_dim)
    with `members` (n, m) bool; `seed` breaks ties between members equally near the goal."""

    def __init__(self, env, knows: str = "observation", representative: str = "nearest", seed: int = 0):
        if knows not in KNOWS:
            raise ValueError(f"knows must be one of {KNOWS}, got {knows!r}")
        if representative not in REPRESENTATIVES:
            raise ValueError(f"representative must be one of {REPRESENTATIVES}, got {representative!r}")
        check_count("seed", seed, minimum=0)
        self.env, self.knows, self.representative = env, knows, representative
        self.rng = np.random.default_rng(seed)
        self.goals = self.candidates = self.members = None

    def reset(self, states, goals) -> None:
        """Start n trials at `states` towards `goals`, each (n, state_dim)."""
        states, goals = np.asarray(states, dtype=np.float64), np.asarray(goals, dtype=np.float64)
        self.env.pose_error(states, goals)                              # validates both
        self.goals = goals
        self.believe(states)

    def believe(self, states) -> None:
        """Belief from the current state alone: itself, or its observation's class."""
        if self.knows == "state":
            self.candidates, self.members = states[:, None].copy(), np.ones((len(states), 1), bool)
        else:
            self.candidates = np.array(self.env.class_candidates(states), dtype=np.float64)
            self.members = alike(self.env, states, self.candidates)

    def observe(self, actions, states) -> None:
        """The actions (n, action_dim) the world applied and the states (n, state_dim) they led
        to: the filter moves its members by the true dynamics and keeps those that look like the
        new state; the others forget the past."""
        if self.knows != "history":
            return self.believe(np.asarray(states, dtype=np.float64))
        rows, cols = np.nonzero(self.members)
        moved = self.env.step(self.candidates[rows, cols], np.asarray(actions)[rows])
        self.candidates[rows, cols] = moved
        seen = self.env.observe(np.asarray(states))
        same = np.abs(self.env.observe(moved) - seen[rows]).reshape(len(rows), -1).max(axis=1) < ALIAS_EPS
        self.members[rows, cols] = same

    def believed(self) -> np.ndarray:
        """The member each trial acts on, (n, state_dim)."""
        if self.members is None:
            raise RuntimeError("call reset(states, goals) before act()")
        n, m = self.members.shape
        if self.representative == "mean":
            weights = self.members / self.members.sum(axis=1, keepdims=True)
            return np.einsum("nm,nmd->nd", weights, self.candidates)
        errors = np.full((n, m), np.inf)
        rows, cols = np.nonzero(self.members)
        errors[rows, cols] = self.env.pose_error(self.candidates[rows, cols], self.goals[rows])
        ties = self.rng.random((n, m))                                  # among the nearest, one at random
        nearest = np.lexsort((ties, errors), axis=1)[:, 0] if m > 1 else np.zeros(n, int)
        return self.candidates[np.arange(n), nearest]

    def act(self) -> np.ndarray:
        """The oracle's move for the member acted on, goal - s, (n, state_dim) (the world clips it)."""
        return self.goals - self.believed()


def ideal_closed_loop(env, knows: str, start_states, goal_states, steps: int = 10, seed: int = 0,
                      representative: str = "nearest") -> Trials:
    """Drive every start state (n, state_dim) towards its goal for `steps` steps, all trials at
    once, with the IdealController that `knows` the state, the observation or the history.
    Trials' trajectory: states (n, T+1, ds), actions (n, T, da) as applied, believed (n, T, ds)
    the member acted on, sizes (n, T) the belief's size, sets (n, T, m, ds) its members (NaN
    elsewhere)."""
    starts, goals = np.asarray(start_states, dtype=np.float64), np.asarray(goal_states, dtype=np.float64)
    if starts.shape != goals.shape:
        raise ValueError(f"start_states and goal_states must have the same shape, got {starts.shape} and {goals.shape}")
    if len(starts) == 0:
        raise ValueError("start_states must hold at least one state, got none")
    check_count("steps", steps)
    agent = IdealController(env, knows, representative, seed)
    agent.reset(starts, goals)
    states, actions, believed, sizes, sets = [starts], [], [], [], []
    for _ in range(steps):
        believed.append(agent.believed())
        sizes.append(agent.members.sum(axis=1))
        sets.append(np.where(agent.members[..., None], agent.candidates, np.nan))
        u = env.applied_actions(goals - believed[-1])
        states.append(env.step(states[-1], u))
        actions.append(u)
        agent.observe(u, states[-1])
    trajectory = {"states": np.stack(states, 1), "actions": np.stack(actions, 1), "believed": np.stack(believed, 1),
                  "sizes": np.stack(sizes, 1), "sets": np.stack(sets, 1)}
    n = len(starts)
    return Trials(states[-1], env.pose_error(states[-1], goals), np.full(n, steps), [None] * n, steps, trajectory)


def ideal_control_trials(env, knows: str, n_trials: int, steps: int, seed: int = 0,
                         representative: str = "nearest") -> Trials:
    """A world's control protocol with an ideal controller: ideal_closed_loop from
    starts_and_goals(env, n_trials, seed) for `steps` steps."""
    return ideal_closed_loop(env, knows, *starts_and_goals(env, n_trials, seed), steps, seed, representative)


def beliefs_along(env, states, actions) -> dict:
    """What the ideal controllers would believe along given trajectories: states (n, T+1, ds)
    and the actions the world applied (n, T, da). Returns {"class": the perfect encoder's
    belief, "filter": the perfect filter's told these actions}, each (n, T+1, m, ds) with NaN
    outside the belief."""
    states, actions = np.asarray(states, dtype=np.float64), np.asarray(actions, dtype=np.float64)
    if states.ndim != 3 or actions.shape[:2] != (len(states), states.shape[1] - 1):
        raise ValueError(f"states (n, T+1, ds) and actions (n, T, da) must belong together, got {states.shape} "
                         f"and {actions.shape}")
    beliefs = {}
    for name, knows in (("class", "observation"), ("filter", "history")):
        agent, sets = IdealController(env, knows), []
        agent.reset(states[:, 0], states[:, 0])
        for t in range(states.shape[1]):
            if t:
                agent.observe(actions[:, t - 1], states[:, t])
            sets.append(np.where(agent.members[..., None], agent.candidates, np.nan))
        beliefs[name] = np.stack(sets, 1)
    return beliefs


def nearest_candidates(env, imprints, state) -> np.ndarray:
    """For each imprint (k, *obs_shape), e.g. a model's decoded latents, the state among
    env.class_candidates(state) whose observation is nearest it (least squares): where along the
    reference set the model places it, (k, state_dim)."""
    candidates = np.asarray(env.class_candidates(np.atleast_2d(state)))[0]
    seen = env.observe(candidates).reshape(len(candidates), -1)
    imprints = np.asarray(imprints, dtype=np.float32).reshape(len(imprints), -1)
    distances = (imprints ** 2).sum(1)[:, None] - 2 * imprints @ seen.T + (seen ** 2).sum(1)[None]
    return candidates[np.argmin(distances, axis=1)]
