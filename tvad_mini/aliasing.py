"""Aliasing analysis: which states share an observation, and what that costs any encoder.

An encoder phi(x) must give states with the same observation the same latent, so it cannot
predict their (different) futures. The *encoder floor* measures that cost on a dataset: the
smallest one-step prediction error any predictor of x_{t+1} from its inputs can reach.
"""
from __future__ import annotations

import numpy as np

from .data import Trajectories


def _rows(array) -> np.ndarray:
    """(n, ...) -> (n, D) float64, one flattened row per item."""
    array = np.asarray(array)
    if array.ndim < 2:
        raise ValueError(f"expected a batch of arrays (n, ...), got shape {array.shape}")
    return array.reshape(len(array), -1).astype(np.float64)


def group_ids(keys) -> np.ndarray:
    """Label identical rows of `keys` (n, ...) with the same integer, (n,) int64.

    Labels are numbered in order of first appearance.
    """
    rows = np.ascontiguousarray(_rows(keys) + 0.0)  # + 0.0 turns -0.0 into 0.0
    as_bytes = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
    _, first, inverse = np.unique(as_bytes, return_index=True, return_inverse=True)
    rank = np.empty_like(first)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[inverse.ravel()]


def aliasing_classes(obs) -> list[np.ndarray]:
    """Group items by identical observation.

    obs: (n, *obs_shape). Returns a list of index arrays, one per distinct observation,
    ordered by first appearance; a class with more than one index is aliased.
    """
    ids = group_ids(obs)
    order = np.argsort(ids, kind="stable")
    return np.split(order, np.flatnonzero(np.diff(ids[order])) + 1)


def aliased_mask(obs) -> np.ndarray:
    """(n,) bool: True where another item has exactly the same observation."""
    ids = group_ids(obs)
    return np.bincount(ids)[ids] > 1


def aliased_in_world(env, obs) -> np.ndarray:
    """(n,) bool: True where an observation (n, *obs_shape) is shared by several states of the
    discrete world `env` (unlike aliased_mask, which compares the items with each other)."""
    world = env.observe(env.all_states())
    ids = group_ids(np.concatenate([world, np.asarray(obs, dtype=world.dtype)]))
    counts = np.bincount(ids[:len(world)], minlength=ids.max() + 1)
    return counts[ids[len(world):]] > 1


def aliased_with(env, state) -> np.ndarray:
    """Every other state of the discrete world `env` whose observation equals that of
    `state` (state_dim,), (m, state_dim)."""
    states = env.all_states()
    same = np.all((env.observe(states) == env.observe(np.atleast_2d(state))).reshape(len(states), -1), axis=1)
    same &= np.any(states != np.asarray(state), axis=1)
    return states[same]


def aliased_fraction(obs) -> float:
    """Fraction of items whose observation is shared with another item."""
    return float(aliased_mask(obs).mean())


def encoder_floor(data: Trajectories, history: int = 1, first_step: int | None = None) -> float:
    """The smallest per-pixel MSE of any predictor of x_{t+1} from the last `history`
    observations and actions (x_{t-k+1..t}, u_{t-k+1..t}), on this dataset.

    The best such predictor is the mean of x_{t+1} over all transitions with identical inputs,
    so the floor is the mean squared distance of x_{t+1} to that group mean. Transitions are
    those with t >= first_step (default history - 1, the first with a full history).
    """
    if history < 1:
        raise ValueError(f"history must be >= 1, got {history}")
    first_step = history - 1 if first_step is None else first_step
    if first_step < history - 1 or first_step >= data.horizon:
        raise ValueError(f"first_step must be in [{history - 1}, {data.horizon - 1}], got {first_step}")
    n, steps = data.n_traj, data.horizon - first_step
    t = np.arange(first_step, data.horizon)
    obs = data.obs.reshape(n, data.horizon + 1, -1)
    window = [obs[:, t - lag] for lag in range(history)] + [data.actions[:, t - lag] for lag in range(history)]
    keys = np.concatenate(window, axis=-1).reshape(n * steps, -1)
    targets = obs[:, t + 1].reshape(n * steps, -1).astype(np.float64)
    ids = group_ids(keys)
    counts = np.bincount(ids)
    means = np.zeros((len(counts), targets.shape[1]))
    np.add.at(means, ids, targets)
    means /= counts[:, None]
    return float(np.mean((targets - means[ids]) ** 2))


