"""Problem set 06, the rod world: a capsule pressed into a pad, the SE(2) pose error with the
radius of gyration, and an along-axis aliasing scan.

Each check compares a student's function with the library's reference (the pymunk point
queries of the rod world, its pose error and aliasing scan) and raises CheckFailed with a
plain-words message."""
from __future__ import annotations

import numpy as np

from ..aliasing import axis_aliasing
from ..envs import make_env
from .grading import CheckFailed, check_against_reference


def check_capsule_penetration(capsule_penetration, seed: int = 0) -> None:
    """capsule_penetration(points (n, 2), radius, half_length, depth) -> (n,) mm must match the
    rod world's pymunk reference renderer at the pad's pixels: points are rod-frame positions, the
    capsule's axis segment runs from (0, -(half_length - radius)) to (0, half_length - radius).
    A wrong answer is reported with the student's own arguments and the first point that differs."""
    rng = np.random.default_rng(seed)
    cases = []
    for sensor, diameter in (("bubbles", 20.0), ("gelslim", 15.0), ("bubbles", 30.0)):
        env = make_env("rod", sensor=sensor, rod_diameter_mm=diameter)
        states = np.concatenate([env.sample_states(3, rng), [[0.0, 50.0, 0.0]]])   # the last one sees the tip
        qx, qy = env.pad_points(states)
        points = np.stack([qx.ravel(), qy.ravel()], axis=1)
        cases.append((points, env.radius, env.handle.length / 2, env.sensor.depth, env.reference_penetration(states).ravel()))
    hint = ("r is the distance to the nearest point of the axis segment (clip the y coordinate to "
            "[-(half_length - R), half_length - R] first: the ends are round), and the pad is pressed in by "
            "max(0, sqrt(R^2 - r^2) - (R - depth)) where r < R.")
    for points, radius, half_length, depth, want in cases:
        call = (f"capsule_penetration(points of shape {points.shape}, radius={radius:g}, half_length={half_length:g}, "
                f"depth={depth:g})")
        try:
            got = np.asarray(capsule_penetration(points.copy(), radius, half_length, depth), dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise CheckFailed(f"{call} must return numbers, one per point ({err}).") from None
        if got.shape != want.shape:
            raise CheckFailed(f"{call} has shape {got.shape}, expected {want.shape}: one penetration per point.")
        wrong = ~np.isclose(got, want, atol=1e-9, rtol=0)
        if wrong.any():
            i = int(np.flatnonzero(wrong)[0])
            raise CheckFailed(f"{call} is not right: {wrong.sum()} of {len(want)} points differ; the first is the point "
                              f"{points[i].round(3).tolist()} mm (rod frame), where you gave {got[i]:.6g} mm and the "
                              f"pymunk reference {want[i]:.6g} mm. Hint: {hint}")
    print(f"Correct: capsule_penetration agrees with the reference on {len(cases)} test inputs.")


def check_pose_error(pose_error, seed: int = 0) -> None:
    """pose_error(states, goals, rod_diameter_mm) -> (n,) mm must match the rod world's."""
    rng = np.random.default_rng(seed)
    cases = []
    for diameter in (20.0, 15.0, 30.0):
        env = make_env("rod", rod_diameter_mm=diameter)
        cases.append((env.sample_states(8, rng), env.sample_states(8, rng), diameter))

    def reference(states, goals, diameter):
        return make_env("rod", rod_diameter_mm=diameter).pose_error(states, goals)

    check_against_reference(
        pose_error, reference, cases, "pose_error",
        hint="sqrt(dx^2 + dy^2 + (r_g dtheta)^2): the angle is turned into a length by the radius of "
             "gyration of the rod (120 mm long, radius R) about a transverse axis, r_g = sqrt(L^2/12 + R^2/4).")


def check_along_axis_aliasing(along_axis_aliased, seed: int = 0) -> None:
    """along_axis_aliased(env, states) -> (n,) bool must match aliasing.axis_aliasing(env, states, 1)."""
    rng = np.random.default_rng(seed)
    cases = []
    for sensor in ("bubbles", "gelslim"):
        env = make_env("rod", sensor=sensor)
        cases.append((env, np.concatenate([env.sample_states(20, rng), [env.goal_state, [0.0, 0.0, 0.0]]])))
    check_against_reference(
        along_axis_aliased, lambda env, states: axis_aliasing(env, states, 1), cases, "along_axis_aliased",
        hint="for each state, move y over scan_line(env, 1), keep the poses at least env.distinct[1] = 2 mm "
             "away, and ask whether any of their imprints is within ALIAS_EPS of the state's in max-abs.")
    for env, states in cases:
        got = np.asarray(along_axis_aliased(env, states), dtype=bool)
        if got[-2]:
            raise CheckFailed("along_axis_aliased says the goal pose is aliased, but its tip is in view: no other "
                              "pose on its line leaves its imprint. Did you compare each pose with itself?")
