"""Problem set 07, the tactile cartpole: the relative pose from two pymunk bodies, the friction
grasp, and survival statistics.

Each check compares a student's function with the library's (envs.cartpole and
protocols.cartpole's Trials) and raises CheckFailed with a plain-words message."""
from __future__ import annotations

import numpy as np
import pymunk

from ..envs import cartpole, make_env
from ..protocols.cartpole import cartpole_trials
from .grading import CheckFailed, check_against_reference, describe_difference


def check_relative_pose(relative_pose, seed: int = 0) -> None:
    """relative_pose(gripper, pole) -> (x, y, theta) must match envs.cartpole.relative_pose:
    the gripper's position in the pole's frame and the wrapped angle difference."""
    rng = np.random.default_rng(seed)
    cases = []
    for pole_angle, turns in ((0.0, 0), (0.4, 0), (-0.7, 1), (2.9, 0), (0.3, -2)):
        pole, gripper = pymunk.Body(), pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pole.position, pole.angle = tuple(rng.uniform(-100, 100, 2)), pole_angle
        gripper.position = pole.local_to_world(tuple(rng.uniform([-20, -20], [20, 50])))
        gripper.angle = pole_angle + rng.uniform(-1.5, 1.5) + 2 * np.pi * turns
        if pole_angle == 2.9:
            gripper.angle = -2.9              # theta = 0.48 rad the short way round
        cases.append((gripper, pole))
    check_against_reference(
        lambda g, p: np.asarray(relative_pose(g, p), dtype=float), cartpole.relative_pose, cases, "relative_pose",
        hint="x, y: the gripper's position expressed in the pole's frame (pole.world_to_local, or rotate "
             "the world difference by -pole.angle); theta: gripper.angle - pole.angle wrapped to [-pi, pi).")


def check_friction_grasp(make_grasp, seed: int = 0) -> None:
    """make_grasp(gripper, pole) -> the friction joints must hold and slip as the library's
    grasp does: after the same cart moves, the pole must sit at the same pose in the hand."""
    world = make_env("cartpole", sensor="bubbles")

    def after_moves(trial_seed: int, student: bool) -> np.ndarray:
        trial = world.trial(trial_seed)
        if student:
            trial.space.remove(*trial.grasp)
            joints = make_grasp(trial.gripper, trial.pole)
            if not all(isinstance(j, pymunk.Constraint) for j in joints):
                raise CheckFailed("make_grasp must return pymunk constraints (a PivotJoint and a GearJoint)")
            joints = sorted(joints, key=lambda j: not isinstance(j, pymunk.PivotJoint))   # the library's order
            trial.space.add(*joints)
            trial.grasp = tuple(joints)
        for _ in range(3):
            trial.perturb()
        return trial.pose

    def pose_in_hand(got, want):
        """How the pole's pose in the hand (x mm, y mm, theta rad) after the moves differs."""
        if describe_difference(got, want, atol=0.05, rtol=0) is None:
            return None
        labelled = lambda pose: "(x {:.2f} mm, y {:.2f} mm, theta {:.3f} rad)".format(*np.asarray(pose, dtype=float))
        return (f"after three cart moves your grasp leaves the pole at the pose {labelled(got)} in the hand, "
                f"the library's grasp at {labelled(want)}")

    cases = [(trial_seed,) for trial_seed in range(seed, seed + 3)]
    check_against_reference(
        lambda s: after_moves(s, True), lambda s: after_moves(s, False), cases, "make_grasp",
        hint="a PivotJoint at the pad centre with max_force = mu 2N = 5 N and a GearJoint with max_force "
             "75 N mm, in the scene's units (1 N = 1000 kg mm/s^2), both with max_bias = 0 so that what has "
             "slipped is never pulled back.",
        difference=pose_in_hand)


def check_survival_curve(survival_curve, seed: int = 0) -> None:
    """survival_curve(steps (n,), max_steps) -> (max_steps + 1,) must give, for t = 0 ..
    max_steps, the fraction of trials that survived t steps or more (Trials.alive)."""
    world = make_env("cartpole", sensor="bubbles")
    results = [cartpole_trials(world, "none", n_trials=12, max_steps=60, seed=seed),
               cartpole_trials(world, "oracle", n_trials=3, max_steps=20, seed=seed)]
    cases = [(result.steps, result.horizon, result) for result in results]
    steps = np.array([0, 3, 3, 7])
    cases.append((steps, 8, None))
    got = np.asarray(survival_curve(steps, 8), dtype=float)
    if got.shape == (9,) and got[0] != 1.0:
        raise CheckFailed(f"survival_curve({steps.tolist()}, 8)[0] is {got[0]:g}: at t = 0 every trial is alive, even "
                          "one that failed in its first step. Count the trials with steps >= t.")

    def reference(steps, max_steps, result):
        return np.array([np.mean(steps >= t) if result is None else result.alive(t) for t in range(max_steps + 1)])

    check_against_reference(
        lambda steps, max_steps, result: survival_curve(steps, max_steps), reference, cases, "survival_curve",
        hint="entry t is the fraction of trials whose steps survived are >= t, for t = 0, 1, ..., max_steps.")
