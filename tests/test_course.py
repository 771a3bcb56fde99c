"""The exercise machinery and the problem-set checks."""
import re
import warnings
from pathlib import Path

import nbformat
import numpy as np
import pymunk
import pytest
import torch
from nbclient import NotebookClient
from torch.distributions import MultivariateNormal, kl_divergence

import tvad_mini as tv
from tvad_mini import aliasing, course, ideal
from tvad_mini.course import (ps01_aliasing, ps02_vad_loss, ps03_inference_by_search, ps04_lqr_mpc,
                              ps05_latent_analysis, ps06_rod, ps07_cartpole, ps08_aliasing_cost)
from tvad_mini.__main__ import main

ROOT = Path(__file__).resolve().parent.parent


def test_exercises_are_up_to_date():
    assert course.stale_exercises() == [], "run `python -m tvad_mini exercises` to regenerate exercises/"


def test_cli_check_reports_stale_exercises(tmp_path, capsys):
    assert main(["exercises", "--check"]) == 0
    assert main(["exercises", "--check", "--exercises", str(tmp_path)]) == 1
    assert "stale" in capsys.readouterr().out
    assert main(["exercises", "--exercises", str(tmp_path)]) == 0
    assert main(["exercises", "--check", "--exercises", str(tmp_path)]) == 0


def passed(capsys) -> int:
    """The number of test inputs that the check which just passed printed it agreed on."""
    counts = re.findall(r"^Correct: .* agrees with the reference on (\d+) test inputs\.$", capsys.readouterr().out, re.M)
    assert len(counts) == 1, "a passing check prints one Correct: line"
    return int(counts[0])


def notebook(*sources):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(s) for s in sources]
    return nb


def marked(source: str, grade_id: str, **flags):
    """A code cell with nbgrader's metadata (`flags`: grade, solution, locked, points)."""
    cell = nbformat.v4.new_code_cell(source)
    cell.metadata["nbgrader"] = {"grade": False, "grade_id": grade_id, "locked": False, "schema_version": 3,
                                 "solution": False, "task": False, **flags}
    return cell


def test_make_exercise_releases_like_nbgrader_with_numbered_stubs_and_nbval_tags():
    solution = nbformat.v4.new_notebook(cells=[
        marked("import x", "setup", locked=True),
        marked("def f(a):\n    b = 1\n    ### BEGIN SOLUTION\n    return a + b\n    ### END SOLUTION\n\nf(2)", "answer",
               solution=True),
        marked("check(f)\n### BEGIN HIDDEN TESTS\ncheck(f, seed=1)\n### END HIDDEN TESTS", "test", grade=True, locked=True,
               points=2),
        nbformat.v4.new_code_cell("later()")])
    exercise = course.make_exercise(solution, 4)
    setup, stub, check, later = exercise.cells
    assert stub.source == 'def f(a):\n    b = 1\n    raise NotImplementedError("Exercise 4.1: write your solution here")\n\nf(2)'
    assert check.source == "check(f)"                                 # the hidden tests are gone
    assert stub.metadata["tags"] == [course.RAISES] and check.metadata["tags"] == [course.RAISES]
    assert "tags" not in later.metadata and "tags" not in setup.metadata
    # locked as nbgrader locks them: an answer cannot be deleted, a test or read-only cell not edited either
    assert stub.metadata["deletable"] is False and "editable" not in stub.metadata
    assert all(c.metadata["deletable"] is c.metadata["editable"] is False for c in (setup, check))
    assert later.metadata == {}
    # nbgrader.utils.compute_checksum of these cells (its autograder says "No response." when it still matches)
    assert [c.metadata.nbgrader["checksum"] for c in (setup, stub, check)] == [
        "e901989332ad1271b66d9c6e4de51b2d", "88ff845114389f28de1ac7446ef01dc1", "0482155d7ccf31edd61e16b3d552cc28"]
    assert "BEGIN SOLUTION" in solution.cells[1].source and "HIDDEN" in solution.cells[2].source   # untouched


