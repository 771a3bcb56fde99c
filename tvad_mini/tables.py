"""The Markdown tables every world shares: prediction errors, cells over training seeds,
differences between methods, what a chart carries, latent topology, Tables 4 and 5, the ideal controllers' bounds.
Plain functions from results to text; each world's own tables live in its protocol module."""
from __future__ import annotations

import math

NAMES = {"ae": "AE", "e2c": "E2C", "ad": "AD", "vad": "VAD (ours)"}


def error_table(results: dict) -> str:
    """Markdown table, one row per model kind: {kind: prediction_errors(...)} -> str."""
    horizons = [h for h in next(iter(results.values())) if h != "reconstruction"]
    head = "| Method | Reconstruction Error | " + " | ".join(f"Prediction Error {h} step" for h in horizons) + " |"
    rule = "|---" * (2 + len(horizons)) + "|"
    rows = [f"| {NAMES.get(kind, kind)} | " + " | ".join(f"{errors[key]:.3e}" for key in ["reconstruction", *horizons])
            + " |" for kind, errors in results.items()]
    return "\n".join([head, rule, *rows])


def milli(x: float) -> str:
    """An error in the paper's 1e-3 units: 0.03074 -> "30.74e-3"."""
    return f"{1e3 * x:.2f}e-3"


def beside(ours: str, paper: str | None) -> str:
    return ours if paper is None else f"{ours} ({paper})"


def spread(summary, fmt) -> str:
    """One cell over the training seeds (a tvad_mini.results.Summary): "median · mean [low,
    high]", the bootstrap 95% interval of the mean in brackets; "value [low, high]" where
    median and mean agree (one seed), and the value alone where the interval is one point
    (one seed, no trials)."""
    median, mean, low, high = (fmt(getattr(summary, stat)) for stat in ("median", "mean", "low", "high"))
    middle = median if median == mean else f"{median} · {mean}"
    return middle if low == high == mean else f"{middle} [{low}, {high}]"


def seeds_note(results: dict) -> str:
    """How to read the cells of a table over the training seeds."""
    return (f"Each cell over the training seeds {results['seeds']}: median · mean [bootstrap 95% interval of the "
            "mean, resampling seeds and trials], the paper's number in brackets.")


def differences_table(differences: dict, fmt, unit: str, reference: str = "vad") -> str:
    """{key: {method: statistics.difference}} as a table: per key the difference of the
    reference method's mean from each other method's, its bootstrap 95% interval, and whether
    that interval leaves out 0 ("clear") or not ("within the noise")."""
    methods = list(next(iter(differences.values())))
    lines = ["| " + " | ".join(["", *(f"{NAMES[reference]} - {NAMES.get(m, m)} [{unit}]" for m in methods)]) + " |",
             "|---" * (1 + len(methods)) + "|"]
    for key, row in differences.items():
        cells = [f"{fmt(d['difference'])} [{fmt(d['low'])}, {fmt(d['high'])}]: "
                 f"{'clear' if d['clear'] else 'within the noise'}" for d in row.values()]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\nIn words:\n\n" + differences_words(differences, fmt, unit, reference)


def differences_words(differences: dict, fmt, unit: str, reference: str = "vad") -> str:
    """The findings of differences_table as sentences, one per key: where the reference
    method's mean is clearly above or below each other method's, or within the noise of it."""
    lines = []
    for key, row in differences.items():
        parts = []
        for method, d in row.items():
            where = ("clearly above" if d["low"] > 0 else "clearly below") if d["clear"] else "within the noise of"
            parts.append(f"{where} {NAMES.get(method, method)}'s ({fmt(d['difference'])} {unit} "
                         f"[{fmt(d['low'])}, {fmt(d['high'])}])")
        lines.append(f"- {key}: the mean of {NAMES[reference]} is " + ", ".join(parts) + ".")
    return "\n".join(lines)


def sci(x: float) -> str:
    """A number the way the paper's tables print it: 0.1693, 3.963e-04."""
    return f"{x:.4f}" if 0.01 <= abs(x) < 1000 or x == 0 else f"{x:.3e}"


def topology_table(result: dict) -> str:
    """The `latent_topology` scores as a markdown table, one row per model."""
    steps = list(next(iter(result.values()))["jump"])
    head = ("| Model | kNN kept | Trust | kNN kept (distinct) | Trust (distinct) | Duplicate spread | "
            + " | ".join(f"Jump @ {s} [cells]" for s in steps) + " | "
            + " | ".join(f"Jump @ {s} (distinct)" for s in steps) + " |")
    rows = [head, "|" + "---|" * (6 + 2 * len(steps))]
    for kind, r in result.items():
        jumps = " | ".join(f"{r['jump'][s]['jump']:.2f}" for s in steps)
        jumps_distinct = " | ".join(f"{r['jump_distinct'][s]['jump']:.2f}" for s in steps)
        rows.append(f"| {kind.upper()} | {r['neighbours']:.3f} | {r['trust']:.3f} | {r['neighbours_distinct']:.3f} | "
                    f"{r['trust_distinct']:.3f} | {r['spread']:.2f} | {jumps} | {jumps_distinct} |")
    chance = next(iter(result.values()))["jump"][steps[0]]["chance"]
    rows.append(f"\nJumps: mean Manhattan move of the true state [cells] per latent step (x dispersion); "
                f"a random entry moves {chance:.1f} cells.")
    return "\n".join(rows)


