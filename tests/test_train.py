"""Training: history, determinism, option errors, NaN detection, rollouts, recipes."""
from types import SimpleNamespace

import numpy as np
import pytest
import torch

import tvad_mini as tv
from tvad_mini.models import make_model
from tvad_mini.models.codebook import RolloutCodebook
from tvad_mini.models.start_search import align_starts, place_starts, search_starts, tangent_agreement
from tvad_mini.recipes import cache_path, recipe, recipe_data
from tvad_mini.training import train


@pytest.fixture(scope="module")
def data(env):
    return tv.collect(env, 8, 6, seed=2)


@pytest.mark.parametrize("kind", ["ae", "e2c", "ad", "vad"])
def test_same_seed_same_weights(kind, env, data):
    weights = []
    for _ in range(2):
        model = make_model(kind, env, hidden=16)
        history = train(model, data, seed=5, progress=False, steps=4, batch_size=16, rollout_steps=2)
        weights.append(model.state_dict())
    assert set(history) == {"loss", "rec", "pred", "cons", "reg"} and all(len(v) == 4 for v in history.values())
    assert model.history == history and all(isinstance(v, float) for v in history["loss"])
    for name in weights[0]:
        assert torch.equal(weights[0][name], weights[1][name]), name
    # the inverse-dynamics term is computed, weighed and recorded only where it has a weight
    inverse = train(make_model(kind, env, hidden=16), data, seed=5, progress=False, steps=4, batch_size=16, w_inv=2.0)
    assert set(inverse) == {"loss", "rec", "pred", "cons", "reg", "inv"} and inverse["inv"][0] > 0
    assert inverse["loss"][0] == pytest.approx(sum(w * inverse[name][0] for name, w in
                                                   (("rec", 1), ("pred", 1), ("cons", 1), ("reg", 1e-3), ("inv", 2))))


def test_different_seed_different_codebook(env, data):
    a, b = make_model("ad", env, hidden=16), make_model("ad", env, hidden=16)
    train(a, data, seed=0, progress=False, steps=2)
    train(b, data, seed=1, progress=False, steps=2)
    assert not torch.equal(a.codebook.mean, b.codebook.mean)


def test_codebook_indexes_every_training_state(env, data):
    model = make_model("vad", env, hidden=16)
    train(model, data, progress=False, steps=1)
    assert len(model.codebook) == data.n_traj * (data.horizon + 1)
    assert np.array_equal(model.train_obs.numpy(), data.obs.reshape(-1, 8, 12))
    assert model.codebook.log_var.shape == (len(model.codebook), 2)


@pytest.mark.parametrize("kind", ["ad", "vad"])
def test_rollout_codebook_moves_every_trajectory_as_its_actions_say(kind, env, data):
    model = make_model(kind, env, hidden=16)
    history = train(model, data, seed=3, progress=False, steps=20, batch_size=16, rollout_steps=2, rollout_codebook=True)
    assert type(model.codebook) is tv.models.codebook.Codebook          # stored and searched as a plain codebook
    z = model.codebook.mean.reshape(data.n_traj, data.horizon + 1, -1)
    with torch.no_grad():
        stepped = model.dynamics(z[:, :-1], torch.as_tensor(data.actions, dtype=torch.float32))
    assert torch.allclose(z[:, 1:], stepped, atol=1e-5)                 # the final (A, B), not the starting ones
    assert not torch.allclose(model.A, torch.eye(len(model.A)))
    if kind == "ad":
        assert max(history["cons"]) < 1e-9
    # the same seed gives the same weights
    again = make_model(kind, env, hidden=16)
    train(again, data, seed=3, progress=False, steps=20, batch_size=16, rollout_steps=2, rollout_codebook=True)
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), again.state_dict().values()))


def test_rollout_codebook_is_refused_for_an_encoder(env, data):
    with pytest.raises(ValueError, match="rollout_codebook is for the decoder-only models.*not ae"):
        train(make_model("ae", env, hidden=16), data, progress=False, steps=1, rollout_codebook=True)


