"""Problem set 08, when aliasing costs control: the perfect encoder's action, one update of the
perfect filter, the cost table that splits an encoder's loss into information and model, and
the chart measure's R^2 over the trajectories that show a coordinate.

Each check compares a student's function with the library's (tvad_mini.ideal) and raises
CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np

from ..analysis.chart import affine_r2
from ..envs import make_env
from ..ideal import IdealController
from .grading import CheckFailed, check_against_reference, describe_difference


def encoder_cases(seed: int) -> list:
    """(env, state, goal) cases whose class has several members, the true state not the nearest."""
    rng = np.random.default_rng(seed)
    block, collar = make_env("moving_block"), make_env("rod", sensor="bubbles", handle="collar")
    cases = [(block, np.array([0.0, 0.0]), np.array([10.0, 4.0])), (block, np.array([17.0, 8.0]), np.array([5.0, 2.0])),
             (collar, np.array([0.0, 45.0, 0.0]), collar.goal_state), (collar, np.array([3.0, -50.0, 0.2]), collar.goal_state)]
    cases += [(block, block.sample_states(1, rng)[0].astype(float), block.unaliased_states()[k].astype(float))
              for k in rng.integers(0, len(block.unaliased_states()), 3)]
    return cases


def check_perfect_encoder_action(perfect_encoder_action, seed: int = 0) -> None:
    """perfect_encoder_action(env, state, goal) -> u (state_dim,) must be goal - m for a member m
    of the state's class (env.class_candidates whose observations are alike) nearest the goal."""
    for env, state, goal in encoder_cases(seed):
        u = np.asarray(perfect_encoder_action(env, state, goal), dtype=float)
        if u.shape != state.shape:
            raise CheckFailed(f"perfect_encoder_action(..., state={state.tolist()}, ...) has shape {u.shape}, "
                              f"expected {state.shape}: one action, as many numbers as the state")
        agent = IdealController(env, "observation")
        agent.reset(state[None], goal[None])
        members = agent.candidates[0][agent.members[0]]
        errors = env.pose_error(members, np.repeat(goal[None], len(members), 0))
        acted_on = goal - u
        in_class = np.abs(members - acted_on).max(axis=1) < 1e-6
        clipped = np.abs(env.applied_actions(goal - members) - u).max(axis=1) < 1e-6
        if not in_class.any() and clipped.any():
            raise CheckFailed(
                f"perfect_encoder_action(state={state.tolist()}, goal={goal.tolist()}) returns {u.round(3).tolist()}, "
                "the action clipped to the action box. Return goal - member unclipped: the world clips the action "
                "itself, and the check reads the member you acted on from goal - action.")
        if not in_class.any():
            mean = np.allclose(acted_on, members.mean(axis=0), atol=1e-6)
            raise CheckFailed(
                f"perfect_encoder_action(state={state.tolist()}, goal={goal.tolist()}) acts on {acted_on.round(3).tolist()}, "
                "which is not a member of the state's class" + (": it is the class's mean. Act on the member "
                "nearest the goal instead (a mean of members on both sides of the goal sits on the goal)." if mean
                else ". Find the class with env.class_candidates and tvad_mini.ideal.alike, then act on a member."))
        if errors[in_class].min() > errors.min() + 1e-9:
            truth = np.allclose(acted_on, state, atol=1e-6)
            raise CheckFailed(
                f"perfect_encoder_action(state={state.tolist()}, goal={goal.tolist()}) acts on a member "
                f"{errors[in_class].min():.3g} from the goal, but one lies {errors.min():.3g} from it"
                + (": you acted on the true state, which the encoder cannot know." if truth else
                   ". Pick the member with the smallest env.pose_error to the goal."))
    print(f"Correct: perfect_encoder_action acts on a class member nearest the goal in all "
          f"{len(encoder_cases(seed))} test cases.")


