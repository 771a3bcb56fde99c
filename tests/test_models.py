"""Models: shapes, make_model errors, input checks, the loss's KL terms, save/load."""
import numpy as np
import pytest
import torch
from torch.distributions import Independent, MultivariateNormal, Normal, kl_divergence

import tvad_mini as tv
from tvad_mini.models import load_model, make_model
from tvad_mini.models.decoder import Decoder
from tvad_mini.models.loss import loss_terms, propagated_diag_kl, standard_normal_kl
from tvad_mini.training import train

KINDS = ["ae", "e2c", "ad", "vad"]


def diag_gaussian(mean, log_var):
    """N(mean, diag(exp(log_var))) as a torch.distributions MultivariateNormal."""
    return MultivariateNormal(mean, scale_tril=torch.diag_embed(torch.exp(0.5 * log_var)))


@pytest.fixture(scope="module")
def data(env):
    return tv.collect(env, 6, 5, seed=1)


@pytest.fixture(scope="module")
def trained(env, data):
    models = {}
    for kind in KINDS:
        models[kind] = make_model(kind, env, hidden=16)
        train(models[kind], data, progress=False, steps=3, batch_size=8)
    return models


@pytest.mark.parametrize("kind", KINDS)
def test_shapes(kind, env, trained):
    model = trained[kind]
    assert model.kind == kind and model.config.latent_dim == env.action_dim == 2
    assert model.A.shape == (2, 2) and model.B.shape == (2, 2)
    probs = model.decode(np.zeros((3, 2)))
    assert probs.shape == (3, 8, 12) and torch.all((probs >= 0) & (probs <= 1))
    assert model.embed(env.observe(env.all_states()[:4])).shape == (4, 2)
    assert model.embed(torch.zeros(1, 8, 12)).shape == (1, 2)


def test_decoder_for_images():
    decoder = Decoder(2, (2, 25, 20), hidden=16)
    assert decoder(torch.zeros(3, 2)).shape == (3, 2, 25, 20)
    assert decoder(torch.zeros(4, 3, 2)).shape == (4, 3, 2, 25, 20)


def test_make_model_errors(env):
    with pytest.raises(ValueError, match="kind.*'ae', 'e2c', 'ad', 'vad'"):
        make_model("vae", env)
    with pytest.raises(ValueError, match="widht"):
        make_model("ae", env, widht=3)
    with pytest.raises(ValueError, match="init_log_var"):
        make_model("ad", env, init_log_var=-3.0)


@pytest.mark.parametrize("config, name", [({"latent_dim": 2.5}, "latent_dim"), ({"layers": -1}, "layers"),
                                          ({"hidden": 0}, "hidden"), ({"init_log_var": float("nan")}, "init_log_var"),
                                          ({"codebook_init_scale": -1.0}, "codebook_init_scale"),
                                          ({"action_step": 0.0}, "action_step"), ({"action_step": "1"}, "action_step")])
def test_make_model_refuses_bad_values(env, config, name):
    with pytest.raises(ValueError, match=name):
        make_model("vad", env, **config)


def test_model_records_its_world(env):
    model = make_model("ad", env)
    assert model.world.obs_shape == env.obs_shape and model.world.name == "moving_block"
    np.testing.assert_array_equal(model.action_low, env.action_low)
    np.testing.assert_array_equal(model.action_high, env.action_high)


@pytest.mark.parametrize("kind", KINDS)
def test_input_errors_name_argument_and_shape(kind, trained):
    model = trained[kind]
    with pytest.raises(ValueError, match=r"z must have shape \(B, 2\)"):
        model.decode(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"obs must have shape \(B, 8, 12\)"):
        model.embed(np.zeros((8, 12)))
    with pytest.raises(ValueError, match="z must be finite"):
        model.decode(np.full((1, 2), np.nan))


def test_make_model_is_deterministic(env):
    a, b = make_model("ae", env, init_seed=3), make_model("ae", env, init_seed=3)
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(p, q), name


def test_gaussian_propagation(env):
    model = make_model("vad", env)
    with torch.no_grad():
        model.dynamics.A.copy_(torch.tensor([[1.0, 0.5], [0.0, 2.0]]))
        model.dynamics.B.copy_(torch.eye(2))
    mean, cov, u = torch.tensor([[1.0, -1.0]]), torch.diag(torch.tensor([0.5, 2.0]))[None], torch.tensor([[0.5, 0.0]])
    q_hat = model.dynamics.gaussian(mean, cov, u)
    assert torch.allclose(q_hat.mean, torch.tensor([[1.0, -2.0]]))
    assert torch.allclose(q_hat.covariance_matrix, torch.tensor([[[1.0, 2.0], [2.0, 8.0]]]), atol=1e-5)