def test_a_region_must_be_in_an_nbgrader_solution_cell_with_a_test_cell_after_it():
    region = "### BEGIN SOLUTION\nx = 1\n### END SOLUTION"
    for cells in ([nbformat.v4.new_code_cell(region), marked("check()", "t", grade=True, points=1)],
                  [marked(region, "a", solution=True), nbformat.v4.new_code_cell("check()")]):
        with pytest.raises(ValueError, match="Exercise 3.1: mark its cell as an nbgrader solution cell"):
            course.make_exercise(nbformat.v4.new_notebook(cells=cells), 3)


@pytest.mark.parametrize("source, match", [
    ("### BEGIN SOLUTION\nx = 1", "without ### END"),
    ("x = 1\n### END SOLUTION", "without ### BEGIN"),
    ("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION", "inside another"),
    ("check()\n### BEGIN HIDDEN TESTS\ncheck(seed=1)", "without ### END HIDDEN TESTS"),
])
def test_malformed_regions_are_refused(source, match):
    with pytest.raises(ValueError, match=match):
        course.make_exercise(notebook(source, "check()"), 1)


def test_a_region_needs_a_check_cell_and_a_set_needs_a_region():
    with pytest.raises(ValueError, match="no check cell"):
        course.make_exercise(notebook("### BEGIN SOLUTION\nx = 1\n### END SOLUTION"), 2)
    with pytest.raises(ValueError, match="no ### BEGIN SOLUTION"):
        course.make_exercise(notebook("x = 1"), 2)
    with pytest.raises(ValueError, match="start with a number"):
        course.set_number("aliasing.ipynb")


@pytest.mark.parametrize("path", sorted((ROOT / "exercises").glob("*.ipynb")), ids=lambda p: p.name)
def test_every_stub_and_its_check_raise_and_nothing_else_does(path):
    """nbval passes a `raises-exception` cell that does not raise, so prove it here."""
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, allow_errors=True, resources={"metadata": {"path": str(ROOT)}}).execute()
    for i, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        errors = [o for o in cell.outputs if o.output_type == "error"]
        if course.RAISES in cell.metadata.get("tags", []):
            assert errors and errors[0].ename == "NotImplementedError", f"code cell {i} should raise"
        else:
            assert not errors, f"code cell {i} raised {errors[0].ename if errors else ''}"


def test_describe_difference_in_words():
    assert course.describe_difference(np.ones(3), np.ones(3)) is None
    assert "shape (2,)" in course.describe_difference(np.ones(2), np.ones(3))
    assert "you gave 2, expected 1" in course.describe_difference(2.0, 1.0)
    assert "1 of 3 entries differ; the first at index (1,)" in course.describe_difference([1, 5, 1], [1, 1, 1])
    assert "NaN" in course.describe_difference([np.nan], [1.0])
    assert "you returned a str" in course.describe_difference("a", 1.0)


# ---------------------------------------------------------------- problem set 01 checks

env = tv.make_env("moving_block")


def observe_swapped(x, y):          # x taken as the row
    return env.observe([[min(y, 17), min(x, 8)]])[0]


def observe_off_by_one(x, y):       # window one column too far left
    grid = np.zeros((20, 20), np.float32)
    grid[y:y + 12, x:x + 3] = 1
    return grid[6:14, 3:15]


def test_observe_state_check(capsys):
    ps01_aliasing.check_observe_state(lambda x, y: env.observe([[x, y]])[0])
    assert passed(capsys) == 43
    with pytest.raises(course.CheckFailed, match=r"observe_state\(0, 0\)|observe_state\(17, 8\)|entries differ"):
        ps01_aliasing.check_observe_state(observe_swapped)
    with pytest.raises(course.CheckFailed, match="entries differ"):
        ps01_aliasing.check_observe_state(observe_off_by_one)
    with pytest.raises(course.CheckFailed, match=r"shape \(12, 8\)"):
        ps01_aliasing.check_observe_state(lambda x, y: env.observe([[x, y]])[0].T)


def classes_by_pixel_count(obs):     # plausible but wrong: equal area is not equal imprint
    counts = obs.reshape(len(obs), -1).sum(axis=1)
    return [np.flatnonzero(counts == c) for c in np.unique(counts)]


