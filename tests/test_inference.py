"""Inference search, the latent tracker, and the evaluation helpers."""
import numpy as np
import pytest
import torch

import tvad_mini as tv
from tvad_mini.evaluate import prediction_errors
from tvad_mini.models import make_model
from tvad_mini.models.search import EMBED_SEARCH, SearchConfig
from tvad_mini.tables import error_table
from tvad_mini.tracking import LatentTracker, TrackerConfig
from tvad_mini.training import train


@pytest.fixture(scope="module")
def data(env):
    return tv.collect(env, 40, 10, seed=3)


@pytest.fixture(scope="module")
def ad(env, data):
    model = make_model("ad", env, hidden=64)
    train(model, data, progress=False, steps=600, lr=1e-2, codebook_lr=0.1, w_cons=10.0, batch_size=None)
    return model


def test_search_recovers_codebook_latent(ad):
    obs, codebook = ad.train_obs, ad.codebook.mean.detach()
    ids = tv.aliasing.group_ids(obs.numpy())
    with torch.no_grad():
        fitted = ((ad.decode(codebook) > 0.5) == (obs > 0.5)).flatten(1).all(1).numpy()
    # entries whose observation no other entry shares, shows the block, and is fitted
    usable = np.flatnonzero((np.bincount(ids)[ids] == 1) & (obs.sum(dim=(1, 2)).numpy() > 0) & fitted)
    assert len(usable) > 0, "training fitted no unaliased entry"
    i = usable[0]
    z_true = codebook[i]
    z = ad.embed(obs[i:i + 1], EMBED_SEARCH.replace(seed=1))[0]
    spread = ad.codebook.mean.detach().std(0).norm()
    assert torch.norm(z - z_true) < 0.1 * spread
    assert torch.equal(ad.decode(z[None])[0] > 0.5, obs[i] > 0.5)


def test_search_shapes_and_determinism(ad, env):
    obs = env.observe(env.all_states()[:5])
    config = SearchConfig(n_candidates=12, n_top=4, steps=5, seed=7)
    best, candidates, losses = ad.search(obs, config)
    assert best.shape == (5, 2) and candidates.shape == (5, 12, 2) and losses.shape == (5, 12)
    again = ad.search(obs, config)
    assert torch.equal(candidates, again[1])
    assert torch.equal(best, candidates[torch.arange(5), losses.argmin(1)])
    with pytest.raises(ValueError, match="n_candidate"):
        SearchConfig.make(n_candidate=3)


def test_tracker_shapes_batching_and_seed(ad, data):
    obs, actions = data.obs[:3], data.actions[:3]
    runs = []
    for _ in range(2):
        tracker = LatentTracker(ad, n_candidates=16, seed=4, start_steps=5)
        zs = [tracker.reset(obs[:, 0])]
        assert tracker.candidates.shape == (3, 16, 2)
        for t in range(3):
            zs.append(tracker.update(actions[:, t], obs[:, t + 1]))
        assert zs[-1].shape == (3, 2) and tracker.losses.shape == (3, 16)
        runs.append(torch.stack(zs))
    assert torch.equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="action must have shape"):
        tracker.update(np.zeros((3, 3)), obs[:, 1])
    with pytest.raises(ValueError, match="B = 3"):
        tracker.update(np.zeros((2, 2)), obs[:2, 1])


def test_tracker_window_scores_the_latest_observations_only(ad, data):
    obs, actions = data.obs[:2], data.actions[:2]
    tracker = LatentTracker(ad, n_candidates=8, seed=1, window=2)
    tracker.reset(obs[:, 0])
    for t in range(3):
        tracker.update(actions[:, t], obs[:, t + 1])
        assert len(tracker.observations) == min(t + 2, 2) and len(tracker.actions) == len(tracker.observations) - 1
    assert torch.equal(tracker.observations[-1], torch.as_tensor(obs[:, 3]))
    latest = tracker.window_losses(tracker.candidates)          # the window's two observations
    whole = LatentTracker(ad, n_candidates=8, seed=1)
    whole.reset(obs[:, 2])
    whole.update(actions[:, 2], obs[:, 3])
    assert torch.allclose(latest, whole.window_losses(tracker.candidates))


