"""python -m tvad_mini reproduce: the table layout, and one quick end-to-end run."""
import json

import numpy as np
import pytest

from tvad_mini.__main__ import main
from tvad_mini.reproduce import run
from tvad_mini.tables import table1


def fake_stats(row: dict, mean_shift: float = 0.0) -> dict:
    """over_seeds' statistics of a row: median the row, mean shifted, interval half to twice."""
    return {"median": row, "mean": {k: v + mean_shift for k, v in row.items()}, "min": row, "max": row,
            "low": {k: v / 2 for k, v in row.items()}, "high": {k: 2 * v for k, v in row.items()}}


def fake_results():
    row = {"lqr_mean": 0.5, "lqr_std": 1.0, "lqr_success": 0.9, "mpc_mean": 0.4, "mpc_std": 0.8, "mpc_success": 0.95,
           "reconstruction": 1e-3, "pred_1": 2e-3, "pred_5": 3e-3, "pred_10": 4e-3, "history_1": 1e-3,
           "history_5": 2.5e-3, "history_10": 3.5e-3, "unaliased_exact": 0.987, "full_lqr_mean": 0.0,
           "full_lqr_std": 0.0, "full_lqr_success": 1.0, "full_pred_1": 1.5e-3}
    gap = {"difference": -1.5, "low": -2.0, "high": -1.0, "clear": True}
    return {"rows": {"ae": fake_stats(row, 0.25), "vad": fake_stats(row)}, "control": {"steps": 10}, "n_trials": 100,
            "encoder_floor": 9e-3, "seeds": [0, 1, 2, 3, 4],
            "differences": {"lqr_mean": {"ae": gap}, "mpc_mean": {"ae": {**gap, "high": 0.5, "clear": False}}}}


def test_table1_layout():
    table = table1(fake_results()).splitlines()
    assert "over the training seeds [0, 1, 2, 3, 4]: median · mean [bootstrap 95% interval" in table[0]
    assert table[2].startswith("| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step")
    # ours (median · mean [interval]), then the paper's Table 1 in brackets
    assert table[4].startswith("| AE | 0.50 · 0.75 [0.25, 1.00] (2.13) | 1.00 · 1.25 [0.50, 2.00] (4.36) |")
    assert table[5].startswith("| VAD (ours) | 0.50 [0.25, 1.00] (0.53) |")      # median = mean: one number
    assert "| VAD (ours) | 1.00e-3 | 2.50e-3 | 3.50e-3 | 98.7% | 90% | 0.40 | 0.80 | 95% |" in table
    assert "| VAD (ours) | 0.50 | 90% | 0.00 | 100% | 1.50e-3 |" in table
    assert "| LQR | -1.50 [-2.00, -1.00]: clear |" in table
    assert "| MPC | -1.50 [-2.00, 0.50]: within the noise |" in table


def test_over_seeds_bootstraps_seeds_and_trials():
    from tvad_mini.reproduce import contrasts, over_seeds
    rng = np.random.default_rng(0)
    runs = {seed: {"error": 0.0, "scalar": float(seed), "_trials": {"error": rng.normal(seed, 1.0, 50)}}
            for seed in range(5)}
    stats = over_seeds(runs)
    assert stats["median"]["scalar"] == 2.0 and stats["mean"]["scalar"] == 2.0
    assert stats["min"]["scalar"] == 0.0 and stats["max"]["scalar"] == 4.0
    assert stats["low"]["error"] < stats["mean"]["error"] < stats["high"]["error"]
    assert abs(stats["mean"]["error"] - np.mean([run["_trials"]["error"].mean() for run in runs.values()])) < 1e-12
    # seeds that disagree widen the interval far beyond what the trials alone would give
    assert stats["high"]["error"] - stats["low"]["error"] > 1.0
    far = {seed: {"error": 0.0, "_trials": {"error": run["_trials"]["error"] + 10}} for seed, run in runs.items()}
    gaps = contrasts({"vad": runs, "ae": far, "ad": runs}, ("error",))["error"]
    assert gaps["ae"]["clear"] and gaps["ae"]["high"] < 0 and not gaps["ad"]["clear"]
    assert over_seeds(runs) == stats            # seeded: the same numbers every time


