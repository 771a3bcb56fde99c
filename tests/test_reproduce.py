"""python -m tvad_mini reproduce: the table layout, and one quick end-to-end run."""
import json

import numpy as np
import pytest

from tvad_mini.__main__ import main
from tvad_mini.control import WEIGHTS_NOTE
from tvad_mini.protocols.moving_block import table1_tables
from tvad_mini.reproduce import run
from tvad_mini.protocols.cartpole import ENDINGS
from tvad_mini.results import Measured, by_method, contrasts


def measured(rows: dict) -> Measured:
    """A Measured of {seed: {metric: values}}."""
    return Measured.of(rows)


def fake_table1_results():
    def row(errors):
        return {"lqr": errors, "mpc": errors / 2, "reconstruction": 1e-3, ("prediction", 1): 2e-3,
                ("prediction", 5): 3e-3, ("prediction", 10): 4e-3, ("history", 1): 1e-3, ("history", 5): 2.5e-3,
                ("history", 10): 3.5e-3, "unaliased_exact": 0.987, "full_lqr": np.zeros(4), "full_prediction_1": 1.5e-3}
    methods = {"ae": measured({0: row(np.array([0.0, 1.0, 2.0, 3.0]))}), "vad": measured({0: row(np.zeros(4))})}
    return {"methods": methods, "control": {"steps": 10}, "n_trials": 4, "encoder_floor": 9e-3, "seeds": [0],
            "differences": contrasts(methods, ("lqr", "mpc"))}


def test_table1_layout():
    table = table1_tables(fake_table1_results()).splitlines()
    assert "over the training seeds [0]: median · mean [bootstrap 95% interval" in table[0]
    assert table[2].startswith("| Method | LQR Pose Error Mean | LQR Std | Reconstruction Error | Prediction Error 1 step")
    # one seed: the mean of its trials [bootstrap interval], then the paper's Table 1 in brackets; the std one number
    assert table[4].startswith("| AE | 1.50 [") and "(2.13) | 1.12 (4.36) | 1.00e-03 (2.21e-03) | 2.00e-3 (21.19e-3) |" in table[4]
    assert table[5].startswith("| VAD (ours) | 0.00 (0.53) | 0.00 (2.37) |")      # no spread: the value alone
    assert WEIGHTS_NOTE in table[-1]                     # the weights every protocol's LQR and MPC use
    assert "| VAD (ours) | 1.00e-3 | 2.50e-3 | 3.50e-3 | 98.7% | 100% | 0.00 | 0.00 | 100% |" in table
    assert "| AE | 1.00e-3 | 2.50e-3 | 3.50e-3 | 98.7% | 25% | 0.75 | 0.56 | 25% |" in table
    assert "| VAD (ours) | 0.00 | 100% | 0.00 | 100% | 1.50e-3 |" in table
    assert any(line.startswith("| LQR | -1.50 [") for line in table)


def test_differences_in_words_follow_the_intervals():
    from tvad_mini.tables import differences_words
    gaps = {"LQR": {"ae": {"difference": -7.5, "low": -8.9, "high": -6.2, "clear": True},
                    "ad": {"difference": 0.08, "low": -0.22, "high": 0.55, "clear": False}},
            "steps": {"e2c": {"difference": 20.0, "low": 5.0, "high": 35.0, "clear": True}}}
    words = differences_words(gaps, "{:.2f}".format, "cells").splitlines()
    assert words == ["- LQR: the mean of VAD (ours) is clearly below AE's (-7.50 cells [-8.90, -6.20]), within the "
                     "noise of AD's (0.08 cells [-0.22, 0.55]).",
                     "- steps: the mean of VAD (ours) is clearly above E2C's (20.00 cells [5.00, 35.00])."]


def test_measured_bootstraps_seeds_and_trials():
    rng = np.random.default_rng(0)
    runs = measured({seed: {"error": rng.normal(seed, 1.0, 50), "scalar": float(seed)} for seed in range(5)})
    scalar, error = runs.summary("scalar"), runs.summary("error")
    assert scalar.median == 2.0 and scalar.mean == 2.0 and scalar.min == 0.0 and scalar.max == 4.0
    assert error.low < error.mean < error.high
    assert abs(error.mean - runs.values("error").mean()) < 1e-12
    assert runs.values("error", np.std).shape == (5, 1)
    # seeds that disagree widen the interval far beyond what the trials alone would give
    assert error.high - error.low > 1.0
    far = measured({seed: {"error": row["error"] + 10} for seed, row in runs.by_seed.items()})
    gaps = contrasts({"vad": runs, "ae": far, "ad": runs}, ("error",))["error"]
    assert gaps["ae"]["clear"] and gaps["ae"]["high"] < 0 and not gaps["ad"]["clear"]
    assert runs.summary("error") == error            # seeded: the same numbers every time
    assert np.isnan(measured({0: {"x": float("nan")}}).summary("x").median)


