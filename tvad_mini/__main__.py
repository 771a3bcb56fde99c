"""Command line: `python -m tvad_mini --help` lists the commands.

Each command imports what it needs when it runs, so --help answers at once.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .files import REPOSITORY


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


def reproduce(args) -> int:
    """Measure one of the paper's tables on our simulations."""
    from .reproduce import run
    run(args.task, args.quick, args.out, args.json, progress=not args.no_progress, jobs=args.jobs)
    return 0


TASKS = {"moving-block": "Table 1 with LQR and MPC rows", "latent-analysis": "Fig. B.4, Tables 4 and 5",
         "rod": "Tables 2 and 6, rod grasping with both sensors",
         "cartpole": "Table 3, the tactile cartpole with both sensors"}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m tvad_mini",
                                     description="tvad-mini: geometric aliasing in tactile control, after TactileVAD.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="command")
    ex = commands.add_parser("exercises", help="generate exercises/ from solutions/ (--check: only compare)")
    ex.add_argument("--check", action="store_true", help="exit 1 if exercises/ is out of date")
    ex.add_argument("--solutions", default=REPOSITORY / "solutions", help="folder of solution notebooks")
    ex.add_argument("--exercises", default=REPOSITORY / "exercises", help="folder to write exercises to")
    ex.set_defaults(run=exercises)
    fig = commands.add_parser("figures", help="write the README's figures (computed, not drawn by hand)")
    fig.add_argument("--out", default=REPOSITORY / "docs", help="folder for the PNG files")
    fig.set_defaults(run=figures)
    rep = commands.add_parser("reproduce", help="measure the paper's tables on our simulations")
    rep.add_argument("task", choices=list(TASKS), help="; ".join(f"{k}: {v}" for k, v in TASKS.items()))
    rep.add_argument("--quick", action="store_true", help="a smoke run: moving-block and latent-analysis train for a quarter of the steps (not the reference numbers); rod uses training seed 0 only; cartpole training seed 0 and 5 trials of at most 50 steps")
    rep.add_argument("--out", default=None, help="folder for the figures")
    rep.add_argument("--json", default=None, help="file for the numbers as JSON")
    rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    rep.add_argument("--jobs", type=int, default=1,
                     help="rod, cartpole: train and measure this many models at once, one process and torch thread each "
                          "(2 on 2 cores halves the time; the numbers are the same)")
    rep.set_defaults(run=reproduce)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
