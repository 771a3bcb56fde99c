"""Every Markdown table the CLI and the lessons print: Table 1, prediction errors, latent
topology, Tables 4 and 5. Plain functions from result dicts to text."""
from __future__ import annotations

NAMES = {"ae": "AE", "e2c": "E2C", "ad": "AD", "vad": "VAD (ours)"}


def error_table(results: dict) -> str:
    """Markdown table, one row per model kind: {kind: prediction_errors(...)} -> str."""
    horizons = [h for h in next(iter(results.values())) if h != "reconstruction"]
    head = "| Method | Reconstruction Error | " + " | ".join(f"Prediction Error {h} step" for h in horizons) + " |"
    rule = "|---" * (2 + len(horizons)) + "|"
    rows = [f"| {NAMES.get(kind, kind)} | " + " | ".join(f"{errors[key]:.3e}" for key in ["reconstruction", *horizons])
            + " |" for kind, errors in results.items()]
    return "\n".join([head, rule, *rows])


def table1(results: dict) -> str:
    """Table 1 in the paper's layout, then the MPC rows."""
    head = ("| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step "
            "| 5 step | 10 step |\n|---|---|---|---|---|---|---|")
    lines = [head]
    for kind, r in results["rows"].items():
        lines.append(f"| {NAMES[kind]} | {r['lqr_mean']:.2f} | {r['lqr_std']:.2f} | {r['reconstruction']:.2e} | "
                     f"{1e3 * r['pred_1']:.2f}e-3 | {1e3 * r['pred_5']:.2f}e-3 | {1e3 * r['pred_10']:.2f}e-3 |")
    lines += ["", "| Method | MPC Pose Error Mean | MPC Std | exactly on goal (LQR) | exactly on goal (MPC) |",
              "|---|---|---|---|---|"]
    for kind, r in results["rows"].items():
        lines.append(f"| {NAMES[kind]} | {r['mpc_mean']:.2f} | {r['mpc_std']:.2f} | {r['lqr_success']:.0%} | "
                     f"{r['mpc_success']:.0%} |")
    lines.append(f"\nPose errors in cells (Manhattan) after {results['control']['steps']} steps over "
                 f"{results['n_trials']} trials; errors are per-pixel MSE; encoder floor {results['encoder_floor']:.2e}.")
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
