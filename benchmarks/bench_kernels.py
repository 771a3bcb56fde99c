"""Do the lessons print the same numbers with other float kernels, as another CPU would use?

Runs each lesson twice with nbconvert, as it is and with `ATEN_CPU_CAPABILITY=default
MKL_CBWR=COMPATIBLE` (torch without vector code, MKL's compatible path), on the shipped seed-0
models, and counts the printed numbers (stream, text and Markdown outputs) that differ. Timings
("12 s", "3.1 ms") are left out: they differ from run to run anyway.

    python benchmarks/bench_kernels.py notebooks/04_latent_lqr.ipynb notebooks/06_rod_grasping.ipynb
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

OTHER_KERNELS = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}
TIMING = re.compile(r"[-+]?\d+(?:\.\d+)?\s?(?:s|ms|us|µs|it/s|s/it)\b")
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:e[-+]?\d+)?")


def printed_numbers(path: Path) -> list[list[str]]:
    """Per code cell, the numbers its text outputs print, timings left out."""
    cells = []
    for cell in nbformat.read(path, as_version=4).cells:
        if cell.cell_type != "code":
            continue
        text = []
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream":
                text.append(out.get("text", ""))
            for mime in ("text/markdown", "text/plain"):
                if mime in out.get("data", {}) and not str(out["data"][mime]).startswith(("VBox(", "<Figure")):
                    text.append(str(out["data"][mime]))
        cells.append(NUMBER.findall(TIMING.sub(" ", "\n".join(text))))
    return cells


def run(lesson: Path, folder: Path, env: dict) -> tuple[Path, float]:
    out = folder / lesson.name
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute", str(lesson),
                    "--output", str(out), "--ExecutePreprocessor.timeout=1200"],
                   env={**os.environ, "MPLBACKEND": "Agg", **env}, check=True, capture_output=True)
    return out, time.perf_counter() - start


def main(lessons: list[str]) -> None:
    total = differ = 0
    for lesson in map(Path, lessons):
        with tempfile.TemporaryDirectory() as plain, tempfile.TemporaryDirectory() as other:
            (a, ta), (b, tb) = run(lesson, Path(plain), {}), run(lesson, Path(other), OTHER_KERNELS)
            cells_a, cells_b = printed_numbers(a), printed_numbers(b)
        n = d = 0
        examples = []
        for index, (x, y) in enumerate(zip(cells_a, cells_b)):
            n += max(len(x), len(y))
            changed = [(u, v) for u, v in zip(x, y) if u != v] + [("-", "-")] * abs(len(x) - len(y))
            d += len(changed)
            examples += [f"cell {index}: {u} -> {v}" for u, v in changed[:3]]
        total, differ = total + n, differ + d
        print(f"{lesson.name}: {d} of {n} printed numbers differ ({ta:.0f} s as it is, {tb:.0f} s with other kernels)")
        for line in examples[:12]:
            print("   ", line)
    print(f"all: {differ} of {total} printed numbers differ under {' '.join(f'{k}={v}' for k, v in OTHER_KERNELS.items())}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["notebooks/04_latent_lqr.ipynb", "notebooks/06_rod_grasping.ipynb",
                          "notebooks/08_aliasing_cost.ipynb"])