def test_by_method_groups_rows_in_order():
    keys = [("bubbles", "vad", 0), ("bubbles", "ae", 0), ("gelslim", "vad", 0), ("bubbles", "vad", 1)]
    grouped = by_method(keys, [{"e": [1.0]}, {"e": [2.0]}, {"e": [3.0]}, {"e": [4.0]}])
    assert list(grouped) == ["bubbles", "gelslim"] and list(grouped["bubbles"]) == ["vad", "ae"]
    assert grouped["bubbles"]["vad"].seeds == [0, 1] and grouped["bubbles"]["vad"].values("e").tolist() == [[1.0], [4.0]]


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
    with pytest.raises(ValueError, match="--json: the folder"):
        run("rod", quick=True, out=tmp_path / "figures", json_path=tmp_path / "missing" / "r.json")
    with pytest.raises(ValueError, match="--json must be a file name"):
        run("rod", quick=True, out=None, json_path=tmp_path)


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task"):
        run("pendulum", quick=True, out=None, json_path=None)
    with pytest.raises(SystemExit):
        main(["reproduce", "pendulum"])


def test_quick_run_writes_table_json_and_figures(tmp_path, capsys):
    out = tmp_path / "out"      # not there yet, as in a fresh checkout: the README's main command
    assert main(["reproduce", "moving-block", "--quick", "--no-progress", "--out", str(out),
                 "--json", str(out / "table1.json")]) == 0
    printed = capsys.readouterr().out
    assert "| VAD (ours) |" in printed and "MPC Pose Error Mean" in printed and "full window" in printed
    numbers = json.loads((out / "table1.json").read_text())
    assert numbers["quick"] is True and set(numbers["methods"]) == {"ae", "e2c", "ad", "vad"} and numbers["seeds"] == [0]
    for method in numbers["methods"].values():
        errors, stats = method["per_seed"]["0"]["lqr"], method["summary"]["lqr"]
        assert len(errors) == 30 and min(errors) >= 0 and method["per_seed"]["0"]["prediction 10"][0] > 0
        assert stats["median"] == stats["mean"] == pytest.approx(np.mean(errors)) and stats["low"] <= stats["mean"] <= stats["high"]
    assert set(numbers["differences"]["lqr"]) == {"ae", "e2c", "ad"} and "_figures" not in numbers
    for name in ("moving_block_latents.png", "moving_block_control.png"):
        assert (out / name).stat().st_size > 1000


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


def test_public_writes_typed_results_as_json():
    from tvad_mini.results import public
    assert public({"a": 1, "_b": 2, "c": {"_d": 3, "e": [np.float64(1.5)]}}) == {"a": 1, "c": {"e": [1.5]}}
    written = public({"vad": Measured.of({0: {("pose", 20.0): np.array([1.0, 3.0]), "angle": 0.5}})})
    assert written["vad"]["per_seed"] == {"0": {"pose 20": [1.0, 3.0], "angle": [0.5]}}
    assert written["vad"]["summary"]["pose 20"]["mean"] == 2.0
    json.dumps(written)


CHART = {("chart", 0): 0.99, ("chart", 1): 0.031, ("chart", 2): 0.5, ("chart change", 0): float("nan"),
         ("chart change", 1): 0.2, ("chart change", 2): float("nan"), ("B column", 0): 0.44, ("B column", 1): 0.00612,
         ("B column", 2): 6.7}
CHART_ROW = "| 0.99 | 0.03 | 0.50 | all seen | 0.20 | all seen | 0.44 | 0.00612 | 6.7 |"


def fake_rod_results():
    def row(seed):
        return {"reconstruction": 1e-3, ("prediction", 1): 2e-3, ("prediction", 5): 3e-3, ("prediction", 10): 4e-3,
                **{(metric, d): np.array([value, 3 * value]) * (1 + seed) for d in (20.0, 15.0, 30.0)
                   for metric, value in (("pose", 2.0), ("imprint", 1e-4))}, **CHART}
    methods = {"ae": measured({0: row(0)}), "vad": measured({0: row(0), 1: row(1)})}
    return {"methods": {"bubbles": methods}, "seeds": [0, 1], "diameters": [20.0, 15.0, 30.0],
            "control": {"steps": 20, "n_trials": 2}}


