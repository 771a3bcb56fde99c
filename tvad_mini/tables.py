"""Every Markdown table the CLI and the lessons print: Table 1, prediction errors, latent
topology, Tables 4 and 5. Plain functions from result dicts to text."""
from __future__ import annotations

from .protocols.cartpole import angle_error

NAMES = {"ae": "AE", "e2c": "E2C", "ad": "AD", "vad": "VAD (ours)"}


def error_table(results: dict) -> str:
    """Markdown table, one row per model kind: {kind: prediction_errors(...)} -> str."""
    horizons = [h for h in next(iter(results.values())) if h != "reconstruction"]
    head = "| Method | Reconstruction Error | " + " | ".join(f"Prediction Error {h} step" for h in horizons) + " |"
    rule = "|---" * (2 + len(horizons)) + "|"
    rows = [f"| {NAMES.get(kind, kind)} | " + " | ".join(f"{errors[key]:.3e}" for key in ["reconstruction", *horizons])
            + " |" for kind, errors in results.items()]
    return "\n".join([head, rule, *rows])


# The paper's Table 1 (moving block): pose errors in cells, errors per-pixel MSE.
PAPER_TABLE1 = {
    "ae": {"lqr_mean": 2.13, "lqr_std": 4.36, "reconstruction": 2.21e-3, "pred_1": 21.19e-3, "pred_5": 318.4e-3,
           "pred_10": 1045.3e-3},
    "e2c": {"lqr_mean": 4.01, "lqr_std": 3.02, "reconstruction": 7.07e-2, "pred_1": 102.4e-3, "pred_5": 110.6e-3,
            "pred_10": 107.7e-3},
    "ad": {"lqr_mean": 2.90, "lqr_std": 3.22, "reconstruction": 2.41e-7, "pred_1": 2.231e-3, "pred_5": 40.57e-3,
           "pred_10": 78.77e-3},
    "vad": {"lqr_mean": 0.53, "lqr_std": 2.37, "reconstruction": 1.14e-5, "pred_1": 0.726e-3, "pred_5": 30.74e-3,
            "pred_10": 62.96e-3},
}


def milli(x: float) -> str:
    """An error in the paper's 1e-3 units: 0.03074 -> "30.74e-3"."""
    return f"{1e3 * x:.2f}e-3"


def beside(ours: str, paper: str | None) -> str:
    return ours if paper is None else f"{ours} ({paper})"


def spread(stats: dict, key: str, fmt) -> str:
    """One cell over the training seeds (reproduce.over_seeds' statistics): "median · mean
    [low, high]", the bootstrap 95% interval of the mean in brackets; "value [low, high]"
    where median and mean agree (one seed), and the value alone where the interval is one
    point (one seed, no trials)."""
    median, mean, low, high = (fmt(stats[stat][key]) for stat in ("median", "mean", "low", "high"))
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
    return "\n".join(lines)


def table1(results: dict) -> str:
    """Table 1 in the paper's layout with the paper's numbers in brackets, each cell over the
    training seeds (spread), then the columns the paper does not have (medians over the
    seeds): errors from the tracker's latent (history), one-step exactness where nothing is
    aliased, MPC, the ablation with a sensor that sees the whole grid, and which differences
    between VAD and the others are outside the noise of seeds and trials."""
    rows = results["rows"]
    paper = {kind: PAPER_TABLE1.get(kind, {}) for kind in rows}
    two = "{:.2f}".format

    def cell(kind, key, fmt):
        value = paper[kind].get(key)
        return beside(spread(rows[kind], key, fmt), None if value is None else fmt(value))

    lines = [seeds_note(results), "",
             "| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step "
             "| 5 step | 10 step |", "|---|---|---|---|---|---|---|"]
    for kind in rows:
        lines.append(f"| {NAMES[kind]} | {cell(kind, 'lqr_mean', two)} | {cell(kind, 'lqr_std', two)} "
                     f"| {cell(kind, 'reconstruction', '{:.2e}'.format)} | {cell(kind, 'pred_1', milli)} "
                     f"| {cell(kind, 'pred_5', milli)} | {cell(kind, 'pred_10', milli)} |")
    median = {kind: stats["median"] for kind, stats in rows.items()}
    lines += ["", "Medians over the seeds:", "",
              "| Method | Prediction with history 1 step | 5 step | 10 step | one step exact, unaliased x_t "
              "| LQR on goal | MPC Pose Error Mean | MPC Std | MPC on goal |", "|---|---|---|---|---|---|---|---|---|"]
    for kind, r in median.items():
        lines.append(f"| {NAMES[kind]} | {milli(r['history_1'])} | {milli(r['history_5'])} | {milli(r['history_10'])} "
                     f"| {r['unaliased_exact']:.1%} | {r['lqr_success']:.0%} | {r['mpc_mean']:.2f} | {r['mpc_std']:.2f} "
                     f"| {r['mpc_success']:.0%} |")
    lines += ["", "Ablation: the same recipes trained for a sensor that sees the whole 20 x 20 grid (no two states alike; "
              "medians over the seeds):", "",
              "| Method | LQR Pose Error Mean, 12 x 8 window | on goal | full window | on goal | Prediction Error 1 step, "
              "full window |", "|---|---|---|---|---|---|"]
    for kind, r in median.items():
        lines.append(f"| {NAMES[kind]} | {r['lqr_mean']:.2f} | {r['lqr_success']:.0%} | {r['full_lqr_mean']:.2f} "
                     f"| {r['full_lqr_success']:.0%} | {milli(r['full_pred_1'])} |")
    if results.get("differences"):
        lines += ["", "Differences of the mean pose error [cells], VAD against each other model:", "",
                  differences_table({{"lqr_mean": "LQR", "mpc_mean": "MPC"}[k]: v for k, v in results["differences"].items()},
                                    two, "cells")]
    lines.append(f"\nPose errors in cells (Manhattan) after {results['control']['steps']} steps over "
                 f"{results['n_trials']} trials per seed; errors are per-pixel MSE on the test trajectories; the encoder "
                 f"floor (the smallest 1-step error from x_t alone) is {milli(results['encoder_floor'])}.")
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


