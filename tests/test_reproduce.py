"""python -m tvad_mini reproduce: the table layout, and one quick end-to-end run."""
import json

import pytest

from tvad_mini.__main__ import main
from tvad_mini.reproduce import run
from tvad_mini.tables import table1


def fake_results():
    row = {"lqr_mean": 0.5, "lqr_std": 1.0, "lqr_success": 0.9, "mpc_mean": 0.4, "mpc_std": 0.8, "mpc_success": 0.95,
           "reconstruction": 1e-3, "pred_1": 2e-3, "pred_5": 3e-3, "pred_10": 4e-3, "history_1": 1e-3,
           "history_5": 2.5e-3, "history_10": 3.5e-3, "unaliased_exact": 0.987, "full_lqr_mean": 0.0,
           "full_lqr_std": 0.0, "full_lqr_success": 1.0, "full_pred_1": 1.5e-3}
    return {"rows": {"ae": row, "vad": row}, "control": {"steps": 10}, "n_trials": 100, "encoder_floor": 9e-3}


def test_table1_layout():
    table = table1(fake_results()).splitlines()
    assert table[2].startswith("| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step")
    # ours, then the paper's Table 1 in brackets
    assert table[4] == ("| AE | 0.50 (2.13) | 1.00 (4.36) | 1.00e-03 (2.21e-03) | 2.00e-3 (21.19e-3) | 3.00e-3 (318.40e-3) "
                        "| 4.00e-3 (1045.30e-3) |")
    assert table[5].startswith("| VAD (ours) | 0.50 (0.53) |")
    assert "| VAD (ours) | 1.00e-3 | 2.50e-3 | 3.50e-3 | 98.7% | 90% | 0.40 | 0.80 | 95% |" in table
    assert "| VAD (ours) | 0.50 | 90% | 0.00 | 100% | 1.50e-3 |" in table


def test_jobs_only_where_a_task_runs_models_in_parallel():
    with pytest.raises(ValueError, match="jobs"):
        run("moving-block", quick=True, out=None, json_path=None, jobs=2)
    with pytest.raises(ValueError, match="jobs"):
        run("rod", quick=True, out=None, json_path=None, jobs=0)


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
    assert numbers["quick"] is True and set(numbers["rows"]) == {"ae", "e2c", "ad", "vad"}
    for row in numbers["rows"].values():
        assert 0 <= row["lqr_success"] <= 1 and row["lqr_mean"] >= 0 and row["pred_10"] > 0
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
    low = {k: v / 2 for k, v in stats.items()}
    row = {"median": stats, "min": low, "max": {k: 2 * v for k, v in stats.items()}}
    return {"rows": {"bubbles": {"ae": row, "vad": row}}, "seeds": [0, 1, 2], "diameters": [20.0, 15.0, 30.0],
            "control": {"steps": 20, "n_trials": 50}}


def test_rod_tables_layout():
    from tvad_mini.tables import rod_tables
    text = rod_tables(fake_rod_results())
    assert "## Table 2, bubbles: final pose error [mm]" in text and "## Table 6, bubbles" in text
    # ours, the paper's in brackets, then the range of the means over the seeds
    assert "| VAD (ours) | 4.00 (5.23) | 2.00 (4.06) | 2.00 to 8.00 | 4.00 (10.91) |" in text
    assert "| AE | 2.000e-04 (8.6062) |" in text
    assert "medians over the training seeds [0, 1, 2]" in text.lower()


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
            assert stats["median"] == run == stats["min"] == stats["max"]         # one seed: its own numbers
            assert all(run[f"pose_{d}_mean"] >= 0 for d in (20, 15, 30)) and run["pred_10"] > 0


def fake_cartpole_results(seeds=(0, 1, 2)):
    row = {"steps_mean": 150.0, "steps_std": 20.0, "angle": 0.05, "slip": 3, "drop": 0, "cap": 17}
    stats = {"median": row, "min": {**row, "steps_mean": 100.0}, "max": {**row, "steps_mean": 200.0}}
    return {"rows": {"gelslim": {"vad": stats, "none": stats}}, "seeds": list(seeds), "noise": (2.0, 5.0, 0.1),
            "protocol": {"n_trials": 20, "max_steps": 200, "seed": 0}}


def test_table3_layout():
    from tvad_mini.tables import table3
    text = table3(fake_cartpole_results())
    assert "## Table 3, gelslim" in text and "at most 200 steps" in text
    # ours, the paper's in brackets, the range over the seeds, how the trials ended
    assert "| VAD (ours) | 150.00 (73.06) | 20.00 (23.25) | 0.0500 (0.09267) | 100.00 to 200.00 | 3 / 0 / 17 |" in text
    assert "| no correction | 150.00 | 20.00 | 0.0500 | 100.00 to 200.00 | 3 / 0 / 17 |" in text
    single = table3(fake_cartpole_results(seeds=(0,)))
    assert "| VAD (ours) | 150.00 (73.06) | 20.00 (23.25) | 0.0500 (0.09267) | 3 / 0 / 17 |" in single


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