def test_aliasing_classes_check(capsys):
    ps01_aliasing.check_aliasing_classes(aliasing.aliasing_classes)
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="have different observations but you put them in one class"):
        ps01_aliasing.check_aliasing_classes(classes_by_pixel_count)
    with pytest.raises(course.CheckFailed, match="same observation but you put them in different classes"):
        ps01_aliasing.check_aliasing_classes(lambda obs: [np.array([i]) for i in range(len(obs))])
    with pytest.raises(course.CheckFailed, match="is in no class"):
        ps01_aliasing.check_aliasing_classes(lambda obs: aliasing.aliasing_classes(obs)[1:])


def floor_without_actions(data, history):     # forgets that the action is an input too
    obs = data.obs.reshape(data.n_traj, data.horizon + 1, -1)
    t = np.arange(history - 1, data.horizon)
    keys = np.concatenate([obs[:, t - lag] for lag in range(history)], axis=-1).reshape(-1, obs.shape[-1] * history)
    targets = obs[:, t + 1].reshape(len(keys), -1)
    ids = aliasing.group_ids(keys)
    means = np.array([targets[ids == g].mean(axis=0) for g in range(ids.max() + 1)])
    return float(((targets - means[ids]) ** 2).mean())


def test_encoder_floor_check(capsys):
    ps01_aliasing.check_encoder_floor(aliasing.encoder_floor)
    assert passed(capsys) == 9
    with pytest.raises(course.CheckFailed, match=r"encoder_floor\(<3 trajectories of 6 steps>, 1\) is not right"):
        ps01_aliasing.check_encoder_floor(floor_without_actions)
    with pytest.raises(course.CheckFailed, match="Hint: group the transitions"):   # all transitions, ignoring history
        ps01_aliasing.check_encoder_floor(lambda data, k: aliasing.encoder_floor(data, 1))


# ---------------------------------------------------------------- problem set 02 checks

def test_predicted_gaussian_check(capsys):
    ps02_vad_loss.check_predicted_gaussian(ps02_vad_loss.reference_predicted_gaussian)
    assert passed(capsys) == 8
    with pytest.raises(course.CheckFailed, match="cov_hat"):          # A^T Sigma A instead of A Sigma A^T
        ps02_vad_loss.check_predicted_gaussian(lambda A, B, m, v, u: (m @ A.T + u @ B.T, A.T @ torch.diag_embed(v) @ A))
    with pytest.raises(course.CheckFailed, match="mean_hat"):         # A z without transposing for row vectors
        ps02_vad_loss.check_predicted_gaussian(lambda A, B, m, v, u: (m @ A + u @ B.T, A @ torch.diag_embed(v) @ A.T))
    with pytest.raises(course.CheckFailed, match="return a tuple"):
        ps02_vad_loss.check_predicted_gaussian(lambda A, B, m, v, u: m)


def test_gaussian_kl_check(capsys):
    def kl(mp, cp, mq, cq):
        return kl_divergence(MultivariateNormal(mp, cp), MultivariateNormal(mq, cq))
    ps02_vad_loss.check_gaussian_kl(kl)
    assert passed(capsys) == 5
    with pytest.raises(course.CheckFailed, match="gaussian_kl"):       # the KL the wrong way round
        ps02_vad_loss.check_gaussian_kl(lambda mp, cp, mq, cq: kl(mq, cq, mp, cp))
    with pytest.raises(course.CheckFailed, match="Hint: KL"):          # forgets the log-determinants
        ps02_vad_loss.check_gaussian_kl(lambda mp, cp, mq, cq: kl(mp, cp, mq, cq) - 0.5 * (torch.logdet(cq) - torch.logdet(cp)))