def filter_cases(seed: int) -> list:
    """(env, candidates, members, action, new_state) cases: a belief after one step of a trial."""
    rng = np.random.default_rng(seed)
    cases = []
    for env, start, action, jitter in (
            (make_env("moving_block"), [0.0, 0.0], [3.0, 2.0], 0.0),
            (make_env("moving_block"), [16.0, 5.0], [-2.0, 1.0], 0.0),
            (make_env("rod", sensor="gelslim", handle="collar"), [1.0, 40.0, 0.1], [0.0, -5.0, 0.0], 0.5),
            (make_env("rod", sensor="bubbles", handle="collar"), [0.0, -45.0, 0.0], [0.0, 5.0, 0.0], 0.5)):
        agent = IdealController(env, "history")
        start = np.array([start])
        agent.reset(start, start)
        first = np.array([action]) + rng.uniform(-jitter, jitter, size=(1, len(action)))
        moved = env.step(start, first)
        agent.observe(env.applied_actions(first), moved)             # a belief one step old: some candidates dropped
        second = env.applied_actions(np.array([action]))
        cases.append((env, agent.candidates[0].copy(), agent.members[0].copy(), second[0], env.step(moved, second)[0]))
    return cases


def reference_filter_update(env, candidates, members, action, new_state):
    agent = IdealController(env, "history")
    agent.candidates, agent.members = candidates[None].copy(), members[None].copy()
    agent.observe(action[None], new_state[None])
    return agent.candidates[0], agent.members[0]


def check_filter_update(filter_update, seed: int = 0) -> None:
    """filter_update(env, candidates (m, ds), members (m,) bool, action (da,), new_state (ds,)) ->
    (candidates, members): each member moved by the true dynamics (env.step), kept only if its new
    observation looks like new_state's (tvad_mini.ideal.alike); states already ruled out stay out."""
    def student(env, candidates, members, action, new_state):
        moved, kept = filter_update(env, candidates.copy(), members.copy(), action.copy(), new_state.copy())
        return np.asarray(moved, dtype=float), np.asarray(kept, dtype=bool), members

    def reference(env, candidates, members, action, new_state):
        return (*reference_filter_update(env, candidates, members, action, new_state), members)

    def difference(got, want):
        (moved, kept, before), (want_moved, want_kept, _) = got, want
        if kept.shape != want_kept.shape:
            return f"members has shape {kept.shape}, expected {want_kept.shape}"
        extra = kept & ~want_kept
        if np.any(extra & ~before):
            return f"{extra.sum()} state(s) ruled out before are members again, but a state ruled out stays out"
        if extra.any():
            return (f"{extra.sum()} state(s) are kept whose observation after the action differs from the new one "
                    "(compare the observations of the moved candidates)")
        if np.any(want_kept & ~kept):
            return f"{(want_kept & ~kept).sum()} consistent state(s) are dropped"
        return describe_difference(moved[want_kept], want_moved[want_kept])

    check_against_reference(student, reference, filter_cases(seed), "filter_update", difference=difference,
                            hint="a member moves as the world moves it under the action that was applied; it "
                                 "stays possible only if its observation then looks like the new state's.")


def reference_costs(reached: dict) -> dict:
    return {"information": reached["state"] - reached["observation"], "model": reached["observation"] - reached["learned"],
            "memory": reached["history"] - reached["observation"]}


def check_aliasing_costs(aliasing_costs, seed: int = 0) -> None:
    """aliasing_costs(reached) -> {"information", "model", "memory"} from the shares of trials that
    reached the goal {"state", "observation", "history", "learned"} (the oracle, the perfect encoder,
    the perfect filter, a learned encoder): what the observation lacks, what the model loses on top,
    and what memory wins back."""
    rng = np.random.default_rng(seed)
    cases = [({"state": 1.0, "observation": 0.87, "history": 1.0, "learned": 0.09},)]
    for _ in range(4):
        learned, observation = np.sort(rng.uniform(0, 1, 2))
        cases.append(({"state": 1.0, "observation": float(observation), "history": float(rng.uniform(observation, 1)),
                       "learned": float(learned)},))
    keys = ("information", "model", "memory")

    def difference(got, want):
        if not isinstance(got, dict) or set(got) != set(keys):
            return f"it must return a dict with the keys {keys}, got {got!r}"
        for key in keys:
            problem = describe_difference(got[key], want[key])
            if problem is not None:
                return f'its "{key}" is wrong: {problem}'
        return None

    check_against_reference(aliasing_costs, reference_costs, cases, "aliasing_costs", difference=difference,
                            hint="each cost is the gap between two of the shares: the controller told more minus "
                                 "the one told less.")


