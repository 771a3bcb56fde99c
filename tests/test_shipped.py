"""The shipped reference models: every file current and loading (`models check`), the file
format's checks, and where `pretrained` takes a model from."""
import warnings

import numpy as np
import pytest
import torch

import tvad_mini as tv
from tvad_mini import recipes, shipped
from tvad_mini.recipes import check_shipped, load_shipped, pretrained, shipped_spec


def test_every_shipped_model_is_current_and_loads():
    """What `python -m tvad_mini models check` checks: a recipe changed without rebuilding
    the shipped models fails here."""
    problems = {name: problem for name, (problem, _) in check_shipped().items() if problem is not None}
    assert not problems, (f"shipped models not current: {problems}; run `python -m tvad_mini models build` "
                          f"(TVAD_CACHE=$(mktemp -d) to train them all from scratch)")
    assert len(check_shipped()) == len(recipes.shipped_models()) + len(tv.envs.RECIPES)   # and the shown arrays


def test_shipped_models_are_small():
    sizes = [path.stat().st_size for path in shipped.FOLDER.glob("*.pt")]
    assert sizes and sum(sizes) <= 20e6


def untrained(name, kind):
    """The recipe's model of training seed 0 before training, with a codebook for AD and VAD."""
    spec = shipped_spec(name, kind)
    model = tv.make_model(kind, recipes.recipe_env(name), **{"init_seed": 0, **spec["config"]})
    if model.decoder_only:
        data = recipes.recipe_data(name)[0]
        model.attach_training_data(torch.as_tensor(data.obs), torch.as_tensor(data.actions))
    return model


@pytest.mark.parametrize("kind", ["ae", "vad"])
def test_a_shipped_file_loads_the_same_model_without_its_observations(kind, tmp_path):
    model = untrained("moving_block", kind)
    path = shipped.shipped_path("moving_block", kind, tmp_path)
    shipped.write_shipped(model, shipped_spec("moving_block", kind), path)
    assert "codebook.obs" not in torch.load(path, weights_only=True)["state_dict"]
    loaded = load_shipped("moving_block", kind, tmp_path)
    for name, tensor in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[name], tensor), name
    if model.decoder_only:                 # an encoder's shipped file is a whole model file; a codebook's is not
        with pytest.raises(ValueError, match="shipped model without its codebook"):
            tv.load_model(path)


def test_a_shipped_file_of_another_recipe_or_data_is_refused_naming_it(tmp_path, monkeypatch):
    model = untrained("moving_block", "ad")
    spec = shipped_spec("moving_block", "ad")
    path = shipped.shipped_path("moving_block", "ad", tmp_path)
    shipped.write_shipped(model, {**spec, "train": {**spec["train"], "steps": 1}}, path)
    with pytest.raises(ValueError, match=f"{path}.*another version of recipe 'moving_block'.*models build"):
        load_shipped("moving_block", "ad", tmp_path)
    shipped.write_shipped(model, spec, path)
    other = np.array(recipes.training_obs("moving_block"))
    other[0, 0, 0, 0] = 1 - other[0, 0, 0, 0]               # one pixel of one imprint
    with pytest.raises(ValueError, match=f"{path}.*not the ones its codebook was trained on"):
        shipped.read_shipped(path, spec, lambda: other)
    model.save(path)                                   # a plain model file is not a shipped one
    with pytest.raises(ValueError, match="not a shipped one"):
        load_shipped("moving_block", "ad", tmp_path)


def test_the_shown_arrays_ship_and_a_wrong_one_fails_the_check(monkeypatch, tmp_path):
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path / "empty"))
    monkeypatch.setattr(recipes, "shown", lambda env, states: pytest.fail("computed, not read from the shipped file"))
    seen = recipes.training_shown("rod_collar_bubbles")                   # a rod's takes minutes to compute
    assert seen.dtype == bool and seen.shape == (5500, 3) and 0.3 < seen[:, 1].mean() < 0.9
    monkeypatch.undo()
    name = recipes.shown_file("moving_block")
    flipped = np.load(shipped.FOLDER / name)
    flipped[0, 0] = ~flipped[0, 0]
    np.save(tmp_path / name, flipped)
    assert "differ from the world's imprints" in recipes.shown_problem("moving_block", tmp_path / name)
    np.save(tmp_path / name, flipped.astype(np.float32))
    assert "not bool" in recipes.shown_problem("moving_block", tmp_path / name)
    assert "missing" in recipes.shown_problem("moving_block", tmp_path / "none.npy")
    assert recipes.shown_problem("moving_block", shipped.FOLDER / name) is None