def test_vad_loss_terms_check(capsys):
    ps02_vad_loss.check_vad_loss_terms(ps02_vad_loss.reference_vad_terms)
    assert passed(capsys) == 4

    def reg_without_half(decoder, A, B, batch):
        terms = ps02_vad_loss.reference_vad_terms(decoder, A, B, batch)
        return {**terms, "reg": 2 * terms["reg"]}

    def pred_from_z_t(decoder, A, B, batch):       # predicts x_{t+1} from a sample of q_t, not of q_hat
        return {**ps02_vad_loss.reference_vad_terms(decoder, A, B, batch),
                "pred": ps02_vad_loss.reference_vad_terms(decoder, torch.eye(2, dtype=torch.float64), 0 * B, batch)["pred"]}

    with pytest.raises(course.CheckFailed, match="the term 'reg' is off"):
        ps02_vad_loss.check_vad_loss_terms(reg_without_half)
    with pytest.raises(course.CheckFailed, match="the term 'pred' is off"):
        ps02_vad_loss.check_vad_loss_terms(pred_from_z_t)
    with pytest.raises(course.CheckFailed, match="return a dict"):
        ps02_vad_loss.check_vad_loss_terms(lambda *args: 0.0)


# ---------------------------------------------------------------- problem set 04 checks

def riccati(A, B, Q, R, S):
    return Q + A.T @ S @ A - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)


def test_dare_iteration_check(capsys):
    import control
    ps04_lqr_mpc.check_dare_iteration(lambda A, B, Q, R: control.dare(A, B, Q, R)[0])
    assert passed(capsys) == 5
    with pytest.raises(course.CheckFailed, match="dare_iteration"):           # one step is not the fixed point
        ps04_lqr_mpc.check_dare_iteration(lambda A, B, Q, R: riccati(A, B, Q, R, Q))
    with pytest.raises(course.CheckFailed, match="Hint"):                    # control.dare's order mixed up: L is K
        ps04_lqr_mpc.check_dare_iteration(lambda A, B, Q, R: control.dare(A, B, Q, R)[2])


def test_lqr_step_check(capsys):
    ps04_lqr_mpc.check_lqr_step(lambda K, z, g, lo, hi: np.clip(-(z - g) @ K.T, lo, hi))
    assert passed(capsys) == 4
    with pytest.raises(course.CheckFailed, match="entries differ"):           # forgets the box
        ps04_lqr_mpc.check_lqr_step(lambda K, z, g, lo, hi: -(z - g) @ K.T)
    with pytest.raises(course.CheckFailed, match="entries differ"):           # K applied the wrong way round
        ps04_lqr_mpc.check_lqr_step(lambda K, z, g, lo, hi: np.clip(-(z - g) @ K, lo, hi))


def test_mpc_action_check(capsys):
    from tvad_mini.control import latent_lqr, lqr_actions, mpc_actions, mpc_problem

    def library(A, B, Q, R, S, z0, goal, horizon, lo, hi):
        return mpc_actions(mpc_problem(A, B, Q, R, S, horizon, lo, hi), z0[None], goal[None])[0]

    def unconstrained(A, B, Q, R, S, z0, goal, horizon, lo, hi):     # no box: plain LQR
        return lqr_actions(latent_lqr(A, B, Q, R)[0], z0[None], goal[None], -1e9, 1e9)[0]

    ps04_lqr_mpc.check_mpc_action(library)

    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="mpc_action"):
        ps04_lqr_mpc.check_mpc_action(unconstrained)


# ---------------------------------------------------------------- problem set 03 checks

def bce_losses(decoder, z, obs):
    logits = decoder(z)
    return torch.nn.functional.binary_cross_entropy_with_logits(logits, obs[:, None].expand_as(logits), reduction="none")


def test_candidate_losses_check(capsys):
    ps03_inference_by_search.check_candidate_losses(lambda d, z, obs: bce_losses(d, z, obs).sum((-2, -1)))
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="entries differ"):      # the mean over pixels, not the sum
        ps03_inference_by_search.check_candidate_losses(lambda d, z, obs: bce_losses(d, z, obs).mean((-2, -1)))
    with pytest.raises(course.CheckFailed, match="entries differ"):      # BCE on logits as if they were probabilities
        ps03_inference_by_search.check_candidate_losses(lambda d, z, obs: ((d(z) - obs[:, None]) ** 2).sum((-2, -1)))


