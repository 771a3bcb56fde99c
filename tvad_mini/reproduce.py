"""`python -m tvad_mini reproduce <task>`: run a task of a protocol module (tvad_mini.protocols),
print its tables, write its figures and its numbers as JSON."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

from .files import atomic_write
from .protocols import tasks
from .results import public
from .results_pages import write_page
from .settings import check_count


def check_outputs(out, json_path) -> None:
    """ValueError naming the argument, before any work, when a folder for figures or a JSON
    file could not be written where asked. The JSON file's folder must exist or be `out`,
    which `run` creates."""
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise ValueError(f"--out must be a folder for the figures, but {out} is a file")
    if json_path is not None:
        path = Path(json_path)
        if path.is_dir():
            raise ValueError(f"--json must be a file name, but {json_path} is a folder")
        in_out = out is not None and path.parent.resolve() == Path(out).resolve()
        if not path.parent.is_dir() and not in_out:
            raise ValueError(f"--json: the folder {path.parent} of {json_path} does not exist "
                             f"(and is not the --out folder)")


def check_run(task: str, out, json_path, jobs: int, quick: bool = False, docs=None) -> None:
    """ValueError naming the argument when `run` could not do what it is asked."""
    known = tasks()
    if task not in known:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(known)}")
    check_count("jobs", jobs)
    if jobs != 1 and not known[task].parallel:
        raise ValueError(f"jobs: task {task!r} runs in one process; only "
                         f"{sorted(name for name, t in known.items() if t.parallel)} take jobs > 1")
    check_outputs(out, json_path)
    if docs is not None:
        if quick:
            raise ValueError("--docs writes the results page of the full protocol: leave out --quick")
        if Path(docs).exists() and not Path(docs).is_dir():
            raise ValueError(f"--docs must be a folder for the results pages, but {docs} is a file")


def run(task: str, quick: bool, out, json_path, progress: bool = True, jobs: int = 1, docs=None) -> dict:
    """Run a task, print its tables, write figures to `out`, the numbers to `json_path` and
    its results page (results_pages) to the folder `docs`; `jobs` > 1 (tasks that train many
    models) runs that many models at once. Every argument is checked before any work starts
    (check_run)."""
    check_run(task, out, json_path, jobs, quick, docs)
    chosen = tasks()[task]
    results = chosen.measure(quick=quick, progress=progress, **({"jobs": jobs} if chosen.parallel else {}))
    print(chosen.tables(results))
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if chosen.figures is not None:
            matplotlib.use("Agg")
            for path in chosen.figures(results, out):
                print(f"wrote {path}")
    if json_path is not None:
        with atomic_write(json_path, "w") as file:
            json.dump(public(results), file, indent=2)
        print(f"wrote {json_path}")
    if docs is not None:
        print(f"wrote {write_page(task, chosen, results, docs, jobs)}")
    print(f"took {results['seconds']:.0f} s")
    return results