def latent_tables(results: dict) -> str:
    """The three tables of `reproduce latent-analysis`."""
    return "\n\n".join(["## Latent topology (Fig. B.4)", topology_table(results["topology"]),
                         "## Table 5: noise sensitivity", table5(results["noise"]),
                         "## Table 4: embedding cost", table4(results["embedding"])])


# The paper's Tables 2 and 6 (rod grasping): {sensor: {kind: {diameter: (mean, std)}}}.
# Table 2 pose errors in mm; Table 6 final imprint errors (bubbles in 1e-6 m, gelslim unitless),
# on the real sensors: our imprint errors are per-pixel MSE of simulated [0, 1] images instead.
PAPER_TABLE2 = {
    "bubbles": {"ae": {20: (41.79, 37.69), 15: (27.27, 36.92), 30: (53.86, 52.44)},
                "e2c": {20: (25.29, 31.65), 15: (77.11, 58.14), 30: (31.08, 23.82)},
                "ad": {20: (58.05, 36.27), 15: (65.46, 31.37), 30: (62.26, 39.04)},
                "vad": {20: (5.23, 4.06), 15: (10.91, 3.99), 30: (7.68, 2.67)}},
    "gelslim": {"ae": {20: (16.77, 22.67), 15: (27.27, 36.92), 30: (11.66, 16.29)},
                "e2c": {20: (14.45, 15.15), 15: (18.22, 10.26), 30: (16.01, 9.69)},
                "ad": {20: (64.13, 18.00), 15: (40.61, 36.96), 30: (80.22, 11.74)},
                "vad": {20: (8.54, 16.01), 15: (8.98, 7.27), 30: (10.39, 19.83)}},
}
PAPER_TABLE6 = {
    "bubbles": {"ae": {20: (8.6062, 4.3312), 15: (2.3818, 2.1589), 30: (15.269, 12.121)},
                "e2c": {20: (5.9678, 5.2829), 15: (4.4046, 4.6345), 30: (3.9464, 2.0997)},
                "ad": {20: (6.5889, 3.4163), 15: (3.3810, 1.9211), 30: (11.281, 3.8071)},
                "vad": {20: (2.3723, 1.0926), 15: (0.6295, 0.2842), 30: (3.1057, 2.67)}},
    "gelslim": {"ae": {20: (30.009, 9.90), 15: (27.22, 4.17), 30: (18.84, 8.319)},
                "e2c": {20: (25.28, 7.576), 15: (29.20, 7.27), 30: (19.05, 5.79)},
                "ad": {20: (21.076, 3.75), 15: (29.24, 11.45), 30: (15.98, 1.51)},
                "vad": {20: (19.631, 12.252), 15: (23.91, 9.44), 30: (14.52, 6.34)}},
}