def table5(result: dict, kinds=("ad", "vad")) -> str:
    """Table 5 layout: Noise Level | Latent Similarity AD | VAD | State Similarity AD | VAD."""
    kinds = [k for k in kinds if k in result]
    if not kinds:
        raise ValueError(f"result holds none of the kinds {kinds}")
    names = [k.upper() for k in kinds]
    rows = ["| Noise Level | " + " | ".join(f"Latent Similarity {n}" for n in names) + " | "
            + " | ".join(f"State Similarity {n}" for n in names) + " |",
            "|" + "---|" * (1 + 2 * len(kinds))]
    for i, level in enumerate(result["levels"]):
        cells = [sci(result[k]["latent"][i]) for k in kinds] + [sci(result[k]["state"][i]) for k in kinds]
        rows.append(f"| {level:g} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def table4(result: dict, encoder: str = "ae") -> str:
    """Table 4 layout: one row per model with the seconds per batch at each batch size, then
    the candidates, accuracy and the time ratio to the encoder model for decoder-only rows."""
    sizes = result["batch_sizes"]
    kinds = [k for k in result if isinstance(result[k], dict) and "seconds" in result[k]]
    rows = ["| Method | " + " | ".join(f"B = {b}" for b in sizes) + " |", "|" + "---|" * (1 + len(sizes))]
    for kind in kinds:
        r, name = result[kind], kind.upper()
        label = f"Decoder-only ({name})" if kind in ("ad", "vad") else f"Encoder-decoder ({name})"
        rows.append(f"| {label} time [s] | " + " | ".join(sci(t) for t in r["seconds"]) + " |")
        if kind in ("ad", "vad"):
            rows.append(f"| {name} candidates | " + " | ".join(str(c) for c in result["candidates"]) + " |")
            if encoder in result:
                ratios = [t / e for t, e in zip(r["seconds"], result[encoder]["seconds"])]
                rows.append(f"| {name} / {encoder.upper()} time | " + " | ".join(f"{x:,.0f}x" for x in ratios) + " |")
        rows.append(f"| {name} accuracy | " + " | ".join(f"{a:.3f}" for a in r["accuracy"]) + " |")
    return "\n".join(rows)


CONTROLLERS = {"state": "oracle", "observation": "perfect encoder", "history": "perfect filter"}   # tvad_mini.ideal's


def bounds_table(bounds: dict) -> str:
    """{world: {what the ideal controller knows ("state", or "observation" or "history" with its
    representative, "observation, nearest"): a row with "reached" (share), "error" and "unit"
    (of the error)}} -> one row per world: per ideal controller, named as the course names it,
    the share of trials that reached the goal and the mean final pose error ("-" where a world
    has no such controller), and the error's unit."""
    columns = list(dict.fromkeys(column for row in bounds.values() for column in row))
    names = [CONTROLLERS[column.split(", ")[0]] + "".join(f", {part}" for part in column.split(", ")[1:])
             for column in columns]
    lines = ["| world | " + " | ".join(names) + " | error in |", "|---" * (2 + len(columns)) + "|"]
    for world, row in bounds.items():
        cells = [f"{row[c]['reached']:.0%} · {row[c]['error']:.2f}" if c in row else "-" for c in columns]
        lines.append(f"| {world} | " + " | ".join(cells) + f" | {next(iter(row.values()))['unit']} |")
    return "\n".join(lines)


def chart_table(methods: dict, coordinates: tuple, actions: tuple) -> str:
    """What each model's chart carries, one row per model and training seed: {kind: Measured}
    with the metrics of analysis.chart_metrics; `coordinates` and `actions` name the state's
    and the action's dimensions."""
    head = ("| Method | Seed | " + " | ".join(f"R^2 {c}" for c in coordinates) + " | "
            + " | ".join(f"R^2 of the change of {c}, unseen" for c in coordinates) + " | "
            + " | ".join(f"B column {a}" for a in actions) + " |")
    lines = [head, "|---" * (2 + 2 * len(coordinates) + len(actions)) + "|"]
    for kind, measured in methods.items():
        for seed, row in measured.by_seed.items():
            cells = ([f"{row[('chart', j)][0]:.2f}" for j in range(len(coordinates))]
                     + [f"{row[('chart change', j)][0]:.2f}" if math.isfinite(row[("chart change", j)][0]) else "all seen"
                        for j in range(len(coordinates))]
                     + [f"{row[('B column', i)][0]:.3g}" for i in range(len(actions))])
            lines.append(f"| {NAMES[kind]} | {seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


CHART_NOTE = ("R^2 of each pose coordinate from an affine function of the latent the model gave its training "
              "entries, over the training trajectories whose observation shows that coordinate at some step; "
              "for the trajectories that never show it, the R^2 of its step-to-step change from the latent's "
              "change (\"all seen\" where every trajectory shows it); the norms of B's columns.")