def test_kl_terms_match_hand_example():
    mean, log_var = torch.tensor([[1.0, -2.0]]), torch.log(torch.tensor([[0.5, 2.0]]))
    # KL(N(m, diag v) || N(0, I)) = 0.5 * sum(v + m^2 - 1 - log v)
    by_hand = 0.5 * ((0.5 + 1 - 1 - np.log(0.5)) + (2 + 4 - 1 - np.log(2.0)))
    assert standard_normal_kl(mean, log_var).item() == pytest.approx(by_hand, rel=1e-5)
    q = diag_gaussian(mean, log_var)
    p = MultivariateNormal(torch.zeros(1, 2), torch.eye(2)[None])
    assert kl_divergence(q, p).item() == pytest.approx(by_hand, rel=1e-5)


def test_closed_form_kls_match_torch_distributions():
    gen = torch.Generator().manual_seed(0)
    A, B = torch.randn(2, 2, generator=gen) + 2 * torch.eye(2), torch.randn(2, 2, generator=gen)
    mean, mean_q, u = (torch.randn(7, 2, generator=gen) for _ in range(3))
    log_var, log_var_q = (torch.rand(7, 2, generator=gen) * 4 - 4 for _ in range(2))
    q = Independent(Normal(mean, torch.exp(0.5 * log_var)), 1)
    prior = Independent(Normal(torch.zeros(7, 2), torch.ones(7, 2)), 1)
    assert torch.allclose(standard_normal_kl(mean, log_var), kl_divergence(q, prior), atol=1e-5)
    q_hat = MultivariateNormal(mean @ A.T + u @ B.T, A @ torch.diag_embed(log_var.exp()) @ A.T)
    reference = kl_divergence(q_hat, diag_gaussian(mean_q, log_var_q))
    assert torch.allclose(propagated_diag_kl(A, q_hat.mean, log_var, mean_q, log_var_q), reference, rtol=1e-4, atol=1e-4)


def test_vad_loss_terms_match_torch_distributions(env, data):
    """The fast VAD loss: cons and reg equal the torch.distributions KLs, and the k-step
    samples A^j (mu + std eps) + ... have the mean and covariance of q_hat_{t+j}."""
    model = make_model("vad", env, hidden=16, init_log_var=-1.0)
    train(model, data, progress=False, steps=1)
    with torch.no_grad():
        model.dynamics.A.copy_(torch.tensor([[1.1, 0.3], [-0.2, 0.9]]))
    obs, actions = torch.as_tensor(data.obs[:, :4]).float(), torch.as_tensor(data.actions[:, :3]).float()
    index = torch.arange(6)[:, None] * 6 + torch.arange(4)
    terms = loss_terms(model, obs, actions, index)
    mean, log_var = model.codebook(index[:, :2])
    q, q_next = diag_gaussian(mean[:, 0], log_var[:, 0]), diag_gaussian(mean[:, 1], log_var[:, 1])
    q_hat = model.dynamics.gaussian(mean[:, 0], q.covariance_matrix, actions[:, 0])
    prior = MultivariateNormal(torch.zeros(2), torch.eye(2))
    assert terms["cons"].item() == pytest.approx(kl_divergence(q_hat, q_next).mean().item(), rel=1e-4)
    assert terms["reg"].item() == pytest.approx((kl_divergence(q, prior) + kl_divergence(q_next, prior)).mean().item(), rel=1e-4)
    # the sampler's square root A^3 diag(std) reproduces the covariance of q_hat_{t+3}
    mu, cov = mean[:, 0], q.covariance_matrix
    for j in range(3):
        mu, cov = model.dynamics.propagate(mu, cov, actions[:, j])
    root = torch.linalg.matrix_power(model.A, 3) @ torch.diag_embed(torch.exp(0.5 * log_var[:, 0]))
    assert torch.allclose(root @ root.transpose(-1, -2), cov, atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_save_load_round_trip(kind, trained, tmp_path, env):
    model = trained[kind]
    model.save(tmp_path / "m.pt")
    loaded = load_model(tmp_path / "m.pt")
    assert loaded.kind == kind and loaded.config == model.config and loaded.env_name == "moving_block"
    for (name, p), q in zip(model.state_dict().items(), loaded.state_dict().values()):
        assert torch.equal(p, q), name
    assert loaded.history == model.history and len(loaded.history["loss"]) == 3
    z = torch.tensor([[0.1, -0.2]])
    assert torch.equal(model.decode(z), loaded.decode(z))
    if model.decoder_only:
        assert torch.equal(loaded.train_obs, model.train_obs)
        assert len(loaded.codebook) == 6 * 6


@pytest.mark.parametrize("kind", KINDS)
def test_action_step_fixes_the_norm_of_each_column_of_B(kind, env, data, tmp_path):
    model = make_model(kind, env, hidden=16, action_step=0.5)
    before = model.B.detach().clone()
    train(model, data, progress=False, steps=5, batch_size=8, lr=0.1)
    assert not torch.allclose(model.B, before)
    half_width = (env.action_high - env.action_low) / 2
    assert np.allclose(model.B.detach().norm(dim=0).numpy(), 0.5 / half_width)      # trained: only the directions move
    assert "dynamics.B_direction" in model.state_dict() and "dynamics.B" not in model.state_dict()
    model.save(tmp_path / "m.pt")
    assert torch.equal(load_model(tmp_path / "m.pt").B, model.B) and load_model(tmp_path / "m.pt").config.action_step == 0.5
    assert "dynamics.B" in make_model(kind, env, hidden=16).state_dict()           # without it, B itself is learned


def test_untrained_model_has_empty_history(env, tmp_path):
    model = make_model("ad", env, hidden=16)
    assert model.history == {}
    model.save(tmp_path / "untrained.pt")
    assert load_model(tmp_path / "untrained.pt").history == {}


def test_load_rejects_corrupt_and_foreign_files(tmp_path, trained):
    (tmp_path / "random.pt").write_bytes(np.random.default_rng(0).bytes(300))
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    trained["ae"].save(tmp_path / "good.pt")
    (tmp_path / "cut.pt").write_bytes((tmp_path / "good.pt").read_bytes()[:500])
    for name in ["random.pt", "foreign.pt", "cut.pt"]:
        with pytest.raises(ValueError, match="model file"):
            load_model(tmp_path / name)
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "missing.pt")