def test_rod_tables_layout():
    from tvad_mini.protocols.rod import table2_tables
    text = table2_tables(fake_rod_results())
    assert "## Table 2, bubbles: final pose error [mm]" in text and "## Table 6, bubbles" in text
    assert WEIGHTS_NOTE in text
    # ours over the seeds (paper), the median std (paper), then the range of the means over the seeds
    assert "| VAD (ours) | 6.00 [" in text and "(5.23) | 3.00 (4.06) | 4.00 to 8.00 |" in text
    assert "| AE | 2.000e-04 [" in text and "(8.6062) | 1.000e-04 (4.3312) | 2.000e-04 to 2.000e-04 |" in text
    assert "over the training seeds [0, 1]" in text and "| AE | 1.000e-03 | 2.000e-03 |" in text
    # what each chart carries: a row per model and seed
    assert "| Method | Seed | R^2 x | R^2 y | R^2 theta | R^2 of the change of x, unseen |" in text
    assert f"| AE | 0 {CHART_ROW}" in text and f"| VAD (ours) | 1 {CHART_ROW}" in text


def test_rod_foretold_ranks_seeds_and_keeps_the_better_predictor_of_each_pair():
    from tvad_mini.protocols.rod import foretold, foretold_table, table2_tables
    seeds = [(1e-3, 2.0), (2e-3, 8.0), (3e-3, 4.0)]               # (10-step prediction error, pose error [mm])
    vad = measured({seed: {("prediction", 10): p, ("pose", 20.0): np.array([e - 1, e + 1])} for seed, (p, e) in enumerate(seeds)})
    # ranks (0, 1, 2) and (0, 2, 1): rho = 1 - 6 * 2 / (3 * 8); pairs keep seeds 0, 0 and 1
    assert foretold(vad) == pytest.approx({"spearman": 0.5, "mean": 14 / 3, "kept": 4.0})
    assert "| VAD (ours) | +0.5 | 4.7 | 4.0 |" in foretold_table({"vad": vad})
    assert "foretell" not in table2_tables(fake_rod_results())             # two seeds: no ranking


def test_quick_rod_run(tmp_path, capsys):
    """End to end with the seed-0 rod models (trained and cached on first use)."""
    assert main(["reproduce", "rod", "--quick", "--no-progress", "--jobs", "2", "--json", str(tmp_path / "rod.json")]) == 0
    printed = capsys.readouterr().out
    for heading in ("Table 2, bubbles", "Table 6, gelslim", "Prediction errors, gelslim", "What each chart carries, gelslim"):
        assert heading in printed
    numbers = json.loads((tmp_path / "rod.json").read_text())
    assert numbers["seeds"] == [0] and set(numbers["methods"]) == {"bubbles", "gelslim"}
    for sensor in ("bubbles", "gelslim"):
        for kind, method in numbers["methods"][sensor].items():
            run, stats = method["per_seed"]["0"], method["summary"]["pose 20"]
            assert len(run["pose 20"]) == 10 and stats["median"] == stats["mean"] == pytest.approx(np.mean(run["pose 20"]))
            assert stats["low"] <= stats["mean"] <= stats["high"]
            assert all(min(run[f"pose {d}"]) >= 0 for d in (20, 15, 30)) and run["prediction 10"][0] > 0
            assert all(run[f"chart {j}"][0] <= 1 for j in range(3)) and run["B column 1"][0] >= 0


def fake_cartpole_results(seeds=(0, 1, 2)):
    def row(steps):
        ended = np.array(["slip"] + ["cap"] * (len(steps) - 1))
        return {"steps": np.array(steps, float), "angle": 0.05, **{("ended", why): ended == why for why in ENDINGS}}
    runs = [[100.0, 100.0], [150.0, 150.0], [200.0, 100.0]][:len(seeds)]
    methods = {"vad": measured({seed: row(steps) for seed, steps in zip(seeds, runs)}), "none": measured({None: row([5, 5])})}
    return {"methods": {"gelslim": methods}, "seeds": list(seeds), "noise": (2.0, 5.0, 0.1),
            "protocol": {"n_trials": 2, "max_steps": 200, "seed": 0},
            "differences": {"gelslim": contrasts(methods, ("steps",))}}


def test_table3_layout():
    from tvad_mini.protocols.cartpole import table3_tables
    text = table3_tables(fake_cartpole_results())
    assert "## Table 3, gelslim" in text and "at most 200 steps" in text and WEIGHTS_NOTE in text
    # ours over the seeds, the paper's in brackets, the range over the seeds, how the trials ended
    assert "| VAD (ours) | 150.00 · 133.33 [" in text and "(73.06) | 0.00 (23.25) | 0.0500 (0.09267) | 100.00 to 150.00 | 1 / 0 / 1 |" in text
    assert "| no correction | 5.00 | 0.00 | 0.0500 | 5.00 to 5.00 | 1 / 0 / 1 |" in text
    assert "| steps survived | 128.3 [" in text
    single = table3_tables(fake_cartpole_results(seeds=(0,)))
    assert "| VAD (ours) | 100.00 (73.06) | 0.00 (23.25) | 0.0500 (0.09267) | 1 / 0 / 1 |" in single