def test_a_changed_recipe_fails_the_check_with_the_command_to_run(monkeypatch):
    changed = {**recipes.RECIPES["moving_block"]}
    changed["models"] = {**changed["models"], "vad": {**changed["models"]["vad"], "train": {
        **changed["models"]["vad"]["train"], "steps": 7}}}
    monkeypatch.setitem(recipes.RECIPES, "moving_block", changed)
    report = check_shipped()
    assert "models build" in report["moving_block-vad.pt"][0]
    assert report["moving_block-ae.pt"][0] is None


@pytest.fixture
def instant_training(monkeypatch, tmp_path):
    """An empty cache in tmp_path; training makes untrained models at once and is recorded."""
    monkeypatch.setenv("TVAD_CACHE", str(tmp_path))
    monkeypatch.delenv("TVAD_TRAIN", raising=False)
    monkeypatch.delenv("TVAD_SEED", raising=False)
    trained = []

    def instant(name, kind, seed, progress):
        trained.append((name, kind, seed))
        return tv.make_model(kind, recipes.recipe_env(name), **{"init_seed": seed, **recipes.recipe(name, kind, seed)["config"]})
    monkeypatch.setattr(recipes, "train_recipe", instant)
    return trained


def test_seed_0_is_the_shipped_model_and_other_seeds_train(instant_training):
    model = pretrained("moving_block", "ae")
    assert instant_training == [] and model.history["loss"]             # shipped: trained, and nothing trains here
    assert pretrained("moving_block", "ae", seed=1).kind == "ae" and instant_training == [("moving_block", "ae", 1)]
    with pytest.raises(ValueError, match="only training seed 0 ships"):
        pretrained("moving_block", "ae", seed=1, source="shipped")
    with pytest.raises(ValueError, match="source"):
        pretrained("moving_block", "ae", source="hub")


def test_tvad_train_forces_local_training(instant_training, monkeypatch):
    monkeypatch.setenv("TVAD_TRAIN", "1")
    pretrained("moving_block", "ae")
    assert instant_training == [("moving_block", "ae", 0)]
    assert recipes.train_missing([("moving_block", "ae", 0), ("moving_block", "vad", 0)], jobs=1, progress=False) \
        == [str(recipes.cache_path("moving_block", "vad", 0))]             # the first is cached now
    monkeypatch.setenv("TVAD_TRAIN", "yes")
    with pytest.raises(ValueError, match="TVAD_TRAIN"):
        pretrained("moving_block", "ae")


def test_prepare_models_trains_nothing_for_the_shipped_seed(instant_training):
    assert tv.prepare_models(["moving_block", "rod_bubbles"], jobs=1, progress=False) == [] and instant_training == []
    with pytest.raises(ValueError, match="jobs"):
        tv.prepare_models("moving_block", seed=1, jobs=0)
    with pytest.raises(ValueError, match="unknown recipe"):
        tv.prepare_models("moving_blocks")


def test_a_stale_shipped_model_falls_back_to_local_training_with_a_warning(instant_training, monkeypatch, tmp_path):
    monkeypatch.setattr(shipped, "FOLDER", tmp_path / "none")
    with pytest.warns(UserWarning, match="none/moving_block-ae.pt.*local cache"):
        pretrained("moving_block", "ae")
    assert instant_training == [("moving_block", "ae", 0)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="no shipped model of recipe 'moving_block'"):
            pretrained("moving_block", "ae", source="shipped")


def test_building_the_stale_only_trains_and_writes_the_files_the_check_fails(instant_training, monkeypatch, tmp_path):
    folder = tmp_path / "weights"
    folder.mkdir()
    for path in shipped.FOLDER.glob("moving_block-*"):
        (folder / path.name).write_bytes(path.read_bytes())
    changed = {**recipes.RECIPES["moving_block"]}
    changed["models"] = {**changed["models"], "ae": {**changed["models"]["ae"], "train": {
        **changed["models"]["ae"]["train"], "steps": 7}}}
    monkeypatch.setattr(recipes, "RECIPES", {"moving_block": changed})
    before = {path.name: path.read_bytes() for path in folder.iterdir()}
    written = recipes.build_shipped(jobs=1, progress=False, folder=folder, stale_only=True)
    assert written == [folder / "moving_block-ae.pt"] and instant_training == [("moving_block", "ae", 0)]
    assert {path.name: path.read_bytes() for path in folder.iterdir() if path.name != "moving_block-ae.pt"} == \
        {name: data for name, data in before.items() if name != "moving_block-ae.pt"}
    assert all(problem is None for problem, _ in check_shipped(folder).values())