def test_tracker_for_encoder_models_encodes(env, data):
    model = make_model("e2c", env, hidden=16)
    train(model, data, progress=False, steps=2)
    tracker = LatentTracker(model, seed=0)
    z = tracker.reset(data.obs[:4, 0])
    assert torch.equal(z, model.embed(data.obs[:4, 0])) and tracker.candidates.shape == (4, 1, 2)
    z = tracker.update(data.actions[:4, 0], data.obs[:4, 1])
    assert torch.equal(z, model.embed(data.obs[:4, 1]))


def test_prediction_errors_and_table(ad, env, data):
    ae = make_model("ae", env, hidden=16)
    train(ae, data, progress=False, steps=2)
    results = {"ae": prediction_errors(ae, data[:5], horizons=(1, 5)),
               "ad": prediction_errors(ad, data[:5], horizons=(1, 5))}
    assert set(results["ad"]) == {"reconstruction", 1, 5}
    assert all(0 <= v <= 1 for r in results.values() for v in r.values())
    assert results["ad"]["reconstruction"] < results["ae"]["reconstruction"]
    table = error_table(results).splitlines()
    assert table[0].startswith("| Method | Reconstruction Error | Prediction Error 1 step")
    assert table[2].startswith("| AE |") and table[3].startswith("| AD |") and len(table) == 4


def test_initial_candidates_spread_over_matching_entries(ad):
    from tvad_mini.models.search import matching_entries, spread_entries
    obs = ad.train_obs[:3]
    match = matching_entries(ad.codebook, obs)
    assert match[torch.arange(3), torch.arange(3)].all()            # each entry matches its own obs
    assert torch.equal(match, (ad.train_obs.flatten(1)[None] == obs.flatten(1)[:, None]).all(-1))
    gen = torch.Generator().manual_seed(0)
    picks = spread_entries(ad.codebook.mean.detach(), match, 4, gen)
    assert picks.shape == (3, 4) and match.gather(1, picks).all()   # only matching entries are picked
    n_match = int(match[0].sum())
    if n_match >= 2:
        assert len(set(picks[0, :min(4, n_match)].tolist())) == min(4, n_match)   # distinct while possible


@pytest.mark.parametrize("arguments, name", [
    ({"n_candidates": 0}, "n_candidates"), ({"n_candidates": -4}, "n_candidates"), ({"n_candidates": 2.5}, "n_candidates"),
    ({"update_steps": -1}, "update_steps"), ({"process_noise": float("nan")}, "process_noise"),
    ({"update_lr": 0.0}, "update_lr"), ({"seed": -1}, "seed"), ({"window": 0}, "window"), ({"window": 1.5}, "window"),
])
def test_tracker_refuses_bad_arguments(ad, arguments, name):
    with pytest.raises(ValueError, match=name):
        LatentTracker(ad, **arguments)


@pytest.mark.parametrize("options, name", [({"steps": -1}, "steps"), ({"lr": -0.1}, "lr"), ({"n_top": -1}, "n_top"),
                                           ({"noise": float("nan")}, "noise"), ({"tol": -1.0}, "tol")])
def test_search_config_refuses_bad_values(options, name):
    with pytest.raises(ValueError, match=name):
        SearchConfig(**options)


def test_tracking_hits_on_aliased_starts(ad, env, data):
    from tvad_mini.aliasing import aliased_in_world
    from tvad_mini.evaluate import tracking_hits
    start = aliased_in_world(env, data.obs[:, 0])
    world = env.observe(env.all_states())
    expected = tv.aliasing.aliased_mask(world)[data.states[:, 0, 0] * 9 + data.states[:, 0, 1]]
    assert np.array_equal(start, expected)
    hit, index = tracking_hits(env, ad, data, n_actions=2, tracker=TrackerConfig(n_candidates=8, start_steps=3))
    assert np.array_equal(index, np.flatnonzero(start)) and hit.dtype == bool and hit.shape == index.shape
    with pytest.raises(ValueError, match="n_actions"):
        tracking_hits(env, ad, data, n_actions=data.horizon)


