"""Tests of tvad_mini.analysis: topology scores, noise sensitivity (Table 5), embedding cost (Table 4)."""
import numpy as np
import pytest
import torch

import tvad_mini as tv
from tvad_mini import analysis as an
from tvad_mini import tables


@pytest.fixture(scope="module")
def data(env):
    return tv.collect(env, 30, 8, seed=0)


@pytest.fixture(scope="module")
def models(env, data):
    trained = {}
    for kind in ("ae", "ad", "vad"):
        trained[kind] = tv.make_model(kind, env, hidden=32)
        tv.train(trained[kind], data, steps=30, progress=False)
    return trained


@pytest.fixture(scope="module")
def grid_states(env):
    """Every state three times: (486, 2), with duplicates like a codebook."""
    return np.repeat(env.all_states(), 3, axis=0).astype(float)


def test_perfect_latent_scores_one(grid_states):
    for distinct in (False, True):
        assert an.neighbour_preservation(grid_states, grid_states, k=5, distinct=distinct) == 1.0
        assert an.trustworthiness(grid_states, grid_states, k=5, distinct=distinct) == pytest.approx(1.0)
    assert an.latent_step_jump(grid_states, grid_states, step=0.05)["jump"] == 0.0
    assert an.duplicate_spread(grid_states, grid_states) == 0.0


def test_scores_ignore_a_common_latent_scale(grid_states):
    latents = 7.0 * grid_states + 3.0
    assert an.neighbour_preservation(grid_states, latents, k=5) == 1.0
    assert an.latent_step_jump(grid_states, latents, step=0.05)["jump"] == 0.0


def test_shuffled_latent_scores_low(grid_states):
    shuffled = grid_states[np.random.default_rng(0).permutation(len(grid_states))]
    assert an.neighbour_preservation(grid_states, shuffled, k=5) < 0.2
    assert an.trustworthiness(grid_states, shuffled, k=5) < 0.7
    jump = an.latent_step_jump(grid_states, shuffled, step=0.05)
    assert jump["jump"] > 0.5 * jump["chance"] > 2
    assert an.duplicate_spread(grid_states, shuffled) > 1


def test_scores_are_seeded(grid_states):
    noisy = grid_states + np.random.default_rng(1).normal(0, 0.5, grid_states.shape)
    a = an.neighbour_preservation(grid_states, noisy, n_points=200, seed=3)
    assert a == an.neighbour_preservation(grid_states, noisy, n_points=200, seed=3)
    assert an.latent_step_jump(grid_states, noisy, seed=3) == an.latent_step_jump(grid_states, noisy, seed=3)


def test_distinct_states_merges_duplicates():
    states = np.array([[0, 0], [1, 0], [0, 0]])
    latents = np.array([[1.0, 2.0], [5.0, 5.0], [3.0, 4.0]])
    unique, means = an.distinct_states(states, latents)
    np.testing.assert_array_equal(unique, [[0, 0], [1, 0]])
    np.testing.assert_allclose(means, [[2.0, 3.0], [5.0, 5.0]])


def test_bad_arguments_raise(grid_states):
    with pytest.raises(ValueError, match="same C"):
        an.neighbour_preservation(grid_states, grid_states[:-1])
    with pytest.raises(ValueError, match="k must be"):
        an.neighbour_preservation(grid_states, grid_states, k=len(grid_states))
    with pytest.raises(ValueError, match="finite"):
        an.trustworthiness(grid_states, np.full_like(grid_states, np.nan))
    with pytest.raises(ValueError, match="step"):
        an.latent_step_jump(grid_states, grid_states, step=-1)


def test_training_latents_shapes(models, data):
    c = data.states.shape[0] * data.states.shape[1]
    for model in models.values():
        assert an.training_latents(model, data).shape == (c, model.latent_dim)
    np.testing.assert_array_equal(an.training_latents(models["ad"], data), models["ad"].codebook.mean.detach().numpy())
    assert an.training_states(data).shape == (c, 2)