def test_quick_cartpole_run(tmp_path, capsys):
    """End to end with the seed-0 rod models (cached by the quick rod run above, else trained)."""
    assert main(["reproduce", "cartpole", "--quick", "--no-progress", "--json", str(tmp_path / "t3.json")]) == 0
    printed = capsys.readouterr().out
    assert "Table 3, bubbles" in printed and "Table 3, gelslim" in printed
    numbers = json.loads((tmp_path / "t3.json").read_text())
    assert numbers["seeds"] == [0] and numbers["protocol"]["max_steps"] == 50
    for sensor in ("bubbles", "gelslim"):
        methods = numbers["methods"][sensor]
        assert set(methods) == {"ae", "e2c", "ad", "vad", "oracle", "none", "noisy oracle"}
        assert methods["oracle"]["per_seed"]["None"]["steps"] == [50] * 5
        for method in methods.values():
            (run,) = method["per_seed"].values()
            assert all(0 <= steps <= 50 for steps in run["steps"])
            assert np.sum([run[f"ended {why}"] for why in ENDINGS], axis=0).tolist() == [1] * 5


def fake_aliasing_cost_results():
    bound = {"reached": 0.87, "error": 0.73, "steps": 10.0, "unit": "cells"}

    def rod_row(shift):
        return {"error": np.array([10.0, 50.0]) + shift, "reached": np.array([True, False]), "failed_two_sided": 0.4,
                "two_sided_starts": np.array([True, False]), "both_sides": 0.95, "knows_y": 0.5, "towards": float("nan"), **CHART}
    pole = {"steps": np.array([100.0, 100.0]), "angle": 0.01, ("ended", "slip"): np.zeros(2), ("ended", "drop"): np.zeros(2),
            ("ended", "cap"): np.ones(2), "aliased_seen": 0.02}
    return {"seeds": [0], "tolerance_mm": 5.0, "protocol": {"n_trials": 2, "max_steps": 200},
            "bounds": {"moving block": {"state": {**bound, "reached": 1.0}, "observation, nearest": bound},
                       "cartpole": {"state": {**bound, "reached": 1.0}}},
            "rod": {"bubbles": {"plain": {"vad": measured({0: rod_row(0)})}, "collar": {"vad": measured({0: rod_row(1)})}}},
            "cartpole": {"bubbles": {"vad": measured({0: pole}), "perfect encoder": measured({None: pole})}}}


def test_aliasing_cost_layout():
    from tvad_mini.protocols.aliasing_cost import aliasing_cost_tables
    text = aliasing_cost_tables(fake_aliasing_cost_results())
    assert "| world | oracle | perfect encoder, nearest | error in |" in text
    assert "| moving block | 100% · 0.73 | 87% · 0.73 | cells |" in text and "| cartpole | 100% · 0.73 | - | cells |" in text
    assert "| VAD (ours) | 30.00 [10.00, 50.00] | 50% | 31.00 [11.00, 51.00] | 50% | 40% (of all starts: 50%) |" in text
    assert "| VAD (ours) | 95% | 50% | - |" in text
    assert "What each chart carries on the collar rod, bubbles" in text and f"| VAD (ours) | 0 {CHART_ROW}" in text
    assert "| perfect encoder | 100.0 | 0 / 0 / 2 | 2% |" in text
    results = fake_aliasing_cost_results()
    row = results["rod"]["bubbles"]["collar"]["vad"].by_seed[0]
    results["rod"]["bubbles"]["collar"]["vad"] = measured({0: row, 1: {**row, "reached": np.array([1.0, 1.0])}})
    results["rod"]["bubbles"]["plain"]["vad"] = measured({0: row, 1: row})
    text = aliasing_cost_tables(results)
    assert "| 50% / 50% | " in text and " | 50% / 100% | 40% (of all starts: 50%) |" in text
    results["rod"]["bubbles"]["collar"]["vad"] = measured({0: {**row, "failed_two_sided": float("nan")}})
    assert " | 50% | - (of all starts: 50%) |" in aliasing_cost_tables(results)     # no failed trial on any seed
    assert f"(2 trials of at most 200 steps, {WEIGHTS_NOTE})" in text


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
    pole = numbers["cartpole"]["bubbles"]
    assert set(pole) == {"ae", "e2c", "ad", "vad", "oracle", "perfect encoder", "none"}
    assert pole["perfect encoder"]["summary"]["steps"]["median"] == pole["oracle"]["summary"]["steps"]["median"] == 50
