"""Command line: `python -m tvad_mini --help` lists the commands.

Each command imports what it needs when it runs, so --help answers at once.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .files import REPOSITORY


def check_solutions_and_folder(solutions, folder, name: str) -> None:
    """ValueError naming the argument unless `solutions` holds problem sets and `folder` can be a folder."""
    solutions = Path(solutions)
    if not (solutions.is_dir() and any(solutions.glob("[0-9]*.ipynb"))):
        raise ValueError(f"--solutions: {solutions} is not a folder of problem sets (NN_name.ipynb)")
    if Path(folder).exists() and not Path(folder).is_dir():
        raise ValueError(f"{name} must be a folder, but {folder} is a file")


def check_exercises(args) -> None:
    check_solutions_and_folder(args.solutions, args.exercises, "--exercises")


def exercises(args) -> int:
    """Generate exercises/ from solutions/, or with --check report stale ones."""
    from . import course
    if args.check:
        stale = course.stale_exercises(args.solutions, args.exercises)
        for name in stale:
            print(f"stale: exercises/{name} differs from what solutions/{name} generates")
        return 1 if stale else 0
    for path in course.generate_exercises(args.solutions, args.exercises):
        print(f"wrote {path}")
    return 0


def check_course(args) -> None:
    check_solutions_and_folder(args.solutions, args.folder, "the course")


def course(args) -> int:
    """Write an nbgrader course folder with every problem set as a source assignment."""
    from .course.nbgrader_course import make_course
    for path in make_course(args.folder, args.solutions):
        print(f"wrote {path}")
    return 0


def check_figures(args) -> None:
    """ValueError unless --out can be a folder."""
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise ValueError(f"--out must be a folder for the figures, but {args.out} is a file")


def figures(args) -> int:
    """Write the README's figures, computed from the library, to --out."""
    import matplotlib
    matplotlib.use("Agg")
    from . import aliasing, viz
    from .envs import make_env

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = make_env("moving_block")
    fig = viz.plot_diverging_pair(env, *aliasing.diverging_pair(env))
    fig.savefig(out / "aliased_pair.png", dpi=80)
    print(f"wrote {out / 'aliased_pair.png'}")
    return 0


def check_reproduce(args) -> None:
    from .reproduce import check_run
    check_run(args.task, args.out, args.json, args.jobs, args.quick, args.docs)


def reproduce(args) -> int:
    """Measure one of the paper's tables on our simulations."""
    from .reproduce import run
    run(args.task, args.quick, args.out, args.json, progress=not args.no_progress, jobs=args.jobs, docs=args.docs)
    return 0


def check_models(args) -> None:
    from .settings import check_count
    check_count("--jobs", args.jobs, optional=True)


def models(args) -> int:
    """`build`: train every shipped model and write it with the recipes' training_shown arrays;
    `check`: verify every shipped file."""
    import time
    from . import recipes
    start = time.perf_counter()
    if args.action == "build":
        paths = recipes.build_shipped(args.jobs, progress=not args.no_progress, stale_only=args.stale)
        for path in paths:
            print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
        print(f"{len(paths)} shipped files (models and shown arrays), {sum(p.stat().st_size for p in paths) / 1e6:.1f} MB, "
              f"built in {time.perf_counter() - start:.0f} s")
        return 0
    report = recipes.check_shipped()
    for name, (problem, seconds) in report.items():
        print(f"ok  {name}  checked in {seconds:.2f} s"
              if problem is None else f"FAILED  {name}: {problem}")
    failed = sum(problem is not None for problem, _ in report.values())
    print(f"{len(report) - failed} of {len(report)} shipped files (models and shown arrays) are current and load "
          f"({time.perf_counter() - start:.1f} s)")
    if failed:
        print("run `python -m tvad_mini models build` to train and write the shipped models again")
    return 1 if failed else 0


def task_help() -> str:
    """Every task `reproduce` runs, with what it measures (imports the protocols: torch)."""
    from .protocols import tasks
    return "; ".join(f"{name}: {task.about}" for name, task in tasks().items())


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser; it lists the reproduce tasks only when asked about reproduce (that loads torch)."""
    parser = argparse.ArgumentParser(prog="python -m tvad_mini",
                                     description="tvad-mini: geometric aliasing in tactile control, after TactileVAD.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="command")
    ex = commands.add_parser("exercises", help="generate exercises/ from solutions/ (--check: only compare)")
    ex.add_argument("--check", action="store_true", help="exit 1 if exercises/ is out of date")
    ex.add_argument("--solutions", default=REPOSITORY / "solutions", help="folder of solution notebooks")
    ex.add_argument("--exercises", default=REPOSITORY / "exercises", help="folder to write exercises to")
    ex.set_defaults(run=exercises, validate=check_exercises)
    cou = commands.add_parser("course", help="write an nbgrader course folder: nbgrader_config.py, source/psNN/ from solutions/")
    cou.add_argument("folder", help="the course folder (created if missing; an nbgrader_config.py there is kept)")
    cou.add_argument("--solutions", default=REPOSITORY / "solutions", help="folder of solution notebooks")
    cou.set_defaults(run=course, validate=check_course)
    fig = commands.add_parser("figures", help="write the README's figures (computed, not drawn by hand)")
    fig.add_argument("--out", default=REPOSITORY / "docs", help="folder for the PNG files")
    fig.set_defaults(run=figures, validate=check_figures)
    mod = commands.add_parser("models", help="the shipped reference models: build (train and write them) or check them")
    mod.add_argument("action", choices=["build", "check"],
                     help="build: train every recipe's seed-0 model (the local cache's copy where it holds one; "
                          "TVAD_CACHE=$(mktemp -d) trains all from scratch) and write tvad_mini/weights/; "
                          "check: every shipped file is current, undamaged and loads")
    mod.add_argument("--jobs", type=int, default=None, help="build: models trained at once (default: every core)")
    mod.add_argument("--stale", action="store_true",
                     help="build: only the files that `models check` finds missing or not current")
    mod.add_argument("--no-progress", action="store_true", help="no progress bar")
    mod.set_defaults(run=models, validate=check_models)
    rep = commands.add_parser("reproduce", help="measure the paper's tables on our simulations")
    asked = list(sys.argv[1:] if argv is None else argv)[:1] == ["reproduce"]
    rep.add_argument("task", help=task_help() if asked else "the table to measure (`reproduce --help` lists them)")
    rep.add_argument("--quick", action="store_true", help="a smoke run on one training seed ($TVAD_SEED, else 0) instead of "
                     "five: moving-block and latent-analysis train for a quarter of the steps (not the reference numbers); "
                     "rod runs 10 trials a rod instead of 50; cartpole runs 5 trials of at most 50 steps")
    rep.add_argument("--out", default=None, help="folder for the figures")
    rep.add_argument("--json", default=None, help="file for the numbers as JSON")
    rep.add_argument("--docs", default=None, help="folder for the task's results page (docs/results: the page "
                     "<task>.md and its figures, with the command, the machine and a stamp of the code; not with --quick)")
    rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    rep.add_argument("--jobs", type=int, default=1,
                     help="moving-block, rod, cartpole: train and measure this many models at once, one process and torch thread each "
                          "(2 on 2 cores halves the time; the numbers are the same)")
    rep.set_defaults(run=reproduce, validate=check_reproduce)
    return parser


def main(argv=None) -> int:
    """Run one command; a bad argument is one line on stderr (argparse's style) and exit 2."""
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    commands = {name: action for action in parser._subparsers._group_actions for name, action in action.choices.items()}
    try:
        args.validate(args)
    except ValueError as err:
        commands[args.command].error(str(err))
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