def test_true_state_hits_counts_the_entries_of_the_true_state(ad, env, data):
    from tvad_mini.evaluate import true_state_hits
    test = tv.collect(env, 30, 10, seed=9)
    index = np.arange(30)
    got = true_state_hits(ad, data, test, index, n_actions=2)
    states = data.states.reshape(-1, 2)
    for n in index:                                  # the same count, one trajectory at a time
        entries = np.flatnonzero((states == test.states[n, 2]).all(1))
        if len(entries) == 0:
            assert np.isnan(got[n])
            continue
        u = torch.as_tensor(test.actions[n, 2], dtype=torch.float32).expand(len(entries), 2)
        with torch.no_grad():
            pred = ad.decode(ad.dynamics(ad.codebook.mean[torch.as_tensor(entries)], u)) > 0.5
        assert got[n] == pytest.approx(float((pred == torch.as_tensor(test.obs[n, 3] > 0.5)).flatten(1).all(1).float().mean()))
    assert np.isnan(got).any() and not np.isnan(got).all()   # 30 x 11 visits miss some of the 162 states
    with pytest.raises(ValueError, match="trained on"):
        true_state_hits(ad, test, test, index)
    with pytest.raises(ValueError, match="decoder-only"):
        true_state_hits(make_model("ae", env), data, test, index)


def test_refine_stops_when_converged(ad):
    from tvad_mini.models.search import refine
    obs, decoder = torch.as_tensor(ad.train_obs[:3]), ad.decoder
    z0 = torch.randn(3, 5, 2, generator=torch.Generator().manual_seed(0))
    full = refine(decoder, z0, obs, 20, 0.1)
    assert torch.equal(refine(decoder, z0, obs, 20, 0.1, tol=0.0), full)             # tol 0: every step
    # an enormous tolerance counts every step as converged: it stops after `patience` steps
    assert torch.equal(refine(decoder, z0, obs, 20, 0.1, tol=1e9, patience=2), refine(decoder, z0, obs, 2, 0.1))
    assert not torch.equal(refine(decoder, z0, obs, 2, 0.1), full)


def test_history_errors(ad, env, data):
    from tvad_mini.evaluate import history_errors
    ae = make_model("ae", env, hidden=16)
    train(ae, data, progress=False, steps=2)
    plain = prediction_errors(ae, data[:6], horizons=(1, 3))
    with_history = history_errors(ae, data[:6], horizons=(1, 3))
    assert with_history == {h: plain[h] for h in (1, 3)}             # an encoder's tracker just encodes
    small = TrackerConfig(n_candidates=8, start_steps=3)
    again = history_errors(ad, data[:6], horizons=(1, 3), tracker=small)
    assert again == history_errors(ad, data[:6], horizons=(1, 3), tracker=small)
    assert set(again) == {1, 3} and all(0 <= v <= 1 for v in again.values())
    with pytest.raises(ValueError, match="horizons"):
        history_errors(ad, data[:6], horizons=(0,))


def test_unaliased_exactness_counts_one_step_predictions(ad, env, data):
    from tvad_mini.aliasing import aliased_in_world
    from tvad_mini.evaluate import unaliased_exactness
    subset = data[:5]
    got = unaliased_exactness(env, ad, subset)
    starts = subset.obs[:, :-1].reshape(-1, 8, 12)
    unaliased = ~aliased_in_world(env, starts)
    latents = dict(zip(np.flatnonzero(unaliased), ad.embed(starts[unaliased])))   # embedded in one batch, as there
    hits = []
    for n in range(subset.n_traj):                    # the same count, one transition at a time
        for t in range(subset.horizon):
            if not unaliased[n * subset.horizon + t]:
                continue
            z = ad.dynamics(latents[n * subset.horizon + t][None],
                            torch.as_tensor(subset.actions[n, t][None], dtype=torch.float32))
            with torch.no_grad():
                hits.append(bool(((ad.decode(z)[0] > 0.5) == (torch.as_tensor(subset.obs[n, t + 1]) > 0.5)).all()))
    assert got == pytest.approx(np.mean(hits))