def test_start_search_brings_a_shifted_trajectory_back_to_the_others(env, data):
    model = make_model("ad", env, hidden=16)
    train(model, data, seed=3, progress=False, steps=30, batch_size=16, rollout_codebook=True)
    codebook = RolloutCodebook(model.codebook, torch.as_tensor(data.actions, dtype=torch.float32), model.dynamics)
    n_entries = data.horizon + 1

    def gap_to_others() -> float:          # trajectory 0's mean distance to the nearest latent of another
        z = codebook.mean.detach()
        return float(torch.cdist(z[:n_entries], z[n_entries:]).min(1).values.mean())

    with torch.no_grad():
        codebook.start[0] += 100.0
    shifted = gap_to_others()
    assert search_starts(model, codebook) >= 1
    assert gap_to_others() < 0.05 * shifted                              # one of its entries sits on another's again
    again = RolloutCodebook(model.codebook, torch.as_tensor(data.actions, dtype=torch.float32), model.dynamics)
    with torch.no_grad():
        again.start[0] += 100.0
    search_starts(model, again)
    assert torch.equal(again.start, codebook.start)                      # deterministic


def test_alignment_brings_twin_trajectories_together(env, data):
    twice = tv.data.Trajectories(*(np.concatenate([a, a]) for a in (data.states, data.obs, data.actions)))
    model = make_model("ad", env, hidden=16)
    train(model, twice, seed=3, progress=False, steps=30, batch_size=16, rollout_codebook=True)
    actions, n = torch.as_tensor(twice.actions, dtype=torch.float32), data.n_traj
    codebook = RolloutCodebook(model.codebook, actions, model.dynamics)
    with torch.no_grad():                  # the twins' starts 3 latent units apart at random
        codebook.start[n:] = codebook.start[:n] + 3 * torch.randn(n, codebook.start.shape[1],
                                                                   generator=torch.Generator().manual_seed(0))
    before = codebook.start.detach().clone()
    moved = align_starts(model, codebook)
    after = codebook.start.detach()
    gap = float((after[:n] - after[n:]).norm(dim=1).mean())
    assert moved > 0.5 and gap < 0.05 * float((before[:n] - before[n:]).norm(dim=1).mean())
    again = RolloutCodebook(model.codebook, actions, model.dynamics)
    with torch.no_grad():
        again.start.copy_(before)
    align_starts(model, again)
    assert torch.equal(again.start, codebook.start)                      # deterministic
    matched = RolloutCodebook(model.codebook, actions, model.dynamics)  # every entry matched to its twin's
    with torch.no_grad():
        matched.start.copy_(before)
    entries = torch.arange(n * (data.horizon + 1))
    place_starts(model, matched, entries, entries + len(entries))
    placed = matched.start.detach()
    assert float((placed[:n] - placed[n:]).norm(dim=1).mean()) < 0.01 * float((before[:n] - before[n:]).norm(dim=1).mean())
    with pytest.raises(ValueError, match="align_starts needs start_search_rounds >= 1"):
        train(make_model("ad", env, hidden=16), data, progress=False, steps=1, rollout_codebook=True, align_starts=True)


def twins_apart(env, data, noise: float = 0.0):
    """An AD model trained on every trajectory of `data` twice, and a rollout codebook of it whose
    twins' starts lie 3 latent units apart at random (and their actions `noise` apart, in action
    units): (model, codebook, n, starts before)."""
    twice = tv.data.Trajectories(*(np.concatenate([a, a]) for a in (data.states, data.obs, data.actions)))
    model = make_model("ad", env, hidden=16)
    train(model, twice, seed=3, progress=False, steps=30, batch_size=16, rollout_codebook=True)
    actions, n = torch.as_tensor(twice.actions, dtype=torch.float32), data.n_traj
    if noise:                  # the twins' actions a little off, as no two real trajectories match exactly
        actions[n:] += noise * torch.randn(actions[n:].shape, generator=torch.Generator().manual_seed(1))
    codebook = RolloutCodebook(model.codebook, actions, model.dynamics)
    with torch.no_grad():
        codebook.start[n:] = codebook.start[:n] + 3 * torch.randn(n, codebook.start.shape[1],
                                                                   generator=torch.Generator().manual_seed(0))
    return model, codebook, n, codebook.start.detach().clone()