def adam_search(decoder, z0, obs, steps, lr, reduce=torch.sum, optimizer=torch.optim.Adam):
    z = z0.detach().clone().requires_grad_(True)
    opt = optimizer([z], lr=lr)
    for _ in range(steps):
        opt.zero_grad()
        reduce(bce_losses(decoder, z, obs).sum((-2, -1))).backward()
        opt.step()
    return z.detach()


def test_search_check(capsys):
    ps03_inference_by_search.check_search(adam_search)
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="Hint: one torch.optim.Adam"):   # plain gradient descent
        ps03_inference_by_search.check_search(lambda *a: adam_search(*a, optimizer=torch.optim.SGD))
    with pytest.raises(course.CheckFailed, match="search"):                       # one step too few
        ps03_inference_by_search.check_search(lambda d, z, obs, steps, lr: adam_search(d, z, obs, max(steps - 1, 0), lr))


def test_nearest_entries_check(capsys):
    def nearest(train_obs, obs, n):
        return ps03_inference_by_search.reference_nearest_entries(train_obs, obs, n)
    ps03_inference_by_search.check_nearest_entries(nearest)
    assert passed(capsys) == 3
    # ties broken differently (the last of the equally near entries) are also right
    ps03_inference_by_search.check_nearest_entries(
        lambda tr, obs, n: torch.cdist(obs.flatten(1), tr.flatten(1)).flip(1).topk(n, dim=1, largest=False).indices
        .neg().add(len(tr) - 1))
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="not right"):                    # the farthest instead
        ps03_inference_by_search.check_nearest_entries(lambda tr, obs, n: torch.cdist(obs.flatten(1), tr.flatten(1)).topk(n, dim=1).indices)
    with pytest.raises(course.CheckFailed, match="same entry twice"):
        ps03_inference_by_search.check_nearest_entries(lambda tr, obs, n: nearest(tr, obs, 1).repeat(1, n))
    with pytest.raises(course.CheckFailed, match="shape"):
        ps03_inference_by_search.check_nearest_entries(lambda tr, obs, n: nearest(tr, obs, n).T)


# ---------------------------------------------------------------- problem set 05 checks

def test_noise_start_check(capsys):
    ps05_latent_analysis.check_noise_start(lambda c, z, level, eps: z + level * c.std(0) * eps)
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="dispersion"):                   # one scale for all dimensions
        ps05_latent_analysis.check_noise_start(lambda c, z, level, eps: z + level * c.std() * eps)
    with pytest.raises(course.CheckFailed, match="noise_start"):                  # noise not scaled at all
        ps05_latent_analysis.check_noise_start(lambda c, z, level, eps: z + level * eps)


def test_neighbour_preservation_check(capsys):
    from tvad_mini.analysis import neighbour_preservation
    ps05_latent_analysis.check_neighbour_preservation(lambda s, z, k: neighbour_preservation(s, z, k, n_points=None))
    assert passed(capsys) == 4
    with pytest.raises(course.CheckFailed, match="k nearest OTHER points"):       # counts each point as its own neighbour
        def with_self(s, z, k):
            knn = lambda x: np.argsort(np.linalg.norm(x[:, None] - x[None], axis=-1), axis=1)[:, :k]  # noqa: E731
            return float(np.mean([len(set(a) & set(b)) for a, b in zip(knn(s), knn(z))]) / k)
        ps05_latent_analysis.check_neighbour_preservation(with_self)


def test_median_time_check(capsys):
    from tvad_mini.analysis import median_time
    ps05_latent_analysis.check_median_time(lambda fn, r, clock: median_time(fn, r, clock=clock)[0])
    assert passed(capsys) == 3

    def no_warm_up(fn, repeats, clock):
        times = []
        for _ in range(repeats):
            start = clock(); fn(); times.append(clock() - start)  # noqa: E702
        return float(np.median(times))

    def mean_not_median(fn, repeats, clock):
        fn()
        start = clock()
        for _ in range(repeats):
            fn()
        return (clock() - start) / repeats

    with pytest.raises(course.CheckFailed, match="warm-up"):
        ps05_latent_analysis.check_median_time(no_warm_up)
    with pytest.raises(course.CheckFailed, match="median_time"):
        ps05_latent_analysis.check_median_time(mean_not_median)


