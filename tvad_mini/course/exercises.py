"""Exercises generated from solutions.

In `solutions/NN_*.ipynb`, each region between `### BEGIN SOLUTION` and `### END SOLUTION`
becomes `raise NotImplementedError("Exercise N.k: ...")` in `exercises/NN_*.ipynb`. The cell
holding the region and the next code cell (its check) get the nbval tag `raises-exception`,
so nbval proves the stub fails while the rest of the notebook still runs.
"""
from __future__ import annotations

import copy
import re
from pathlib import Path

import nbformat

from ..files import REPOSITORY

BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
RAISES = "raises-exception"
ROOT = REPOSITORY


def _stub_source(source: str, label: str) -> str:
    """Replace every solution region of a cell's source with a NotImplementedError."""
    lines, out, inside = source.splitlines(), [], False
    for line in lines:
        if line.strip() == BEGIN:
            if inside:
                raise ValueError(f"{label}: {BEGIN} inside another solution region")
            inside = True
            indent = line[: len(line) - len(line.lstrip())]
            out.append(f'{indent}raise NotImplementedError("{label}: write your solution here")')
        elif line.strip() == END:
            if not inside:
                raise ValueError(f"{label}: {END} without {BEGIN}")
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise ValueError(f"{label}: {BEGIN} without {END}")
    return "\n".join(out)


def set_number(path) -> int:
    """The problem-set number from a file name like `01_aliasing.ipynb`."""
    match = re.match(r"(\d+)_", Path(path).name)
    if not match:
        raise ValueError(f"problem set file names start with a number, like 01_aliasing.ipynb: {path}")
    return int(match.group(1))


def make_exercise(solution: nbformat.NotebookNode, number: int) -> nbformat.NotebookNode:
    """The student version of a solution notebook (a new notebook; the input is unchanged)."""
    exercise = copy.deepcopy(solution)
    code_cells = [c for c in exercise.cells if c.cell_type == "code"]
    k = 0
    for i, cell in enumerate(code_cells):
        cell.outputs, cell.execution_count = [], None
        if BEGIN not in cell.source and END not in cell.source:
            continue
        k += 1
        cell.source = _stub_source(cell.source, f"Exercise {number}.{k}")
        if i + 1 == len(code_cells):
            raise ValueError(f"Exercise {number}.{k} has no check cell after it")
        for tagged in (cell, code_cells[i + 1]):
            tags = tagged.metadata.setdefault("tags", [])
            if RAISES not in tags:
                tags.append(RAISES)
    if k == 0:
        raise ValueError(f"problem set {number} has no {BEGIN} region")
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
