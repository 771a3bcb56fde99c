"""Problem set 01, aliasing: the sensed observation, the aliasing classes, the encoder floor.

Each check compares a student's function with the library's reference and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np

from .. import aliasing
from ..data import collect
from ..envs import make_env
from .grading import check_against_reference


def check_observe_state(observe_state, n: int = 40, seed: int = 0) -> None:
    """observe_state(x, y) -> (8, 12) mask must equal the moving block's observation."""
    env = make_env("moving_block")
    states = np.concatenate([[[0, 0], env.state_high, [6, 3]], env.sample_states(n, seed)])
    check_against_reference(
        observe_state, lambda x, y: env.observe([[x, y]])[0],
        [(int(x), int(y)) for x, y in states], "observe_state",
        hint="x is the column and y the row of the block's top-left cell; the block is 3 wide and "
             "12 tall; the window shows rows 6-13 and columns 4-15 of the grid.")


def _class_difference(got, want) -> str | None:
    """Compare two partitions of item indices, naming a pair of items that is misplaced."""
    try:
        got_sets = [set(int(i) for i in np.ravel(c)) for c in got]
    except (TypeError, ValueError):
        return "return a list of arrays (or lists) of item indices, one per class"
    label = {}
    for k, members in enumerate(got_sets):
        for i in members:
            if i in label:
                return f"item {i} is in two classes"
            label[i] = k
    want_sets = [set(int(i) for i in c) for c in want]
    everything = set().union(*want_sets)
    if set(label) != everything:
        missing = sorted(everything - set(label))
        return f"item {missing[0]} is in no class" if missing else \
            f"item {sorted(set(label) - everything)[0]} does not exist"
    for members in want_sets:
        first, *rest = sorted(members)
        for i in rest:
            if label[i] != label[first]:
                return f"items {first} and {i} have the same observation but you put them in different classes"
    for members in got_sets:
        first, *rest = sorted(members)
        for i in rest:
            if not any(first in w and i in w for w in want_sets):
                return f"items {first} and {i} have different observations but you put them in one class"
    return None


def check_aliasing_classes(aliasing_classes, seed: int = 0) -> None:
    """aliasing_classes(obs) must group item indices by identical observation."""
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    obs = env.observe(env.all_states())
    cases = [(obs,), (obs[rng.permutation(len(obs))],), (obs[rng.integers(0, len(obs), 50)],)]
    check_against_reference(aliasing_classes, aliasing.aliasing_classes, cases, "aliasing_classes",
                            hint="two items belong together exactly when every pixel is equal.",
                            difference=_class_difference)


def check_encoder_floor(encoder_floor, seed: int = 0) -> None:
    """encoder_floor(data, history) must equal the reference on small random datasets."""
    env = make_env("moving_block")
    cases = [(collect(env, n, 6, seed + n), k) for n in (3, 20, 80) for k in (1, 2, 3)]
    check_against_reference(
        encoder_floor, aliasing.encoder_floor, cases, "encoder_floor",
        hint="group the transitions with t >= history - 1 by their last `history` observations AND "
             "actions; predict each group's mean next observation; average the squared error over "
             "transitions and pixels.")
