"""The instructor's workflow with nbgrader (README, "For instructors"): one course folder holds
every problem set; `nbgrader generate_assignment` releases them; three made-up students hand in
each set, autograded in one call, with feedback and a gradebook export:
- `solved` hands in the solution notebook: full points;
- `as_handed_out` hands in exercises/NN_*.ipynb untouched: zero points, and every cell but the
  stubs and their checks still runs;
- `one_wrong` hands in the solution with one plausible mistake: that exercise's points lost, the
  others kept, and the feedback names the first input where the answer is wrong.

Skips without nbgrader (`pip install -r instructor.txt`), unless TVAD_NBGRADER=required (the CI),
where it fails.
"""
from __future__ import annotations

import csv
import html
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from tvad_mini import course
from tvad_mini.course.nbgrader_course import assignment, make_course

REPO = Path(__file__).resolve().parent.parent
SOLUTIONS = sorted((REPO / "solutions").glob("[0-9]*.ipynb"))

# set -> (the exercise made wrong, a line of its solution, the plausible mistake, how the feedback names the input)
MISTAKES = {
    1: (1, "return grid[6:14, 4:16]", "return grid[6:14, 3:15]", "observe_state(6, 3) is not right"),
    2: (3, "return 0.5 * (torch.exp(log_var) + mean ** 2 - 1 - log_var).sum(-1)",
        "return (torch.exp(log_var) + mean ** 2 - 1 - log_var).sum(-1)",
        "vad_loss_terms(<Decoder>, <Tensor of shape (2, 2): [[1.0251, -0.0264], [0.1281, 1.021]]>, <Tensor of shape "
        "(2, 2): [[-0.5357, 0.3616], [1.304, 0.9471]]>, <dict>) is not right: the term 'reg' is off"),
    3: (3, "largest=False", "largest=True", "nearest_entries (compared by the distances of the entries it picks)"
        "(<Tensor of shape (330, 8, 12)>, <Tensor of shape (1, 8, 12)>, 5) is not right"),
    4: (2, "return np.clip(-(z - z_goal) @ K.T, low, high)", "return -(z - z_goal) @ K.T",
        "lqr_step(<ndarray of shape (2, 2): [[1.2562, -0.1253], [-0.0096, 0.5216]]>, <ndarray of shape (6, 2)>, "
        "<ndarray of shape (6, 2)>, <ndarray of shape (2,): [-3.0, -3.0]>, <ndarray of shape (2,): [3.0, 3.0]>) is not right"),
    5: (1, "codebook.std(0)", "codebook.std()",
        "noise_start(<Tensor of shape (200, 2)>, <Tensor of shape (7, 2)>, 0.02, <Tensor of shape (7, 2)>) is not right"),
    6: (2, "(r_g * d[:, 2]) ** 2", "r_g * d[:, 2] ** 2",
        "pose_error(<ndarray of shape (8, 3)>, <ndarray of shape (8, 3)>, 20.0) is not right"),
    7: (3, "steps >= t", "steps > t", "survival_curve([0, 3, 3, 7], 8)[0] is 0.75"),
    8: (1, "return goal - members[np.argmin(errors)]", "return goal - members.mean(axis=0)",
        "perfect_encoder_action(state=[0.0, 0.0], goal=[10.0, 4.0]) acts on [8.5, 4.0], which is not a member of "
        "the state's class: it is the class's mean"),
}
STUDENTS = ("solved", "as_handed_out", "one_wrong")


def run_nbgrader(root: Path, *args: str) -> str:
    """Run one nbgrader command in the course folder; its log."""
    done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=root, capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout + done.stderr


def hand_in(root: Path, student: str, solution: Path, notebook: nbformat.NotebookNode) -> None:
    target = root / "submitted" / student / assignment(solution) / solution.name
    target.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(notebook, target)


def with_mistake(solution: Path) -> nbformat.NotebookNode:
    """The solution with MISTAKES[set] made in its k-th exercise."""
    number = course.set_number(solution)
    k, right, wrong, _ = MISTAKES[number]
    notebook = nbformat.read(solution, as_version=4)
    cell = next(c for c in notebook.cells if c.metadata.nbgrader["grade_id"] == f"answer_{number}_{k}")
    assert cell.source.count(right) == 1, f"{solution.name}: the mistake's line is not in exercise {k}"
    cell.source = cell.source.replace(right, wrong)
    return notebook


@pytest.fixture(scope="module")
def graded(tmp_path_factory) -> Path:
    """A course folder with every set released, handed in by STUDENTS, autograded, with feedback."""
    if os.environ.get("TVAD_NBGRADER", "").lower() == "required":
        try:
            import nbgrader.api  # noqa: F401
        except ImportError:
            pytest.fail("nbgrader is not installed (pip install -r instructor.txt) and TVAD_NBGRADER=required",
                        pytrace=False)
    else:
        pytest.importorskip("nbgrader.api", reason="nbgrader is the instructor's: pip install -r instructor.txt")
    root = tmp_path_factory.mktemp("course")
    make_course(root)
    run_nbgrader(root, "generate_assignment", "ps*")
    for solution in SOLUTIONS:
        hand_in(root, "solved", solution, nbformat.read(solution, as_version=4))
        hand_in(root, "as_handed_out", solution, nbformat.read(REPO / "exercises" / solution.name, as_version=4))
        hand_in(root, "one_wrong", solution, with_mistake(solution))
    run_nbgrader(root, "autograde", "ps*")
    run_nbgrader(root, "generate_feedback", "ps*")
    run_nbgrader(root, "export")
    return root


