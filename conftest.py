"""Where the browser test is required (TVAD_BROWSER=required, as in .ci/run), it runs every lesson
in JupyterLab, so nbval does not run `notebooks/` a second time."""
import os
from pathlib import Path

LESSONS = Path(__file__).parent / "notebooks"


def browser_runs_the_lessons() -> bool:
    return os.environ.get("TVAD_BROWSER", "").lower() == "required"


def pytest_ignore_collect(collection_path, config):
    if browser_runs_the_lessons() and collection_path.parent == LESSONS and collection_path.suffix == ".ipynb":
        return True
    return None


def pytest_report_header(config):
    if browser_runs_the_lessons():
        return "notebooks/: run in Chromium by tests/test_browser.py (TVAD_BROWSER=required), not again by nbval"
    return None