def test_latent_topology_and_markdown(models, data):
    result = an.latent_topology(models, data, k=5, steps=(0.1,), n_points=100)
    assert set(result) == {"ae", "ad", "vad"}
    for scores in result.values():
        assert 0 <= scores["neighbours"] <= 1 and 0 <= scores["trust_distinct"] <= 1
        assert scores["jump"][0.1]["jump"] >= 0
    table = tables.topology_table(result)
    assert sum(line.startswith("| ") for line in table.splitlines()) == 4 and "| VAD |" in table


def test_noise_sensitivity_at_level_zero_recovers_the_entry(models):
    decoder_only = {k: models[k] for k in ("ad", "vad")}
    result = an.noise_sensitivity(decoder_only, levels=[0.0, 0.1], n_entries=20, seed=0, steps=0)
    for kind in decoder_only:
        assert result[kind]["latent"][0] == 0.0
        assert result[kind]["latent"][1] == pytest.approx(0.01 * 2, rel=1.0)   # about level^2 n_z
        assert result[kind]["state"][0] == pytest.approx(result[kind]["state_at_gth"])
        assert result[kind]["exact"][0] == result[kind]["exact_at_gth"]
    searched = an.noise_sensitivity(decoder_only, levels=[0.0], n_entries=20, seed=0, steps=5, lr=1e-4)
    assert searched["ad"]["latent"][0] < 1e-3
    again = an.noise_sensitivity(decoder_only, levels=[0.0], n_entries=20, seed=0, steps=5, lr=1e-4)
    for kind in decoder_only:                                   # deterministic
        assert {k: v for k, v in searched[kind].items() if not k.startswith("_")} == \
            {k: v for k, v in again[kind].items() if not k.startswith("_")}
        np.testing.assert_array_equal(searched[kind]["_inferred"][0], again[kind]["_inferred"][0])


def test_noise_sensitivity_errors(models):
    with pytest.raises(ValueError, match="decoder-only"):
        an.noise_sensitivity({"ae": models["ae"]}, levels=[0.1], n_entries=5)
    with pytest.raises(ValueError, match="levels"):
        an.noise_sensitivity({"ad": models["ad"]}, levels=[-0.1], n_entries=5)
    with pytest.raises(ValueError, match="n_entries"):
        an.noise_sensitivity({"ad": models["ad"]}, levels=[0.1], n_entries=0)


def test_table5_markdown_layout(models):
    result = an.noise_sensitivity({k: models[k] for k in ("ad", "vad")}, levels=[0.001, 0.5], n_entries=5, steps=2)
    lines = tables.table5(result).splitlines()
    assert lines[0] == ("| Noise Level | Latent Similarity AD | Latent Similarity VAD | "
                        "State Similarity AD | State Similarity VAD |")
    assert len(lines) == 4 and lines[2].startswith("| 0.001 |") and lines[3].startswith("| 0.5 |")
    with pytest.raises(ValueError):
        tables.table5(result, kinds=("e2c",))


def test_embedding_cost_and_table4(models, data):
    obs = data.obs.reshape(-1, 8, 12)
    result = an.embedding_cost(models, obs, batch_sizes=(1, 5), candidates={1: 4, 5: 2}, repeats={1: 1, 5: 1})
    assert result["batch_sizes"] == [1, 5] and result["candidates"] == [4, 2]
    for kind in models:
        assert len(result[kind]["seconds"]) == 2 and all(0 <= a <= 1 for a in result[kind]["accuracy"])
    table = tables.table4(result)
    assert "| Encoder-decoder (AE) time [s] |" in table and "| AD / AE time |" in table
    assert "| VAD candidates | 4 | 2 |" in table
    with pytest.raises(ValueError, match="candidate count"):
        an.embedding_cost(models, obs, batch_sizes=(3,))
    with pytest.raises(ValueError, match="batch_sizes"):
        an.embedding_cost(models, obs, batch_sizes=(0,))


def chart_of(latents, n_u):
    """A stand-in for a decoder-only model whose codebook holds `latents` (C, n_z)."""
    from types import SimpleNamespace
    return SimpleNamespace(decoder_only=True, codebook=SimpleNamespace(mean=torch.as_tensor(latents, dtype=torch.float32)),
                           B=torch.ones(latents.shape[1], n_u))