def scores(root: Path, solution: Path, student: str) -> dict[str, float]:
    """grade_id -> points the autograder gave that student's check cell."""
    from nbgrader.api import Gradebook
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gradebook:
        notebook = gradebook.find_submission_notebook(solution.stem, assignment(solution), student)
        return {grade.name: grade.score for grade in notebook.grades}


def points(solution: Path) -> dict[str, float]:
    """grade_id -> the points each check cell of the set is worth."""
    return {c.metadata.nbgrader["grade_id"]: float(c.metadata.nbgrader["points"])
            for c in nbformat.read(solution, as_version=4).cells if c.metadata.get("nbgrader", {}).get("grade")}


def feedback_text(root: Path, solution: Path, student: str) -> str:
    """The feedback HTML of one handed-in notebook as plain text."""
    page = (root / "feedback" / student / assignment(solution) / f"{solution.stem}.html").read_text()
    return html.unescape(re.sub(r"<[^>]+>", "", page))


@pytest.mark.parametrize("solution", SOLUTIONS, ids=lambda p: p.stem)
def test_a_solved_set_gets_full_points(graded, solution):
    assert scores(graded, solution, "solved") == points(solution)
    text = feedback_text(graded, solution, "solved")
    assert "Correct:" in text and "HIDDEN TESTS" not in text, "the feedback shows the results, not the hidden tests"


@pytest.mark.parametrize("solution", SOLUTIONS, ids=lambda p: p.stem)
def test_a_set_as_handed_out_gets_zero_and_runs_every_other_cell(graded, solution):
    assert scores(graded, solution, "as_handed_out") == {grade_id: 0.0 for grade_id in points(solution)}
    notebook = nbformat.read(graded / "autograded" / "as_handed_out" / assignment(solution) / solution.name, as_version=4)
    code = [c for c in notebook.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code), "the autograder stopped before the end"
    failed = [c.metadata.nbgrader["grade_id"] for c in code if any(o.output_type == "error" for o in c.outputs)]
    assert failed == [c.metadata.nbgrader["grade_id"] for c in code if course.RAISES in c.metadata.get("tags", [])]


@pytest.mark.parametrize("solution", SOLUTIONS, ids=lambda p: p.stem)
def test_one_wrong_answer_loses_that_exercise_only_and_the_feedback_names_its_input(graded, solution):
    number = course.set_number(solution)
    k, _, _, says = MISTAKES[number]
    wrong = f"check_{number}_{k}"
    assert scores(graded, solution, "one_wrong") == {**points(solution), wrong: 0.0}
    text = feedback_text(graded, solution, "one_wrong")
    assert f"CheckFailed: {says}" in text and text.count("CheckFailed:") == 1


def test_the_export_has_a_row_per_student_and_set(graded):
    rows = list(csv.DictReader((graded / "grades.csv").open()))
    totals = {(row["assignment"], row["student_id"]): float(row["score"]) for row in rows}
    for solution in SOLUTIONS:
        full = sum(points(solution).values())
        k = MISTAKES[course.set_number(solution)][0]
        lost = points(solution)[f"check_{course.set_number(solution)}_{k}"]
        assert [totals[assignment(solution), s] for s in STUDENTS] == [full, 0.0, full - lost]


@pytest.mark.parametrize("solution", SOLUTIONS, ids=lambda p: p.stem)
def test_nbgrader_releases_our_exercises_but_for_the_stub_text_and_the_nbval_tags(graded, solution):
    """What exercises.py's docstring says it keeps: its numbered stubs and nbval's tags."""
    from nbgrader.utils import compute_checksum
    released = nbformat.read(graded / "release" / assignment(solution) / solution.name, as_version=4)
    ours = nbformat.read(REPO / "exercises" / solution.name, as_version=4)
    for cell in ours.cells:
        assert cell.metadata.nbgrader["checksum"] == compute_checksum(cell), "our checksum is nbgrader's"
        cell.source = re.sub(r'^( *)raise NotImplementedError\("Exercise \d+\.\d+: write your solution here"\)$',
                             r"\1# YOUR CODE HERE\n\1raise NotImplementedError()", cell.source, flags=re.M)
        tags = [t for t in cell.metadata.pop("tags", []) if t != course.RAISES]
        if tags:
            cell.metadata["tags"] = tags
        cell.metadata.nbgrader["checksum"] = compute_checksum(cell)
    assert ours == released