def rod_table(results: dict, sensor: str, metric: str, paper: dict, fmt) -> str:
    """Table 2 (metric "pose") or Table 6 ("imprint") for one sensor: per rod each model's mean
    over the seeds (spread) and the median std, with the paper's numbers in brackets, and the
    range of the means over the seeds."""
    diameters = results["diameters"]
    head = "| Method | " + " | ".join(f"{d:g} mm{' (train)' if i == 0 else ''} Mean | Std | Means, min to max over seeds"
                                       for i, d in enumerate(diameters)) + " |"
    lines = [head, "|---" * (1 + 3 * len(diameters)) + "|"]
    for kind, stats in results["rows"][sensor].items():
        cells = []
        for d in diameters:
            key = f"{metric}_{d:g}_mean"
            p_mean, p_std = paper[sensor][kind][int(d)]
            cells += [f"{spread(stats, key, fmt)} ({p_mean:g})", f"{fmt(stats['median'][f'{metric}_{d:g}_std'])} ({p_std:g})",
                      f"{fmt(stats['min'][key])} to {fmt(stats['max'][key])}"]
        lines.append(f"| {NAMES[kind]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rod_tables(results: dict) -> str:
    """`reproduce rod`: Tables 2 and 6, which pose differences are outside the noise, and the
    prediction errors, for each sensor."""
    control = results["control"]
    two = "{:.2f}".format
    parts = [f"Ours (paper). {seeds_note(results)} Means over {control['n_trials']} trials of {control['steps']} LQR "
             "steps from random starts to the goal pose (paper: 20 trials); models trained on the 20 mm rod only."]
    for sensor in results["rows"]:
        rows = results["rows"][sensor]
        parts += [f"## Table 2, {sensor}: final pose error [mm]",
                  rod_table(results, sensor, "pose", PAPER_TABLE2, two),
                  f"## Table 6, {sensor}: final imprint error (per-pixel MSE to the goal imprint; paper: "
                  f"{'1e-6 m' if sensor == 'bubbles' else 'image difference'} on the real sensor)",
                  rod_table(results, sensor, "imprint", PAPER_TABLE6, sci)]
        if results.get("differences", {}).get(sensor):
            named = {f"{key.split('_')[1]} mm rod": row for key, row in results["differences"][sensor].items()}
            parts += [f"## Table 2, {sensor}: VAD's mean pose error against each other model's", differences_table(named, two, "mm")]
        parts += [f"## Prediction errors, {sensor} (20 mm rod, test trajectories; medians over seeds)",
                  error_table({kind: {"reconstruction": r["median"]["reconstruction"],
                                      **{h: r["median"][f"pred_{h}"] for h in (1, 5, 10)}}
                               for kind, r in rows.items()})]
    return "\n\n".join(parts)


# The paper's Table 3 (tactile cartpole, real robot, 20 trials): steps survived (mean, std), rod angle error [rad].
PAPER_TABLE3 = {"ae": (11.84, 7.42, 0.2949), "e2c": (8.12, 3.17, 0.2682), "ad": (11.73, 7.95, 0.2057),
                "vad": (73.06, 23.25, 0.09267)}
REFERENCE_NAMES = {"oracle": "oracle (true pose)", "noisy oracle": "oracle, noisy pose", "none": "no correction"}


def table3(results: dict) -> str:
    """`reproduce cartpole`: Table 3 for each sensor, the paper's numbers in brackets: per
    method the steps and angle over the training seeds (spread), the median std, the range of
    the mean steps over the seeds, and which differences of VAD's steps are outside the noise."""
    protocol = results["protocol"]
    parts = [f"Ours (paper). {protocol['n_trials']} trials (paper: 20) of at most {protocol['max_steps']} steps per seed; "
             f"low level: the rod world's models with latent LQR, or a reference; the noisy oracle sees the pose with "
             f"Gaussian noise of std {results['noise']} (mm, mm, rad). {seeds_note(results)}"]
    spread_column = len(results["seeds"]) > 1
    for sensor, rows in results["rows"].items():
        head = ["Method", "Steps Mean", "Std", "Rod angle error [rad]"]
        head += ["Steps Mean, min to max over seeds"] * spread_column + ["ended: slip / drop / cap (median)"]
        lines = [f"## Table 3, {sensor}", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for method, stats in rows.items():
            row, paper = stats["median"], PAPER_TABLE3.get(method, (None, None, None))
            ours = (spread(stats, "steps_mean", "{:.2f}".format), f"{row['steps_std']:.2f}",
                    spread(stats, "angle", "{:.4f}".format))
            cells = [NAMES.get(method) or REFERENCE_NAMES[method]]
            cells += [beside(value, None if reference is None else f"{reference:g}") for value, reference in zip(ours, paper)]
            cells += [f"{stats['min']['steps_mean']:.2f} to {stats['max']['steps_mean']:.2f}"] * spread_column
            cells += [" / ".join(f"{row[why]:g}" for why in ("slip", "drop", "cap"))]
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
        if results.get("differences", {}).get(sensor):
            parts += [f"## Table 3, {sensor}: VAD's mean steps against each other low level's",
                      differences_table({"steps survived": results["differences"][sensor]["steps_mean"]},
                                        "{:.1f}".format, "steps")]
    return "\n\n".join(parts)


def cartpole_table(results: dict) -> str:
    """Cartpole trials of one training seed: {low level name: Trials} -> a Markdown
    table of the steps survived (mean, std), the rod angle error and how the trials ended."""
    lines = ["| low level | steps survived, mean | std | rod angle error [rad] | ended: slip / drop / cap |",
             "|---|---|---|---|---|"]
    for name, result in results.items():
        ended = [reason or "cap" for reason in result.reasons]
        lines.append(f"| {REFERENCE_NAMES.get(name, name)} | {result.steps.mean():.1f} | {result.steps.std():.1f} | "
                     f"{angle_error(result):.4f} | " + " / ".join(str(ended.count(why)) for why in ("slip", "drop", "cap")) + " |")
    return "\n".join(lines)


def bounds_table(bounds: dict) -> str:
    """{world: {what it knows: reproduce.bound_row}} -> one row per world: per ideal controller
    the share of trials that reached the goal and the mean final pose error."""
    columns = list(dict.fromkeys(column for row in bounds.values() for column in row))
    lines = ["| world | " + " | ".join(columns) + " |", "|---" * (1 + len(columns)) + "|"]
    for world, row in bounds.items():
        cells = [f"{row[c]['reached']:.0%} · {row[c]['error']:.2f}" if c in row else "-" for c in columns]
        lines.append(f"| {world} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def collar_table(rows: dict) -> str:
    """{handle: {kind: over_seeds statistics}} of one sensor -> per model, on each rod, the mean
    final pose error (spread over the seeds), the share of trials that reached the goal and, on
    the collar, the share of the failed trials that started where the imprint hides the side."""
    two, share = "{:.2f}".format, "{:.0%}".format
    lines = ["| Method | plain rod: error [mm] | reached | collar: error [mm] | reached | "
             "failed trials from two-sided starts |", "|---" * 6 + "|"]
    for kind in rows["collar"]:
        plain, collar = rows["plain"][kind], rows["collar"][kind]
        lines.append(f"| {NAMES[kind]} | {spread(plain, 'error', two)} | {share(plain['median']['reached'])} | "
                     f"{spread(collar, 'error', two)} | {share(collar['median']['reached'])} | "
                     f"{share(collar['median']['failed_two_sided'])} (of all starts: "
                     f"{share(collar['median']['two_sided_starts'])}) |")
    return "\n".join(lines)


def aliasing_cost_tables(results: dict) -> str:
    """`reproduce aliasing-cost`: the ideal controllers' bounds on every world, the four models
    on the plain rod and the collar rod, and Table 3 on the cartpole holding the collar."""
    tolerance = results["tolerance_mm"]
    parts = ["## What aliasing costs control: ideal controllers (they know the true dynamics)",
             "Each cell: the share of trials that reached the goal · the mean final pose error. Reached: exactly on the "
             f"goal (moving block, cells), within {tolerance:g} mm (rod, mm), every step survived (cartpole; its error "
             "is the pose in hand at the end). Acting on the belief's member nearest the goal or its mean; the cartpole "
             "has no filter (the cart's pushes are unknown to any dynamics).",
             bounds_table(results["bounds"])]
    for sensor, rows in results["rod"].items():
        parts += [f"## The four models on the plain rod and the rod with a collar, {sensor} (Table 2's protocol)",
                  f"Error: median · mean [bootstrap 95% interval] over the training seeds {results['seeds']} and "
                  f"the trials; reached: median over the seeds of the share within {tolerance:g} mm; two-sided starts: "
                  "poses whose imprint is shared with poses on both sides of the goal.",
                  collar_table(rows)]
    protocol = results["protocol"]
    for sensor, rows in results["rows"].items():
        lines = [f"## Table 3 on the cartpole holding the collar, {sensor} ({protocol['n_trials']} trials of at most "
                 f"{protocol['max_steps']} steps)",
                 "| low level | steps survived | ended: slip / drop / cap (median) | aliased poses seen |", "|---|---|---|---|"]
        for method, stats in rows.items():
            row = stats["median"]
            lines.append(f"| {NAMES.get(method) or REFERENCE_NAMES.get(method, method)} | "
                         f"{spread(stats, 'steps_mean', '{:.1f}'.format)} | "
                         + " / ".join(f"{row[why]:g}" for why in ("slip", "drop", "cap"))
                         + f" | {row['aliased_seen']:.0%} |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)