def test_affine_r2():
    from tvad_mini.analysis import affine_r2
    rng = np.random.default_rng(0)
    z = rng.normal(size=(200, 3))
    assert affine_r2(z, 2 * z[:, 0] - z[:, 2] + 5) == pytest.approx(1.0)
    assert affine_r2(z, rng.normal(size=200)) < 0.05
    assert np.isnan(affine_r2(z, np.ones(200))) and np.isnan(affine_r2(z[:4], z[:4, 0]))


def test_the_chart_measure_finds_a_chart_that_drops_the_rods_axis():
    """A chart that is the pose carries every coordinate; one that holds x and theta but not y
    (what the learned rod charts do) fails on y, also where the imprint shows y."""
    from tvad_mini.analysis import chart_measure, shown
    env = tv.make_env("rod", sensor="bubbles")
    data = tv.collect(env, 60, 5, seed=3)
    states = data.states.reshape(-1, 3)
    seen = shown(env, states)
    true = chart_measure(chart_of(states, 3), data, seen)
    assert all(true[j][part] == pytest.approx(1.0) for j in range(3) for part in ("all", "shown", "trajectories"))
    assert true[0]["entries_shown"] == true[2]["entries_shown"] == 1.0 and 0 < true[1]["entries_shown"] < 1
    assert np.isnan(true[0]["change"]) and true[1]["change"] == pytest.approx(1.0)     # x is never hidden
    rng = np.random.default_rng(0)
    no_y = np.column_stack([states[:, 0], states[:, 2], rng.normal(size=len(states))])
    dropped = chart_measure(chart_of(no_y, 3), data, seen)
    assert dropped[0]["all"] == pytest.approx(1.0) and dropped[1]["trajectories"] < 0.2 and dropped[1]["change"] < 0.2
    assert dropped["B_columns"] == pytest.approx([np.sqrt(3)] * 3)
    with pytest.raises(ValueError, match="seen must have the states' shape"):
        chart_measure(chart_of(states, 3), data, seen[:, :2])


def test_chart_metrics_name_each_part():
    from tvad_mini.analysis import chart_metrics
    measure = {0: {"trajectories": 0.9, "change": float("nan")}, 1: {"trajectories": 0.1, "change": 0.5},
               "B_columns": [1.0, 0.01]}
    assert chart_metrics(measure) == pytest.approx({("chart", 0): 0.9, ("chart", 1): 0.1, ("chart change", 0): float("nan"),
                                                    ("chart change", 1): 0.5, ("B column", 0): 1.0, ("B column", 1): 0.01},
                                                   nan_ok=True)


def test_training_shown_is_computed_once_and_kept_in_the_cache(tmp_path, monkeypatch):
    """Without a shipped file, the recipe's shown() goes to the model cache; a damaged file is
    computed again, with a warning."""
    from tvad_mini import recipes, shipped
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    monkeypatch.setattr(shipped, "FOLDER", tmp_path / "no shipped files")
    calls = []

    def fake_shown(env, states):
        calls.append(len(states))
        return states[:, :env.state_dim] > 0
    monkeypatch.setattr(recipes, "shown", fake_shown)
    first = recipes.training_shown("moving_block")
    assert first.dtype == bool and first.shape == (calls[0], 2)
    assert np.array_equal(recipes.training_shown("moving_block"), first) and len(calls) == 1
    (path,) = tmp_path.glob("moving_block-shown-*.npy")
    path.write_bytes(b"not a numpy file")
    with pytest.warns(UserWarning, match="is damaged"):
        assert np.array_equal(recipes.training_shown("moving_block"), first)
    np.save(path, first[:5])
    with pytest.warns(UserWarning, match="not bool"):
        assert np.array_equal(recipes.training_shown("moving_block"), first)
    assert len(calls) == 3
    with pytest.raises(ValueError, match="part must be 'train' or 'test'"):
        recipes.recipe_part("moving_block", "validation")