def test_robust_placement_outvotes_contradicted_matches_and_each_match_counts_where_it_is_used(env, data):
    model, codebook, n, before = twins_apart(env, data, noise=0.05)
    entries = torch.arange(n * (data.horizon + 1))
    wrong = torch.arange(4)                       # trajectory 0 at t = 0-3 with its twin at t + 3, where it is elsewhere
    i, j = torch.cat([entries, wrong]), torch.cat([entries + len(entries), wrong + len(entries) + 3])

    def gap_after(**options):
        placed = RolloutCodebook(model.codebook, codebook.actions, model.dynamics)
        with torch.no_grad():
            placed.start.copy_(before)
        place_starts(model, placed, i, j, **options)
        start = placed.start.detach()
        return float((start[0] - start[n]).norm()), start

    least_squares, _ = gap_after()
    robust, _ = gap_after(robust_rounds=5)
    assert robust < 0.5 * least_squares                                   # the wrong matches lose most of their pull
    firsts = torch.arange(n) * (data.horizon + 1)                          # the starts themselves: A^0 = I
    i, j = firsts, firsts + len(entries)
    use = torch.zeros(n, 2, dtype=torch.bool)
    use[:, 0] = True                                                      # every match counts along u_0 only
    _, start = gap_after(use=use)
    moved = (start - before) @ torch.linalg.pinv(model.B.detach()).T     # in action coordinates (B^+ z)
    assert moved[:, 0].abs().max() > 0.5 and moved[:, 1].abs().max() < 1e-3 * moved[:, 0].abs().max()


def test_tangent_agreement_keeps_matches_whose_imprints_see_and_answer_a_move_alike():
    # imprint (z_1 * side(z_0), z_0): u_1 moves it one way where z_0 > 1, the other where z_0 < -1, not at all between
    side = lambda z0: (z0 > 1).float() - (z0 < -1).float()
    model = SimpleNamespace(B=torch.eye(2), decode=lambda z: torch.stack([z[:, 1] * side(z[:, 0]), z[:, 0]], 1))
    latents = torch.tensor([[3.0, 0.0], [3.0, 1.0], [-3.0, 0.0], [0.0, 0.0]])
    codebook = SimpleNamespace(mean=latents, actions=0.2 * torch.randn(4, 5, 2, generator=torch.Generator().manual_seed(0)))
    i, j = torch.tensor([0, 0, 0]), torch.tensor([1, 2, 3])               # same side, other side, blind
    agree = tangent_agreement(model, codebook, i, j)
    assert agree[:, 1].tolist() == [True, False, False] and agree[:, 0].all()


def test_each_tangent_round_aligns_and_runs_the_steps_again_and_needs_the_rollout_codebook(env, data, monkeypatch):
    aligned = []                                                          # the codebook each alignment was given
    monkeypatch.setattr(tv.training, "tangent_align", lambda model, codebook: aligned.append(type(codebook)))
    model = make_model("ad", env, hidden=16)
    history = train(model, data, seed=1, progress=False, steps=4, batch_size=16, rollout_codebook=True,
                    start_search_rounds=1, start_search_steps=3, tangent_rounds=2)
    assert aligned == [RolloutCodebook] * 2 and len(history["loss"]) == 3 + 3 * 4
    assert type(model.codebook) is tv.models.codebook.Codebook
    train(make_model("ad", env, hidden=16), data, progress=False, steps=2, rollout_codebook=True)
    assert aligned == [RolloutCodebook] * 2                               # not without the option
    with pytest.raises(ValueError, match="tangent_rounds needs rollout_codebook=True"):
        train(make_model("ad", env, hidden=16), data, progress=False, steps=1, tangent_rounds=1)


def test_start_search_rounds_come_before_the_steps_and_need_the_rollout_codebook(env, data):
    model = make_model("vad", env, hidden=16)
    history = train(model, data, seed=1, progress=False, steps=10, batch_size=16, rollout_codebook=True,
                    start_search_rounds=2, start_search_steps=5)
    assert len(history["loss"]) == 2 * 5 + 10
    assert type(model.codebook) is tv.models.codebook.Codebook
    with pytest.raises(ValueError, match="start_search_rounds needs rollout_codebook=True"):
        train(make_model("ad", env, hidden=16), data, progress=False, steps=1, start_search_rounds=1)


def test_loss_decreases(env, data):
    model = make_model("ae", env, hidden=32)
    history = train(model, data, progress=False, steps=120, lr=3e-3, batch_size=None)
    assert np.mean(history["loss"][-5:]) < 0.5 * np.mean(history["loss"][:5])


def test_bad_options(env, data):
    model = make_model("ae", env, hidden=16)
    with pytest.raises(ValueError, match="learning_rate"):
        train(model, data, progress=False, learning_rate=1.0)
    with pytest.raises(ValueError, match="rollout_steps"):
        train(model, data, progress=False, rollout_steps=7)


def test_nan_loss_names_term_and_step(env, data):
    model = make_model("ae", env, hidden=16)
    with torch.no_grad():
        model.dynamics.A.fill_(float("nan"))
    with pytest.raises(FloatingPointError, match="'pred'.*step 0"):
        train(model, data, progress=False, steps=3)