def encoder_floor_curve(data: Trajectories, max_history: int = 5) -> np.ndarray:
    """encoder_floor for history 1..max_history on the same transitions (t >= max_history-1),
    so the values are comparable and can only fall. Returns (max_history,)."""
    return np.array([encoder_floor(data, k, first_step=max_history - 1) for k in range(1, max_history + 1)])


def diverging_pairs(env, actions=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every aliased pair of a discrete world with diverging futures: states s1 != s2 whose
    shared observation shows contact (is not blank), and an action u that moves both without a
    wall stopping either, after which their observations differ.

    actions: candidate actions (m, action_dim), default every integer action of the box.
    Returns pairs (P, 2, state_dim), actions (P, action_dim) and the number of pixels in which
    the two next observations differ (P,), one row per (pair, action).
    """
    if actions is None:
        grid = [np.arange(lo, hi + 1) for lo, hi in zip(env.action_low.astype(int), env.action_high.astype(int))]
        actions = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, env.action_dim)
    actions = np.asarray(actions, dtype=np.float64)
    states = env.all_states()
    obs = env.observe(states)
    pairs = np.array([(a, b) for members in aliasing_classes(obs) if obs[members[0]].any()
                      for k, a in enumerate(members) for b in members[k + 1:]], dtype=np.int64).reshape(-1, 2)
    starts = np.repeat(states[pairs.ravel()], len(actions), axis=0)                   # (2 * P * m, ds)
    moves = np.tile(actions, (2 * len(pairs), 1))
    after = env.step(starts, moves)
    free = np.all(after == starts + env.applied_actions(moves), axis=1).reshape(len(pairs), 2, len(actions)).all(1)
    seen = env.observe(after).reshape(len(pairs), 2, len(actions), -1)
    differ = np.where(free, (seen[:, 0] != seen[:, 1]).sum(-1), 0)                    # (P, m) pixels
    p, a = np.nonzero(differ)
    return states[pairs[p]], actions[a], differ[p, a]


def diverging_pair(env, actions=None) -> tuple[np.ndarray, np.ndarray]:
    """The clearest of the diverging_pairs (the paper's Fig. 4): the first whose next
    observations differ in the most pixels. Returns (pair (2, state_dim), u (action_dim,));
    ValueError if there is none."""
    pairs, moves, differ = diverging_pairs(env, actions)
    if len(pairs) == 0:
        raise ValueError("no aliased pair of states has diverging futures under these actions")
    best = int(np.argmax(differ))
    return pairs[best], moves[best]


def history_oracle_hits(env, data: Trajectories, index, n_actions: int = 3) -> np.ndarray:
    """What a predictor that knows the world's true dynamics can do (discrete worlds).

    For trajectories `index` of `data`: keep every state consistent with x_0..x_{n_actions}
    under u_0..u_{n_actions - 1} (a Bayes filter with a uniform prior over env.all_states()),
    predict x_{n_actions + 1} as the most common next observation among them after
    u_{n_actions}, and return (len(index),) bool: that prediction is right in every pixel.
    """
    index = np.asarray(index)
    states = env.all_states()
    m, s = len(index), len(states)
    current = np.repeat(states[None], m, axis=0).reshape(m * s, -1)                 # every hypothesis, (m*s, ds)
    consistent = np.ones(m * s, dtype=bool)
    for t in range(n_actions + 1):
        seen = np.repeat(data.obs[index, t], s, axis=0)
        consistent &= np.all(env.observe(current) == seen, axis=(1, 2))
        current = env.step(current, np.repeat(data.actions[index, t], s, axis=0))
    consistent = consistent.reshape(m, s)
    predicted = env.observe(current).reshape(m, s, -1)
    truth = data.obs[index, n_actions + 1].reshape(m, 1, -1)
    right = np.all(predicted == truth, axis=2)                                    # (m, s): this hypothesis would be right
    ids = group_ids(predicted.reshape(m * s, -1)).reshape(m, s)
    votes = np.zeros((m, ids.max() + 1))
    np.add.at(votes, (np.repeat(np.arange(m), s), ids.ravel()), consistent.ravel())
    return right[np.arange(m), np.argmax(np.where(consistent, votes[np.arange(m)[:, None], ids], -1), axis=1)]


# Continuous worlds: two states alias when their observations differ by less than eps in
# max-abs over all pixels while the states differ by at least the world's `distinct` step.

ALIAS_EPS = 0.01


def matching(env, state, candidates, eps: float = ALIAS_EPS) -> np.ndarray:
    """(m,) bool: which candidate states (m, state_dim) look like `state` (state_dim,), their
    observations within eps of its observation in max-abs over all pixels."""
    seen = env.observe(np.atleast_2d(state)).reshape(1, -1)
    return np.abs(env.observe(candidates).reshape(len(candidates), -1) - seen).max(axis=1) < eps


def scan_line(env, axis: int) -> np.ndarray:
    """The values of coordinate `axis` an aliasing scan visits: its whole range at the world's
    scan_step, (G,)."""
    if axis not in range(env.state_dim):
        raise ValueError(f"axis must be one of {list(range(env.state_dim))} (a coordinate of the state), got {axis!r}")
    low, high, step = env.state_low[axis], env.state_high[axis], env.scan_step[axis]
    return np.linspace(low, high, int(round((high - low) / step)) + 1)


def lines_through(env, states, axis: int) -> np.ndarray:
    """Each state (n, state_dim) moved to every value of scan_line(env, axis),
    (n, G, state_dim)."""
    line = scan_line(env, axis)
    moved = np.repeat(np.asarray(states, dtype=np.float64)[:, None], len(line), axis=1)
    moved[:, :, axis] = line
    return moved


def axis_aliasing(env, states, axis: int, eps: float = ALIAS_EPS, chunk: int = 50) -> np.ndarray:
    """(n,) bool: which states (n, state_dim) of a continuous world share their observation
    with another state on the line through them along coordinate `axis` (every value of
    scan_line(env, axis) at least env.distinct[axis] away from their own)."""
    states = np.asarray(states, dtype=np.float64)
    out = np.empty(len(states), dtype=bool)
    for start in range(0, len(states), chunk):
        batch = states[start:start + chunk]
        moved = lines_through(env, batch, axis)                                  # (b, G, ds)
        own = env.observe(batch).reshape(len(batch), 1, -1)
        seen = env.observe(moved.reshape(-1, env.state_dim)).reshape(*moved.shape[:2], -1)
        alike = np.abs(seen - own).max(axis=2) < eps
        distinct = np.abs(moved[:, :, axis] - batch[:, axis, None]) >= env.distinct[axis]
        out[start:start + chunk] = np.any(alike & distinct, axis=1)
    return out


def sharing_poses(env, state, eps: float = ALIAS_EPS) -> np.ndarray:
    """Every pose on the scan lines through `state` (state_dim,) of a continuous world, at least
    env.distinct away from it in the coordinate that moved, whose observation is within eps of
    its own (the poses a sensor cannot tell from it), (m, state_dim)."""
    state = np.asarray(state, dtype=np.float64)
    found = []
    for axis in range(len(state)):
        moved = lines_through(env, state[None], axis)[0]
        moved = moved[np.abs(moved[:, axis] - state[axis]) >= env.distinct[axis]]
        found.append(moved[matching(env, state, moved, eps)])
    return np.concatenate(found)