def test_load_refuses_damaged_weights(tmp_path, trained):
    """torch's zip reader does not check tensor bytes: the model file's checksum does."""
    trained["vad"].save(tmp_path / "good.pt")
    raw = bytearray((tmp_path / "good.pt").read_bytes())
    weights = trained["vad"].decoder.net[0].weight.detach().numpy().tobytes()
    at = bytes(raw).find(weights[:64])
    assert at > 0
    raw[at:at + 32] = bytes(b ^ 0xFF for b in raw[at:at + 32])
    (tmp_path / "flipped.pt").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="checksum"):
        load_model(tmp_path / "flipped.pt")


def test_save_leaves_no_temporary_file_and_usual_permissions(tmp_path, trained, monkeypatch, usual_mode, ctrl_c):
    trained["ae"].save(tmp_path / "m.pt")
    assert [p.name for p in tmp_path.iterdir()] == ["m.pt"]
    assert (tmp_path / "m.pt").stat().st_mode & 0o777 == usual_mode
    before = (tmp_path / "m.pt").read_bytes()
    monkeypatch.setattr(torch, "save", ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        trained["ae"].save(tmp_path / "m.pt")
    assert [p.name for p in tmp_path.iterdir()] == ["m.pt"] and (tmp_path / "m.pt").read_bytes() == before
    with pytest.raises(FileNotFoundError, match="missing"):
        trained["ae"].save(tmp_path / "missing" / "m.pt")


def test_a_temporary_file_left_by_a_kill_goes_at_the_next_write(tmp_path, trained):
    import os
    import time
    stale, fresh = tmp_path / ".m.pt.abc123.tmp", tmp_path / ".m.pt.def456.tmp"
    for leftover in (stale, fresh):
        leftover.write_bytes(b"half a model")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    trained["ae"].save(tmp_path / "m.pt")
    # the hour-old one was a killed writer's; a recent one may belong to a writer still at work
    assert sorted(p.name for p in tmp_path.iterdir()) == [".m.pt.def456.tmp", "m.pt"]


def test_load_refuses_changed_metadata(tmp_path, trained):
    """The checksum covers what changes behaviour besides the weights: kind, world, config."""
    trained["ae"].save(tmp_path / "good.pt")
    for key, change in (("world", lambda w: {**w, "action_high": [30.0] * len(w["action_high"])}),
                        ("config", lambda c: {**c, "hidden": c["hidden"] * 2}), ("kind", lambda k: "e2c")):
        payload = torch.load(tmp_path / "good.pt", weights_only=True)
        payload[key] = change(payload[key])
        torch.save(payload, tmp_path / f"{key}.pt")
        with pytest.raises(ValueError, match="checksum"):
            load_model(tmp_path / f"{key}.pt")
    assert load_model(tmp_path / "good.pt").kind == "ae"


def test_inverse_dynamics_reads_the_action_back_from_the_latents_move(env):
    """Zero where z' = A z + B u; a B column of zero cannot be met by a latent that does not move."""
    from tvad_mini.models.loss import inverse_dynamics
    model = make_model("ad", env, hidden=16)
    half = torch.as_tensor((model.action_high - model.action_low) / 2, dtype=torch.float32)
    u = half * torch.tensor([[0.5, -1.0], [1.0, 0.25]])
    z = torch.randn(2, 2)
    with torch.no_grad():
        model.dynamics.A.copy_(torch.tensor([[1.0, 0.2], [0.0, 0.9]]))
        assert inverse_dynamics(model, z, model.dynamics(z, u), u).item() == pytest.approx(0.0, abs=1e-9)
        # (0.5^2 + 1 + 1 + 0.25^2) / 2 in half-widths: a latent that ignores the action reads back nothing
        assert inverse_dynamics(model, z, z @ model.A.T, u).item() == pytest.approx(1.15625)
