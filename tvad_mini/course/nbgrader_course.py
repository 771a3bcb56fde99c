"""An nbgrader course folder for the problem sets (`python -m tvad_mini course DIR`).

nbgrader itself is not needed here: it comes with `instructor.txt`, and docs/instructors.md
gives the nbgrader commands that release, autograde and return the sets.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from .exercises import ROOT, set_number

CONFIG = """\
c = get_config()
c.CourseDirectory.course_id = "tvad-mini"
# seconds one cell may run when autograding (nbgrader's default, 30, is short on a busy laptop)
c.Execute.timeout = 600
# nbgrader's feedback shows the test cells as graded, hidden tests included, unless told to remove them
c.GenerateFeedback.preprocessors = ["nbgrader.preprocessors.GetGrades",
                                    "nbconvert.preprocessors.CSSHTMLHeaderPreprocessor",
                                    "nbgrader.preprocessors.ClearHiddenTests"]
"""


def assignment(solution_path) -> str:
    """nbgrader's name for a problem set: `ps01` for `01_aliasing_problems.ipynb`."""
    return f"ps{set_number(solution_path):02d}"


def make_course(folder, solutions=ROOT / "solutions") -> list[Path]:
    """Copy each solutions/NN_*.ipynb to folder/source/psNN/ (nbgrader's source notebooks) and write
    folder/nbgrader_config.py unless there is one; returns the notebooks written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "nbgrader_config.py").exists():
        (folder / "nbgrader_config.py").write_text(CONFIG)
    written = []
    for path in sorted(Path(solutions).glob("[0-9]*.ipynb")):
        target = folder / "source" / assignment(path) / path.name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        written.append(target)
    return written