def chart_cases(seed: int) -> list:
    """(latents (C, n_z), values (C,), seen (C,) bool, n_traj) cases in which the R^2 over the
    trajectories that show the coordinate differs from that over every entry, over the shown
    entries alone, and from a fit without a constant term."""
    rng = np.random.default_rng(seed)
    cases = []
    for n_traj, t1, n_z in ((30, 11, 3), (50, 6, 4), (20, 21, 2)):
        latents = rng.normal(size=(n_traj, t1, n_z))
        values = 3.0 + latents @ rng.normal(size=n_z)                   # an affine chart, shifted
        shows = np.arange(n_traj) % 2 == 0                              # half the trajectories show it at some step
        seen = shows[:, None] & (rng.uniform(size=(n_traj, t1)) < 0.3)
        seen[shows, rng.integers(0, t1, shows.sum())] = True
        noise = np.where(seen, 0.3, np.where(shows[:, None], 1.0, 3.0))   # the chart is worst where nothing shows
        values = values + noise * rng.normal(size=(n_traj, t1))
        cases.append((latents.reshape(-1, n_z), values.ravel(), seen.ravel(), n_traj))
    return cases


def shown_trajectories(seen, n_traj: int) -> np.ndarray:
    """seen (C,) bool in trajectory order -> (C,) bool: the entry's trajectory shows the coordinate at some step."""
    return np.repeat(np.asarray(seen).reshape(n_traj, -1).any(axis=1), len(seen) // n_traj)


def reference_trajectory_r2(latents, values, seen, n_traj):
    whole = shown_trajectories(seen, n_traj)
    return affine_r2(latents[whole], values[whole])


def linear_r2(latents, values) -> float:
    """R^2 of a least-squares fit without a constant term (a plausible slip)."""
    fit, *_ = np.linalg.lstsq(latents, values, rcond=None)
    return float(1.0 - ((values - latents @ fit) ** 2).sum() / ((values - values.mean()) ** 2).sum())


def check_trajectory_r2(trajectory_r2, seed: int = 0) -> None:
    """trajectory_r2(latents (C, n_z), values (C,), seen (C,) bool, n_traj) -> float: the R^2 of
    the least-squares affine fit of values from latents over every entry of the trajectories
    (C = n_traj * (T + 1) entries in trajectory order) whose observation shows the coordinate at
    some step (analysis.chart.chart_measure's "trajectories")."""
    def difference(got, want, case):
        latents, values, seen, n_traj = case
        if np.ndim(got) != 0:
            return f"it returned shape {np.shape(got)}, expected one number"
        got = float(got)
        whole = shown_trajectories(seen, n_traj)
        slips = {"every entry": affine_r2(latents, values),
                 "only the entries whose observation shows the coordinate": affine_r2(latents[seen], values[seen]),
                 "a fit without a constant term": linear_r2(latents[whole], values[whole])}
        for slip, value in slips.items():
            if abs(got - value) < 1e-6:
                why = {"every entry": "the trajectories whose observation never shows the coordinate cannot "
                                      "fix its absolute value, so the measure leaves them out",
                       "only the entries whose observation shows the coordinate": "a trajectory that shows it at "
                       "one step fixes it at every step (the actions carry it there), so the measure keeps all of "
                       "that trajectory's entries",
                       "a fit without a constant term": "a chart may be shifted by any constant; fit "
                       "values ~ latents @ w + b"}[slip]
                return f"you gave {got:.6g}, which is the R^2 over {slip}; expected {want:.6g}: {why}"
        return describe_difference(got, want)

    cases = chart_cases(seed)
    for case in cases:
        got = trajectory_r2(*(np.copy(a) if isinstance(a, np.ndarray) else a for a in case))
        want = reference_trajectory_r2(*case)
        problem = difference(got, want, case)
        if problem is not None:
            latents, _, seen, n_traj = case
            raise CheckFailed(f"trajectory_r2(latents of shape {latents.shape}, values, seen, n_traj={n_traj}) "
                              f"is not right: {problem}.")
    print(f"Correct: trajectory_r2 agrees with the reference on {len(cases)} test inputs.")