def test_recipe_data_and_cache_key(monkeypatch, tmp_path):
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    train_data, test_data = recipe_data("moving_block")
    assert (train_data.n_traj, test_data.n_traj, train_data.horizon) == (500, 500, 20)
    assert not np.array_equal(train_data.states, test_data.states)
    path = cache_path("moving_block", "vad")
    assert path.parent == tmp_path and path != cache_path("moving_block", "ad")
    assert recipe("moving_block", "vad")["data"]["train"]["n_traj"] == 500
    with pytest.raises(ValueError, match="kind"):
        recipe("moving_block", "gan")


def test_rod_recipes_and_training_seeds(monkeypatch, tmp_path):
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    train_data, test_data = recipe_data("rod_gelslim")
    assert (train_data.n_traj, train_data.horizon, test_data.n_traj) == (500, 10, 500)
    assert train_data.obs.shape[2:] == (2, 20, 20) and recipe_data("rod_bubbles")[0].obs.shape[2:] == (2, 25, 20)
    # 500 trajectories of 10 regrasps on the 20 mm rod that never hit the box
    np.testing.assert_allclose(train_data.states[:, 1:], train_data.states[:, :-1] + train_data.actions, atol=1e-12)
    assert recipe("rod_bubbles", "vad")["world"]["settings"] == {"sensor": "bubbles", "rod_diameter_mm": 20.0, "handle": "plain"}
    # each training seed has its own cached file; the moving block's seed-0 key is unchanged by the argument
    paths = {cache_path("rod_bubbles", "vad", seed) for seed in (0, 1, 2)}
    assert len(paths) == 3 and cache_path("moving_block", "vad") == cache_path("moving_block", "vad", 0)
    assert recipe("rod_bubbles", "ad", 2)["seed"] == 2
    for bad in (-1, 1.5, "0", 2 ** 64):
        with pytest.raises(ValueError, match="seed"):
            recipe("rod_bubbles", "ad", bad)


def test_tvad_seed_sets_the_default_training_seed(monkeypatch, tmp_path):
    from tvad_mini.recipes import default_seed
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    monkeypatch.delenv("TVAD_SEED", raising=False)
    assert default_seed() == 0 and cache_path("rod_bubbles", "vad") == cache_path("rod_bubbles", "vad", 0)
    monkeypatch.setenv("TVAD_SEED", "2")
    assert default_seed() == 2 and recipe("rod_bubbles", "ad")["seed"] == 2
    assert cache_path("rod_bubbles", "vad") == cache_path("rod_bubbles", "vad", 2) != cache_path("rod_bubbles", "vad", 0)
    assert recipe("rod_bubbles", "ad", 1)["seed"] == 1            # an explicit seed wins
    for bad in ("-1", "one", "1.5"):
        monkeypatch.setenv("TVAD_SEED", bad)
        with pytest.raises(ValueError, match="TVAD_SEED"):
            cache_path("moving_block", "ae")