def test_a_failed_check_shows_its_message_not_a_traceback():
    """Jupyter shows _render_traceback_ instead of the frames of the grading code."""
    with pytest.raises(course.CheckFailed) as failed:
        ps01_aliasing.check_observe_state(lambda x, y: np.zeros((8, 12), np.float32))
    lines = failed.value._render_traceback_()
    assert len(lines) == 1 and "observe_state(" in lines[0] and "is not right" in lines[0]
    assert "<ndarray of shape (2, 2): [[1.0, 2.0], [3.0, 4.0]]>" == course.grading._short(np.array([[1, 2], [3, 4]]))


def capsule_penetration(points, radius, half_length, depth, round_ends=True):
    end = half_length - radius
    along = np.clip(points[:, 1], -end, end) if round_ends else points[:, 1]
    r = np.hypot(points[:, 0], points[:, 1] - along)
    chord = np.sqrt(np.maximum(radius ** 2 - r ** 2, 0.0))
    return np.where(r < radius, np.maximum(chord - (radius - depth), 0.0), 0.0)


def test_ps06_capsule_penetration_rejects_an_endless_rod(capsys):
    ps06_rod.check_capsule_penetration(capsule_penetration)
    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="capsule_penetration.*round"):       # an infinite cylinder
        ps06_rod.check_capsule_penetration(lambda *a: capsule_penetration(*a, round_ends=False))
    with pytest.raises(course.CheckFailed, match=r"points differ; the first is the point \[-?\d"):  # forgot R - depth
        ps06_rod.check_capsule_penetration(lambda p, r, h, d: capsule_penetration(p, r, h, r))


def test_ps06_pose_error_rejects_the_printed_formula_and_a_thin_rod(capsys):
    def pose_error(states, goals, diameter, r_g=None, squared=True):
        r_g = np.sqrt(120.0 ** 2 / 12 + (diameter / 2) ** 2 / 4) if r_g is None else r_g
        d = states - goals
        angle = (r_g * d[:, 2]) ** 2 if squared else r_g * d[:, 2] ** 2
        return np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + angle)

    ps06_rod.check_pose_error(pose_error)

    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="radius of gyration"):               # eq. (6) as printed
        ps06_rod.check_pose_error(lambda s, g, d: pose_error(s, g, d, squared=False))
    with pytest.raises(course.CheckFailed, match="radius of gyration"):               # a thin rod, L / sqrt(12)
        ps06_rod.check_pose_error(lambda s, g, d: pose_error(s, g, d, r_g=120.0 / np.sqrt(12)))


def test_ps06_along_axis_aliasing_rejects_comparing_a_pose_with_itself(capsys):
    ps06_rod.check_along_axis_aliasing(lambda env, states: aliasing.axis_aliasing(env, states, 1))
    assert passed(capsys) == 2

    def with_itself(env, states):
        line = aliasing.scan_line(env, 1)
        out = []
        for state in states:
            moved = np.repeat(state[None], len(line), 0)
            moved[:, 1] = line
            out.append(aliasing.matching(env, state, np.concatenate([moved, state[None]])).any())
        return np.array(out)

    with pytest.raises(course.CheckFailed, match="along_axis_aliased"):
        ps06_rod.check_along_axis_aliasing(with_itself)


def test_ps07_relative_pose_rejects_world_offsets_and_unwrapped_angles(capsys):
    def relative_pose(gripper, pole, frame=True, wrap=True):
        x, y = pole.world_to_local(gripper.position) if frame else gripper.position - pole.position
        theta = gripper.angle - pole.angle
        return np.array([x, y, (theta + np.pi) % (2 * np.pi) - np.pi if wrap else theta])

    ps07_cartpole.check_relative_pose(relative_pose)

    assert passed(capsys) == 5
    with pytest.raises(course.CheckFailed, match="pole's frame"):
        ps07_cartpole.check_relative_pose(lambda g, p: relative_pose(g, p, frame=False))
    with pytest.raises(course.CheckFailed, match="wrapped"):
        ps07_cartpole.check_relative_pose(lambda g, p: relative_pose(g, p, wrap=False))


