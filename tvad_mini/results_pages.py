"""Results pages, docs/results/<task>.md: written by `reproduce <task> --docs DIR` from the
task's own results, never by hand.

A page holds the command and the machine it ran on, the task's tables (the paper's numbers
beside ours, the intervals, which differences are clear) and its figures, and in its first
line a stamp: a hash of the task's protocol modules and of the recipes it measures
(Task.recipes), so that changing one recipe makes stale only the pages that measure it.
`stale_pages` says which pages are missing or older than their protocol or their recipes, with
the command that writes each again.
"""
from __future__ import annotations

import datetime
import hashlib
import inspect
import json
import os
import platform
import re
from pathlib import Path

from .envs import RECIPES
from .files import REPOSITORY, atomic_write
from .tasks import Task
from .version import __version__

FOLDER = REPOSITORY / "docs" / "results"
STAMP = re.compile(r"^<!-- results page of task (\S+), stamp (\w+) -->$", re.M)


def protocol_modules(task: Task) -> list:
    """The module that defines `task` and the protocol modules it takes names from, by name."""
    home = inspect.getmodule(task.measure)
    found = {home.__name__: home}
    for value in vars(home).values():
        module = value if inspect.ismodule(value) else inspect.getmodule(value)
        if module is not None and module.__name__.startswith("tvad_mini.protocols."):
            found[module.__name__] = module
    return [found[name] for name in sorted(found)]


def stamp(task: Task) -> str:
    """SHA-256 (16 hex digits) of the task's protocol modules' sources and of the recipes it
    measures (Task.recipes): what its numbers depend on beyond the library's shared code."""
    unknown = sorted(set(task.recipes) - set(RECIPES))
    if unknown:
        raise ValueError(f"task.recipes names no recipe: {unknown}; expected names from {sorted(RECIPES)}")
    measured = {name: RECIPES[name] for name in task.recipes}
    digest = hashlib.sha256(json.dumps(measured, sort_keys=True).encode())
    for module in protocol_modules(task):
        digest.update(inspect.getsource(module).encode())
    return digest.hexdigest()[:16]


def command(name: str, jobs: int, folder) -> str:
    """The command that writes the page of task `name`."""
    return f"python -m tvad_mini reproduce {name}{f' --jobs {jobs}' if jobs > 1 else ''} --docs {folder}"


def machine() -> str:
    """This machine in words: CPU model, cores, Python, torch, tvad-mini."""
    import torch
    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = re.findall(r"^model name\s*:\s*(.+)$", cpuinfo.read_text(), re.M)
        cpu = names[0].strip() if names else cpu
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, torch {torch.__version__}, "
            f"tvad-mini {__version__}")


def write_page(name: str, task: Task, results: dict, folder, jobs: int = 1) -> Path:
    """Write docs page `folder`/<name>.md of the full run `results` of task `name`, with its
    figures in `folder`/<name>/ (where the task has figures); returns the page's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = []
    if task.figures is not None:
        import matplotlib
        matplotlib.use("Agg")
        (folder / name).mkdir(exist_ok=True)
        figures = task.figures(results, folder / name)
    lines = [f"<!-- results page of task {name}, stamp {stamp(task)} -->",
             f"# {task.about}", "",
             f"Written by `{command(name, jobs, os.path.relpath(folder, REPOSITORY))}` on "
             f"{datetime.date.today().isoformat()}, in {results['seconds']:.0f} s, on {machine()}. "
             "Do not edit: the command writes this page again.", "",
             task.tables(results), ""]
    lines += [f"![{Path(path).stem}]({Path(path).relative_to(folder).as_posix()})" for path in figures]
    path = folder / f"{name}.md"
    with atomic_write(path, "w") as file:
        file.write("\n".join(lines).rstrip() + "\n")
    return path


def page_stamp(path: Path) -> str | None:
    """The stamp in the first line of the page at `path`, None when it has none."""
    match = STAMP.match(Path(path).read_text().split("\n", 1)[0])
    return match.group(2) if match else None


def stale_pages(tasks: dict, folder=FOLDER) -> dict[str, str]:
    """{task name: what is wrong, with the command that mends it} for every task of `tasks`
    ({name: Task}) whose page in `folder` is missing or was measured with other protocol code
    or recipes."""
    stale = {}
    for name, task in tasks.items():
        path = Path(folder) / f"{name}.md"
        shown = os.path.relpath(path, REPOSITORY)
        fix = f"`{command(name, 2 if task.parallel else 1, os.path.relpath(folder, REPOSITORY))}`"
        if not path.exists():
            stale[name] = f"{shown} is missing: {fix} writes it"
        elif page_stamp(path) != stamp(task):
            stale[name] = f"{shown} is older than its protocol or its recipes: {fix} writes it again"
    return stale