def test_pretrained_interrupted_mid_training_leaves_the_cache_as_it_was(monkeypatch, tmp_path):
    from tvad_mini.recipes import pretrained
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    monkeypatch.setenv("TVAD_TRAIN", "1")                 # not the shipped model
    path = cache_path("moving_block", "ae")
    path.write_bytes(b"a damaged cache file")             # pretrained will try to retrain over it
    calls = {"n": 0}
    real_step = torch.optim.Adam.step

    def step_then_ctrl_c(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return real_step(self, *args, **kwargs)
    monkeypatch.setattr(torch.optim.Adam, "step", step_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt), pytest.warns(UserWarning, match="retraining"):
        pretrained("moving_block", "ae")
    assert calls["n"] == 5                                  # it was training when the interrupt came
    assert [p.name for p in tmp_path.iterdir()] == [path.name] and path.read_bytes() == b"a damaged cache file"


@pytest.fixture
def instant_recipes(monkeypatch, tmp_path):
    """pretrained with an empty cache in tmp_path and local training (TVAD_TRAIN=1), which makes
    untrained recipe models at once; returns the list of the kinds it trained."""
    from tvad_mini import recipes
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("TVAD_TRAIN", "1")
    trained = []

    def untrained(name, kind, seed, progress):
        trained.append(kind)
        spec = recipes.recipe(name, kind, seed)
        return tv.make_model(kind, recipes.recipe_env(name), **{"init_seed": spec["seed"], **spec["config"]})

    monkeypatch.setattr(recipes, "train_recipe", untrained)
    return trained


def test_pretrained_retrains_a_foreign_or_damaged_file_and_names_it(instant_recipes):
    import re
    import warnings
    from tvad_mini.recipes import pretrained
    path = cache_path("moving_block", "ae")
    path.parent.mkdir(parents=True)
    tv.make_model("e2c", tv.make_env("moving_block")).save(path)            # an e2c file where the ae belongs
    with pytest.warns(UserWarning, match=re.escape(f"retraining {path}: it holds an e2c model, not ae")):
        assert pretrained("moving_block", "ae").kind == "ae"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pretrained("moving_block", "ae").kind == "ae" and instant_recipes == ["ae"]   # cached now: no warning
    tv.make_model("ae", tv.make_env("moving_block", window="full")).save(path)   # another world's ae
    with pytest.warns(UserWarning, match="its world is"):
        pretrained("moving_block", "ae")
    tv.make_model("ae", tv.make_env("moving_block"), hidden=16).save(path)       # another recipe's config
    with pytest.warns(UserWarning, match="its config"):
        pretrained("moving_block", "ae")
    path.write_bytes(path.read_bytes()[:1000])                                  # truncated
    with pytest.warns(UserWarning, match=re.escape(f"retraining {path}: {path} is not a readable")):
        pretrained("moving_block", "ae")
    assert instant_recipes == ["ae"] * 4


def test_pretrained_refuses_a_cache_it_cannot_write_before_training(instant_recipes, monkeypatch, tmp_path):
    from tvad_mini.recipes import pretrained
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path / "a_file"))
    with pytest.raises(ValueError, match="is a file, not a folder"):
        pretrained("moving_block", "ae")
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path / "a_file" / "below"))
    with pytest.raises(ValueError, match="cannot be written|is a file"):
        pretrained("moving_block", "ae")
    assert instant_recipes == []                                                # refused before any training


def test_two_callers_that_need_a_model_at_once_train_it_once(instant_recipes, monkeypatch):
    """The second waits for the first one's file: the lock that keeps test workers and jobs from
    training one model twice."""
    import threading
    import time
    from tvad_mini import recipes
    quick = recipes.train_recipe

    def slow(*args):
        time.sleep(0.5)
        return quick(*args)
    monkeypatch.setattr(recipes, "train_recipe", slow)
    kinds = []
    callers = [threading.Thread(target=lambda: kinds.append(recipes.pretrained("moving_block", "ae").kind)) for _ in range(2)]
    for caller in callers:
        caller.start()
    for caller in callers:
        caller.join()
    path = cache_path("moving_block", "ae")
    assert kinds == ["ae", "ae"] and instant_recipes == ["ae"]
    assert [p.name for p in path.parent.iterdir()] == [path.name]                 # no lock file left


def test_train_missing_trains_only_what_the_cache_lacks(instant_recipes):
    from tvad_mini.recipes import train_missing
    todo = [("moving_block", "ae", None), ("moving_block", "vad", 1)]
    assert train_missing(todo, jobs=1) == [str(cache_path("moving_block", "ae")), str(cache_path("moving_block", "vad", 1))]
    assert train_missing(todo) == [] and instant_recipes == ["ae", "vad"]          # cached now: nothing trains
    with pytest.raises(ValueError, match="jobs"):
        train_missing(todo, jobs=0)


@pytest.mark.parametrize("name", ["moving_block", "rod_collar_bubbles"])
@pytest.mark.parametrize("kind", ["ae", "e2c", "ad", "vad"])
def test_every_world_trains_from_scratch_by_its_recipe(name, kind):
    """The lessons load the shipped models, so CI trains here, from scratch, one recipe of each
    world that has recipes (the cartpole's low levels are the rod's models) with all four kinds:
    the recipes' own code path (train_recipe), on a short budget (one start search where the
    recipe has them)."""
    from tvad_mini.recipes import matches, recipe, train_recipe
    options = recipe(name, kind)["train"]
    rounds = min(options.get("start_search_rounds", 0), 1)
    runs = 1 + options.get("tangent_rounds", 0)                      # each tangent round runs the steps again
    model = train_recipe(name, kind, seed=0, steps=150, start_search_steps=25, start_search_rounds=rounds)
    assert matches(model, name, kind, 0) is None and len(model.history["loss"]) == rounds * 25 + runs * 150
    assert np.mean(model.history["rec"][-10:]) < 0.85 * model.history["rec"][0]        # it learns
