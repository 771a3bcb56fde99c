"""Exercises generated from solutions, as nbgrader releases them.

`solutions/NN_*.ipynb` are nbgrader source notebooks. An exercise is a solution cell (nbgrader
metadata `solution: true`) holding a region between `### BEGIN SOLUTION` and `### END SOLUTION`,
and the next code cell, its check: an autograded test cell (`grade: true`, with `points`) that may
end with a `### BEGIN HIDDEN TESTS` / `### END HIDDEN TESTS` region. Every other cell is read-only
(`locked: true`).

`make_exercise` does what `nbgrader generate_assignment` does to such a notebook (lock the cells,
clear the outputs, replace each solution region by a stub, remove the hidden tests, store
nbgrader's checksums), and `tests/test_nbgrader.py` proves that nbgrader's release of every set
differs from `exercises/` in two things only, which nbgrader cannot do:
- the stub: ours is `raise NotImplementedError("Exercise N.k: write your solution here")`, which
  names the exercise; nbgrader's `ClearSolutions.code_stub` is one fixed text per language;
- the nbval tag `raises-exception` on each stub cell and its check, so that nbval proves the stub
  fails while the rest of the notebook still runs (later cells use the library's reference).
A third reason to keep our generator: nbgrader is an instructor's dependency (`instructor.txt`),
not a student's, and `python -m tvad_mini exercises` and the test that `exercises/` are up to date
run without it.
"""
from __future__ import annotations

import copy
import hashlib
import re
from pathlib import Path

import nbformat

from ..files import REPOSITORY

BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
BEGIN_HIDDEN, END_HIDDEN = "### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS"
RAISES = "raises-exception"
ROOT = REPOSITORY


def _replace_regions(source: str, begin: str, end: str, stub: str, label: str) -> str:
    """Replace every region of `source` from a `begin` line to an `end` line by `stub` (no line if
    empty), indented like the `begin` line."""
    out, inside = [], False
    for line in source.splitlines():
        if line.strip() == begin:
            if inside:
                raise ValueError(f"{label}: {begin} inside another region")
            inside = True
            if stub:
                out.append(line[: len(line) - len(line.lstrip())] + stub)
        elif line.strip() == end:
            if not inside:
                raise ValueError(f"{label}: {end} without {begin}")
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"{label}: {begin} without {end}")
    return "\n".join(out)


def _flags(cell) -> dict:
    """The cell's nbgrader metadata (empty for a cell nbgrader ignores)."""
    return cell.metadata.get("nbgrader", {})


def _locked(cell) -> bool:
    """nbgrader's `is_locked`: a test cell or a read-only cell, never a solution cell."""
    flags = _flags(cell)
    return not flags.get("solution", False) and (flags.get("grade", False) or flags.get("locked", False))


def checksum(cell) -> str:
    """nbgrader's checksum of a cell (`nbgrader.utils.compute_checksum`): its autograder compares it
    to tell an answer left as handed out ("No response.")."""
    flags = _flags(cell)
    parts = [cell.source, cell.cell_type, str(flags.get("grade", False)), str(flags.get("solution", False)),
             str(_locked(cell)), flags["grade_id"]]
    if flags.get("grade", False):
        parts.append(str(float(flags["points"])))
    return hashlib.md5("".join(parts).encode()).hexdigest()


def set_number(path) -> int:
    """The problem-set number from a file name like `01_aliasing_problems.ipynb`."""
    match = re.match(r"(\d+)_", Path(path).name)
    if not match:
        raise ValueError(f"problem set file names start with a number, like 01_aliasing_problems.ipynb: {path}")
    return int(match.group(1))


def make_exercise(solution: nbformat.NotebookNode, number: int) -> nbformat.NotebookNode:
    """The student version of a solution notebook (a new notebook; the input is unchanged)."""
    exercise = copy.deepcopy(solution)
    code_cells = [c for c in exercise.cells if c.cell_type == "code"]
    k = 0
    for i, cell in enumerate(code_cells):
        cell.outputs, cell.execution_count = [], None
        cell.source = _replace_regions(cell.source, BEGIN_HIDDEN, END_HIDDEN, "", f"Problem set {number}")
        if BEGIN not in cell.source and END not in cell.source:
            continue
        k += 1
        label = f"Exercise {number}.{k}"
        cell.source = _replace_regions(cell.source, BEGIN, END, f'raise NotImplementedError("{label}: write your solution here")', label)
        if i + 1 == len(code_cells):
            raise ValueError(f"{label} has no check cell after it")
        if not _flags(cell).get("solution") or not _flags(code_cells[i + 1]).get("grade"):
            raise ValueError(f"{label}: mark its cell as an nbgrader solution cell and its check as an autograded test cell")
        for tagged in (cell, code_cells[i + 1]):
            tags = tagged.metadata.setdefault("tags", [])
            if RAISES not in tags:
                tags.append(RAISES)
    if k == 0:
        raise ValueError(f"problem set {number} has no {BEGIN} region")
    for cell in exercise.cells:
        if "nbgrader" not in cell.metadata:
            continue
        if _flags(cell).get("solution"):
            cell.metadata["deletable"] = False
        elif _locked(cell):
            cell.metadata["deletable"] = cell.metadata["editable"] = False
        cell.metadata.nbgrader["checksum"], cell.metadata.nbgrader["cell_type"] = checksum(cell), cell.cell_type
    return exercise


def exercise_text(solution_path) -> str:
    """The exercise notebook generated from `solution_path`, as file text."""
    solution = nbformat.read(solution_path, as_version=4)
    return nbformat.writes(make_exercise(solution, set_number(solution_path))) + "\n"


def generate_exercises(solutions=ROOT / "solutions", exercises=ROOT / "exercises") -> list[Path]:
    """Write exercises/NN_*.ipynb for every solutions/NN_*.ipynb; returns the paths written."""
    exercises = Path(exercises)
    exercises.mkdir(exist_ok=True)
    written = []
    for path in sorted(Path(solutions).glob("[0-9]*.ipynb")):
        target = exercises / path.name
        target.write_text(exercise_text(path))
        written.append(target)
    return written


def stale_exercises(solutions=ROOT / "solutions", exercises=ROOT / "exercises") -> list[str]:
    """Names of exercise notebooks that are missing or differ from their solution's stub."""
    stale = []
    for path in sorted(Path(solutions).glob("[0-9]*.ipynb")):
        target = Path(exercises) / path.name
        if not target.exists() or target.read_text() != exercise_text(path):
            stale.append(path.name)
    return stale
