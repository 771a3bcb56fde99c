"""What `python -m tvad_mini reproduce <task>` runs: each protocol module declares its tasks
(TASKS: {name: Task}); tvad_mini.reproduce finds and runs them."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Task:
    """One measurement of the paper's tables on our worlds.

    measure(quick, progress, jobs) -> results (a dict with "seconds"; its values tvad_mini.results
    can write as JSON, keys starting with "_" kept out); tables(results) -> Markdown;
    figures(results, out folder) -> the PNG paths written, or None for a task without figures;
    parallel: whether measure takes jobs > 1; about: one line for the command line's help;
    recipes: the names of the recipes (tvad_mini.envs.RECIPES) whose data and models its numbers
    come from, which its results page's stamp covers."""

    measure: Callable
    tables: Callable
    about: str
    figures: Callable | None = None
    parallel: bool = True
    recipes: tuple[str, ...] = ()