def test_ps07_friction_grasp_rejects_a_spring_back_and_newtons(capsys):
    def make_grasp(gripper, pole, bias=0.0, newton=1000.0):
        slide = pymunk.PivotJoint(gripper, pole, gripper.position)
        twist = pymunk.GearJoint(gripper, pole, pole.angle - gripper.angle, 1.0)
        slide.max_force, twist.max_force = 5 * newton, 75 * newton
        slide.max_bias = twist.max_bias = bias
        return [twist, slide]                         # any order

    ps07_cartpole.check_friction_grasp(make_grasp)

    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="max_bias = 0"):        # the default max_bias pulls back
        ps07_cartpole.check_friction_grasp(lambda g, p: make_grasp(g, p, bias=float("inf")))
    with pytest.raises(course.CheckFailed, match="1000 kg mm"):          # limits in N, not the scene's units
        ps07_cartpole.check_friction_grasp(lambda g, p: make_grasp(g, p, newton=1.0))
    with pytest.raises(course.CheckFailed, match="pymunk constraints"):
        ps07_cartpole.check_friction_grasp(lambda g, p: [5000.0, 75000.0])


def test_ps07_survival_curve_rejects_an_off_by_one(capsys):
    def curve(steps, max_steps, strict=False):
        steps = np.asarray(steps)
        return np.array([np.mean(steps > t if strict else steps >= t) for t in range(max_steps + 1)])

    ps07_cartpole.check_survival_curve(curve)

    assert passed(capsys) == 3
    with pytest.raises(course.CheckFailed, match="every trial is alive"):
        ps07_cartpole.check_survival_curve(lambda s, m: curve(s, m, strict=True))


def perfect_encoder_action(env, state, goal, on="nearest", clip=False):
    candidates = env.class_candidates(state[None])[0]
    members = candidates[ideal.alike(env, state[None], candidates[None])[0]]
    if on == "mean":
        return goal - members.mean(axis=0)
    if on == "truth":
        return goal - state
    u = goal - members[np.argmin(env.pose_error(members, np.repeat(goal[None], len(members), axis=0)))]
    return env.applied_actions(u[None])[0] if clip else u


def test_ps08_perfect_encoder_rejects_the_truth_and_the_mean(capsys):
    ps08_aliasing_cost.check_perfect_encoder_action(perfect_encoder_action)
    assert "in all 7 test cases" in capsys.readouterr().out
    with pytest.raises(course.CheckFailed, match="true state"):
        ps08_aliasing_cost.check_perfect_encoder_action(lambda e, s, g: perfect_encoder_action(e, s, g, on="truth"))
    with pytest.raises(course.CheckFailed, match="class's mean"):
        ps08_aliasing_cost.check_perfect_encoder_action(lambda e, s, g: perfect_encoder_action(e, s, g, on="mean"))
    with pytest.raises(course.CheckFailed, match="shape"):
        ps08_aliasing_cost.check_perfect_encoder_action(lambda e, s, g: 0.0)
    with pytest.raises(course.CheckFailed, match="clipped to the action box") as failed:   # as the lesson's formula reads
        ps08_aliasing_cost.check_perfect_encoder_action(lambda e, s, g: perfect_encoder_action(e, s, g, clip=True))
    assert "not a member" not in str(failed.value)


def filter_update(env, candidates, members, action, new_state, forget=False, before=False):
    moved = candidates.copy()
    moved[members] = env.step(candidates[members], np.repeat(action[None], members.sum(), axis=0))
    looked_at = candidates if before else moved
    alike = ideal.alike(env, new_state[None], looked_at[None])[0]
    return moved, alike if forget else members & alike


def test_ps08_filter_update_rejects_forgetting_and_looking_before_moving(capsys):
    ps08_aliasing_cost.check_filter_update(filter_update)
    assert passed(capsys) == 4
    with pytest.raises(course.CheckFailed, match="ruled out stays out"):
        ps08_aliasing_cost.check_filter_update(lambda *a: filter_update(*a, forget=True))
    with pytest.raises(course.CheckFailed, match="dropped|differs") as failed:
        ps08_aliasing_cost.check_filter_update(lambda *a: filter_update(*a, before=True))
    assert "env.step" not in str(failed.value) and "&" not in str(failed.value)     # a hint, not the answer