@pytest.mark.parametrize("kind", ["ad", "vad"])
def test_embed_of_a_row_does_not_depend_on_its_batch_mates(kind):
    env = tv.make_env("moving_block")
    model = tv.make_model(kind, env, hidden=16)
    tv.train(model, tv.collect(env, 30, 5, seed=0), seed=0, progress=False, steps=30)
    obs = torch.as_tensor(env.observe(env.all_states()))
    together = model.embed(obs)
    alone = torch.cat([model.embed(obs[i:i + 1]) for i in range(0, len(obs), 7)])
    pairs = torch.cat([model.embed(obs[[i, (i + 50) % len(obs)]])[:1] for i in range(0, len(obs), 7)])
    torch.testing.assert_close(alone, together[::7], atol=1e-5, rtol=0)
    torch.testing.assert_close(pairs, together[::7], atol=1e-5, rtol=0)


@pytest.mark.parametrize("kind", ["ad", "vad"])
def test_track_of_a_row_does_not_depend_on_its_batch_mates(kind):
    env = tv.make_env("moving_block")
    model = tv.make_model(kind, env, hidden=16)
    data = tv.collect(env, 6, 4, seed=0)
    tv.train(model, data, seed=0, progress=False, steps=30)

    def track(rows):
        tracker = LatentTracker(model, n_candidates=8, seed=3, start_steps=5, update_steps=3)
        zs = [tracker.reset(data.obs[rows, 0])]
        zs += [tracker.update(data.actions[rows, t], data.obs[rows, t + 1]) for t in range(3)]
        return torch.stack(zs, 1)                                                   # (B, T + 1, n_z)

    together = track([0, 1, 2, 3, 4, 5])
    for rows in ([2], [2, 5], [5, 0, 2]):
        torch.testing.assert_close(track(rows)[rows.index(2)], together[2], atol=1e-5, rtol=0)


def test_tracker_walls_put_candidates_at_the_range_end(ad, data):
    """Where the world carried out less of a move than was applied (the state box stopped it),
    a tracker with `walls` puts every candidate at the codebook's range end in that direction,
    in action units (w = B^+ z); elsewhere it moves them as a tracker told the move itself."""
    obs = data.obs[:2]
    applied = torch.tensor([[3.0, 1.0], [-2.0, 0.0]])
    executed = torch.tensor([[1.0, 1.0], [-2.0, 0.0]])          # row 0's first move fell short
    options = {"n_candidates": 8, "seed": 2, "start_steps": 3, "update_steps": 0}
    walls, plain = LatentTracker(ad, walls=True, **options), LatentTracker(ad, **options)
    for tracker in (walls, plain):
        tracker.reset(obs[:, 0])
    walls.update(applied, obs[:, 1], executed)
    plain.update(executed, obs[:, 1])
    to_units = torch.linalg.pinv(ad.B.detach())
    units, w, w_plain = (z @ to_units.T for z in (ad.codebook.mean.detach(), walls.candidates, plain.candidates))
    assert torch.allclose(w[0, :, 0], units[:, 0].max().expand(8), atol=1e-4)
    assert torch.allclose(w[0, :, 1], w_plain[0, :, 1], atol=1e-4)
    assert torch.allclose(walls.candidates[1], plain.candidates[1])
    assert torch.equal(walls.actions[-1], executed)               # the rolled-back scores use the move carried out
    with pytest.raises(ValueError, match="executed must have shape"):
        walls.update(applied, obs[:, 2], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="walls"):
        TrackerConfig(walls="yes")


def test_tracker_without_walls_ignores_the_executed_moves(ad, data):
    obs, actions = data.obs[:2], data.actions[:2]
    runs = []
    for executed in (None, np.zeros((2, 2))):
        tracker = LatentTracker(ad, n_candidates=8, seed=5, start_steps=3, update_steps=2)
        tracker.reset(obs[:, 0])
        runs.append(tracker.update(actions[:, 0], obs[:, 1], executed))
    assert torch.equal(runs[0], runs[1])