def test_jobs_only_where_a_task_runs_models_in_parallel():
    with pytest.raises(ValueError, match="jobs"):
        run("latent-analysis", quick=True, out=None, json_path=None, jobs=2)
    for jobs in (0, -1, 1.5):
        with pytest.raises(ValueError, match="jobs"):
            run("rod", quick=True, out=None, json_path=None, jobs=jobs)


def test_outputs_checked_before_any_work(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("")
    with pytest.raises(ValueError, match="--out must be a folder"):
        run("moving-block", quick=True, out=a_file, json_path=None)
    with pytest.raises(ValueError, match="--json: the folder"):
        run("rod", quick=True, out=None, json_path=tmp_path / "missing" / "r.json")
    with pytest.raises(ValueError, match="--json must be a file name"):
        run("rod", quick=True, out=None, json_path=tmp_path)


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task"):
        run("pendulum", quick=True, out=None, json_path=None)
    with pytest.raises(SystemExit):
        main(["reproduce", "pendulum"])


def test_quick_run_writes_table_json_and_figures(tmp_path, capsys):
    assert main(["reproduce", "moving-block", "--quick", "--no-progress", "--out", str(tmp_path),
                 "--json", str(tmp_path / "table1.json")]) == 0
    printed = capsys.readouterr().out
    assert "| VAD (ours) |" in printed and "MPC Pose Error Mean" in printed and "full window" in printed
    numbers = json.loads((tmp_path / "table1.json").read_text())
    assert numbers["quick"] is True and set(numbers["rows"]) == {"ae", "e2c", "ad", "vad"} and numbers["seeds"] == [0]
    for stats in numbers["rows"].values():
        row = stats["median"]
        assert 0 <= row["lqr_success"] <= 1 and row["lqr_mean"] >= 0 and row["pred_10"] > 0
        assert stats["low"]["lqr_mean"] <= row["lqr_mean"] <= stats["high"]["lqr_mean"]
    assert set(numbers["differences"]["lqr_mean"]) == {"ae", "e2c", "ad"}
    for name in ("moving_block_latents.png", "moving_block_control.png"):
        assert (tmp_path / name).stat().st_size > 1000


def test_quick_latent_analysis(tmp_path, capsys):
    assert main(["reproduce", "latent-analysis", "--quick", "--no-progress", "--out", str(tmp_path),
                 "--json", str(tmp_path / "latent.json")]) == 0
    printed = capsys.readouterr().out
    for heading in ("Latent topology", "Table 5", "Table 4"):
        assert heading in printed
    numbers = json.loads((tmp_path / "latent.json").read_text())
    assert len(numbers["noise"]["vad"]["latent"]) == 7 and "_z_gth" not in numbers["noise"]["vad"]
    assert numbers["embedding"]["batch_sizes"] == [1, 10, 100]
    assert (tmp_path / "latent_inference.png").stat().st_size > 1000


def test_public_drops_private_keys():
    from tvad_mini.reproduce import public
    import numpy as np
    assert public({"a": 1, "_b": 2, "c": {"_d": 3, "e": [np.float64(1.5)]}}) == {"a": 1, "c": {"e": [1.5]}}


def fake_rod_results():
    stats = {}
    for d in (20, 15, 30):
        for metric, value in (("pose", 4.0), ("imprint", 2e-4)):
            stats[f"{metric}_{d}_mean"], stats[f"{metric}_{d}_std"] = value, value / 2
    stats.update({"reconstruction": 1e-3, "pred_1": 2e-3, "pred_5": 3e-3, "pred_10": 4e-3})
    row = fake_stats(stats)
    return {"rows": {"bubbles": {"ae": row, "vad": row}}, "seeds": [0, 1, 2], "diameters": [20.0, 15.0, 30.0],
            "control": {"steps": 20, "n_trials": 50}}


def test_rod_tables_layout():
    from tvad_mini.tables import rod_tables
    text = rod_tables(fake_rod_results())
    assert "## Table 2, bubbles: final pose error [mm]" in text and "## Table 6, bubbles" in text
    # ours over the seeds (paper), the median std (paper), then the range of the means over the seeds
    assert "| VAD (ours) | 4.00 [2.00, 8.00] (5.23) | 2.00 (4.06) | 4.00 to 4.00 | 4.00 [2.00, 8.00] (10.91) |" in text
    assert "| AE | 2.000e-04 [1.000e-04, 4.000e-04] (8.6062) |" in text
    assert "over the training seeds [0, 1, 2]" in text


def test_quick_rod_run(tmp_path, capsys):
    """End to end with the seed-0 rod models (trained and cached on first use)."""
    assert main(["reproduce", "rod", "--quick", "--no-progress", "--jobs", "2", "--json", str(tmp_path / "rod.json")]) == 0
    printed = capsys.readouterr().out
    for heading in ("Table 2, bubbles", "Table 6, gelslim", "Prediction errors, gelslim"):
        assert heading in printed
    numbers = json.loads((tmp_path / "rod.json").read_text())
    assert numbers["seeds"] == [0] and set(numbers["rows"]) == {"bubbles", "gelslim"}
    for sensor in ("bubbles", "gelslim"):
        for kind, stats in numbers["rows"][sensor].items():
            run = numbers["per_seed"][sensor][kind]["0"]
            assert stats["median"] == run == stats["mean"] == stats["min"] == stats["max"]   # one seed: its own numbers
            assert stats["low"]["pose_20_mean"] <= run["pose_20_mean"] <= stats["high"]["pose_20_mean"]
            assert all(run[f"pose_{d}_mean"] >= 0 for d in (20, 15, 30)) and run["pred_10"] > 0


def fake_cartpole_results(seeds=(0, 1, 2)):
    row = {"steps_mean": 150.0, "steps_std": 20.0, "angle": 0.05, "slip": 3, "drop": 0, "cap": 17}
    stats = {**fake_stats(row), "min": {**row, "steps_mean": 100.0}, "max": {**row, "steps_mean": 200.0}}
    return {"rows": {"gelslim": {"vad": stats, "none": stats}}, "seeds": list(seeds), "noise": (2.0, 5.0, 0.1),
            "protocol": {"n_trials": 20, "max_steps": 200, "seed": 0},
            "differences": {"gelslim": {"steps_mean": {"none": {"difference": 120.0, "low": 100.0, "high": 140.0,
                                                                "clear": True}}}}}


def test_table3_layout():
    from tvad_mini.tables import table3
    text = table3(fake_cartpole_results())
    assert "## Table 3, gelslim" in text and "at most 200 steps" in text
    # ours over the seeds, the paper's in brackets, the range over the seeds, how the trials ended
    assert ("| VAD (ours) | 150.00 [75.00, 300.00] (73.06) | 20.00 (23.25) | 0.0500 [0.0250, 0.1000] (0.09267) "
            "| 100.00 to 200.00 | 3 / 0 / 17 |") in text
    assert "| no correction | 150.00 [75.00, 300.00] | 20.00 | 0.0500 [0.0250, 0.1000] | 100.00 to 200.00 | 3 / 0 / 17 |" in text
    assert "| steps survived | 120.0 [100.0, 140.0]: clear |" in text
    single = table3(fake_cartpole_results(seeds=(0,)))
    assert "| VAD (ours) | 150.00 [75.00, 300.00] (73.06) | 20.00 (23.25) | 0.0500 [0.0250, 0.1000] (0.09267) | 3 / 0 / 17 |" in single


def test_quick_cartpole_run(tmp_path, capsys):
    """End to end with the seed-0 rod models (cached by the quick rod run above, else trained)."""
    assert main(["reproduce", "cartpole", "--quick", "--no-progress", "--json", str(tmp_path / "t3.json")]) == 0
    printed = capsys.readouterr().out
    assert "Table 3, bubbles" in printed and "Table 3, gelslim" in printed
    numbers = json.loads((tmp_path / "t3.json").read_text())
    assert numbers["seeds"] == [0] and numbers["protocol"]["max_steps"] == 50
    for sensor in ("bubbles", "gelslim"):
        rows = numbers["rows"][sensor]
        assert set(rows) == {"ae", "e2c", "ad", "vad", "oracle", "none", "noisy oracle"}
        assert rows["oracle"]["median"]["steps_mean"] == 50 and rows["oracle"]["median"]["cap"] == 5
        for stats in rows.values():
            row = stats["median"]
            assert 0 <= row["steps_mean"] <= 50 and row["slip"] + row["drop"] + row["cap"] == 5


def fake_aliasing_cost_results():
    bound = {"reached": 0.87, "error": 0.73, "steps": 10.0}
    row = {"error": 30.0, "reached": 0.1, "failed_two_sided": 0.4, "two_sided_starts": 0.4}
    pole = {"steps_mean": 100.0, "steps_std": 0.0, "angle": 0.01, "slip": 0, "drop": 0, "cap": 20, "aliased_seen": 0.02}
    return {"seeds": [0, 1, 2], "tolerance_mm": 5.0, "protocol": {"n_trials": 20, "max_steps": 200},
            "bounds": {"moving block": {"state": {**bound, "reached": 1.0}, "observation, nearest": bound},
                       "cartpole": {"state": {**bound, "reached": 1.0}}},
            "rod": {"bubbles": {"plain": {"vad": fake_stats(row)}, "collar": {"vad": fake_stats(row, 1.0)}}},
            "rows": {"bubbles": {"vad": fake_stats(pole), "perfect encoder": fake_stats(pole)}}}


def test_aliasing_cost_layout():
    from tvad_mini.tables import aliasing_cost_tables
    text = aliasing_cost_tables(fake_aliasing_cost_results())
    assert "| world | state | observation, nearest |" in text
    assert "| moving block | 100% · 0.73 | 87% · 0.73 |" in text and "| cartpole | 100% · 0.73 | - |" in text
    assert "| VAD (ours) | 30.00 [15.00, 60.00] | 10% | 30.00 · 31.00 [15.00, 60.00] | 10% | 40% (of all starts: 40%) |" in text
    assert "| perfect encoder | 100.0 [50.0, 200.0] | 0 / 0 / 20 | 2% |" in text


def test_quick_aliasing_cost_run(tmp_path, capsys):
    """End to end: the bounds on every world, the seed-0 bubbles models on both rods (trained and
    cached on first use) and the collar cartpole's quick Table 3."""
    assert main(["reproduce", "aliasing-cost", "--quick", "--no-progress", "--json", str(tmp_path / "cost.json")]) == 0
    printed = capsys.readouterr().out
    assert "What aliasing costs control" in printed and "Table 3 on the cartpole holding the collar, bubbles" in printed
    numbers = json.loads((tmp_path / "cost.json").read_text())
    bounds = numbers["bounds"]
    assert set(bounds) == {"moving block", "rod, bubbles", "rod, gelslim", "rod with a collar, bubbles",
                           "rod with a collar, gelslim", "cartpole, bubbles", "cartpole, gelslim",
                           "cartpole with a collar, bubbles", "cartpole with a collar, gelslim"}
    for world, row in bounds.items():
        assert row["state"]["reached"] == 1.0, world
        assert ("history, nearest" in row) == (not world.startswith("cartpole")), world
    assert bounds["rod, bubbles"]["observation, nearest"]["reached"] == 1.0
    assert bounds["rod with a collar, gelslim"]["history, nearest"]["reached"] == 1.0
    assert bounds["rod with a collar, gelslim"]["observation, nearest"]["reached"] < 1.0
    assert numbers["seeds"] == [0] and set(numbers["rod"]) == {"bubbles"}
    for handle in ("plain", "collar"):
        assert set(numbers["rod"]["bubbles"][handle]) == {"ae", "e2c", "ad", "vad"}
    pole = numbers["rows"]["bubbles"]
    assert set(pole) == {"ae", "e2c", "ad", "vad", "oracle", "perfect encoder", "none"}
    assert pole["perfect encoder"]["median"]["steps_mean"] == pole["oracle"]["median"]["steps_mean"] == 50