def test_ps08_costs_reject_the_oracle_as_the_models_baseline(capsys):
    def costs(r, baseline="observation"):
        return {"information": r["state"] - r["observation"], "model": r[baseline] - r["learned"],
                "memory": r["history"] - r["observation"]}

    ps08_aliasing_cost.check_aliasing_costs(costs)
    assert passed(capsys) == 5
    with pytest.raises(course.CheckFailed, match='its "model" is wrong') as failed:
        ps08_aliasing_cost.check_aliasing_costs(lambda r: costs(r, baseline="state"))
    assert "index" not in str(failed.value) and "perfect encoder -" not in str(failed.value)   # a hint, not the answer
    with pytest.raises(course.CheckFailed, match="keys"):
        ps08_aliasing_cost.check_aliasing_costs(lambda r: [0.1, 0.2, 0.3])


def test_a_students_warning_is_printed_once_not_sent_to_stderr(capfd):
    """nbgrader gives no points to a test cell that writes to stderr, even a right one that warns."""
    def warns(*args):
        warnings.warn("Defaulting to the SCIPY backend", UserWarning)
        return np.clip(-(args[1] - args[2]) @ args[0].T, args[3], args[4])

    ps04_lqr_mpc.check_lqr_step(warns)
    out, err = capfd.readouterr()
    assert err == "" and out.count("Your function warned: UserWarning: Defaulting to the SCIPY backend") == 1
    assert "Correct: lqr_step agrees with the reference on 4 test inputs." in out


def test_a_course_folder_holds_every_set_and_keeps_the_instructors_config(tmp_path):
    from tvad_mini.course.nbgrader_course import CONFIG, make_course
    (tmp_path / "nbgrader_config.py").write_text("c = get_config()  # mine\n")
    written = make_course(tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in written] == [
        f"source/ps{course.set_number(p):02d}/{p.name}" for p in sorted((ROOT / "solutions").glob("*.ipynb"))]
    assert all(p.read_bytes() == (ROOT / "solutions" / p.name).read_bytes() for p in written)
    assert (tmp_path / "nbgrader_config.py").read_text() == "c = get_config()  # mine\n"
    make_course(tmp_path / "new")
    assert (tmp_path / "new" / "nbgrader_config.py").read_text() == CONFIG


def trajectory_r2(latents, values, seen, n_traj, over="trajectories", constant=True):
    whole = np.repeat(seen.reshape(n_traj, -1).any(axis=1), len(seen) // n_traj)
    keep = {"trajectories": whole, "entries": seen, "all": np.ones_like(seen)}[over]
    design = np.column_stack([latents[keep], np.ones(keep.sum())]) if constant else latents[keep]
    fit, *_ = np.linalg.lstsq(design, values[keep], rcond=None)
    residual = values[keep] - design @ fit
    return 1 - (residual ** 2).sum() / ((values[keep] - values[keep].mean()) ** 2).sum()


def test_ps08_chart_r2_rejects_the_shown_entries_alone_every_entry_and_no_constant(capsys):
    ps08_aliasing_cost.check_trajectory_r2(trajectory_r2)
    assert passed(capsys) == 3
    ps08_aliasing_cost.check_trajectory_r2(trajectory_r2, seed=1)
    assert passed(capsys) == 3
    for wrong, says in ((dict(over="entries"), "only the entries whose observation shows"),
                        (dict(over="all"), "over every entry"), (dict(constant=False), "without a constant term")):
        with pytest.raises(course.CheckFailed, match=says):
            ps08_aliasing_cost.check_trajectory_r2(lambda *a: trajectory_r2(*a, **wrong))
    with pytest.raises(course.CheckFailed, match="expected one number"):
        ps08_aliasing_cost.check_trajectory_r2(lambda l, v, s, n: np.zeros(3))
    with pytest.raises(course.CheckFailed, match="expected"):
        ps08_aliasing_cost.check_trajectory_r2(lambda *a: 0.5)
