"""Checks for the problem sets: each compares a student's function with the library's
reference on random inputs and raises `CheckFailed` with a plain-words message."""
from __future__ import annotations

import numpy as np
import torch
from torch.distributions import MultivariateNormal, kl_divergence

from . import aliasing
from .course import CheckFailed, check_against_reference, describe_difference
from .data import collect
from .envs import make_env
from .models.dynamics import LinearDynamics
from .models.loss import bce, standard_normal_kl


# ---------------------------------------------------------------- problem set 01: aliasing

def check_observe_state(observe_state, n: int = 40, seed: int = 0) -> int:
    """observe_state(x, y) -> (8, 12) mask must equal the moving block's observation."""
    env = make_env("moving_block")
    states = np.concatenate([[[0, 0], env.state_high, [6, 3]], env.sample_states(n, seed)])
    return check_against_reference(
        observe_state, lambda x, y: env.observe([[x, y]])[0],
        [(int(x), int(y)) for x, y in states], "observe_state",
        hint="x is the column and y the row of the block's top-left cell; the block is 3 wide and "
             "12 tall; the window shows rows 6-13 and columns 4-15 of the grid.")


def _class_difference(got, want) -> str | None:
    """Compare two partitions of item indices, naming a pair of items that is misplaced."""
    try:
        got_sets = [set(int(i) for i in np.ravel(c)) for c in got]
    except (TypeError, ValueError):
        return "return a list of arrays (or lists) of item indices, one per class"
    label = {}
    for k, members in enumerate(got_sets):
        for i in members:
            if i in label:
                return f"item {i} is in two classes"
            label[i] = k
    want_sets = [set(int(i) for i in c) for c in want]
    everything = set().union(*want_sets)
    if set(label) != everything:
        missing = sorted(everything - set(label))
        return f"item {missing[0]} is in no class" if missing else \
            f"item {sorted(set(label) - everything)[0]} does not exist"
    for members in want_sets:
        first, *rest = sorted(members)
        for i in rest:
            if label[i] != label[first]:
                return f"items {first} and {i} have the same observation but you put them in different classes"
    for members in got_sets:
        first, *rest = sorted(members)
        for i in rest:
            if not any(first in w and i in w for w in want_sets):
                return f"items {first} and {i} have different observations but you put them in one class"
    return None


def check_aliasing_classes(aliasing_classes, seed: int = 0) -> int:
    """aliasing_classes(obs) must group item indices by identical observation."""
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    obs = env.observe(env.all_states())
    cases = [(obs,), (obs[rng.permutation(len(obs))],), (obs[rng.integers(0, len(obs), 50)],)]
    return check_against_reference(aliasing_classes, aliasing.aliasing_classes, cases, "aliasing_classes",
                                   hint="two items belong together exactly when every pixel is equal.",
                                   difference=_class_difference)


def check_encoder_floor(encoder_floor, seed: int = 0) -> int:
    """encoder_floor(data, history) must equal the reference on small random datasets."""
    env = make_env("moving_block")
    cases = [(collect(env, n, 6, seed + n), k) for n in (3, 20, 80) for k in (1, 2, 3)]
    return check_against_reference(
        encoder_floor, aliasing.encoder_floor, cases, "encoder_floor",
        hint="group the transitions with t >= history - 1 by their last `history` observations AND "
             "actions; predict each group's mean next observation; average the squared error over "
             "transitions and pixels.")


# ---------------------------------------------------------------- problem set 02: the VAD loss

def _random_gaussians(rng: np.random.Generator, batch: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Means (batch, n) and full SPD covariances (batch, n, n), float64."""
    mean = torch.as_tensor(rng.standard_normal((batch, n)))
    root = torch.as_tensor(rng.standard_normal((batch, n, n)))
    return mean, root @ root.transpose(-1, -2) + 0.1 * torch.eye(n, dtype=torch.float64)


def _dynamics(A: torch.Tensor, B: torch.Tensor) -> LinearDynamics:
    dynamics = LinearDynamics(A.shape[0], B.shape[1]).double()
    with torch.no_grad():
        dynamics.A.copy_(A)
        dynamics.B.copy_(B)
    return dynamics


def reference_predicted_gaussian(A, B, mean, var, u):
    """q_hat = N(A mean + B u, A diag(var) A^T): (b, n), (b, n, n)."""
    with torch.no_grad():
        return _dynamics(A, B).propagate(mean, torch.diag_embed(var), u)


def check_predicted_gaussian(predicted_gaussian, n_cases: int = 8, seed: int = 0) -> int:
    """predicted_gaussian(A, B, mean, var, u) -> (mean_hat, cov_hat) of the latent one step on."""
    rng = np.random.default_rng(seed)
    cases = []
    for n, m in [(2, 2)] * (n_cases - 2) + [(3, 2), (2, 1)]:
        cases.append((torch.as_tensor(rng.standard_normal((n, n))), torch.as_tensor(rng.standard_normal((n, m))),
                      torch.as_tensor(rng.standard_normal((5, n))), torch.as_tensor(rng.uniform(0.01, 2, (5, n))),
                      torch.as_tensor(rng.standard_normal((5, m)))))

    def difference(got, want):
        if not isinstance(got, tuple) or len(got) != 2:
            return "return a tuple (mean_hat, cov_hat)"
        for label, g, w in zip(("mean_hat", "cov_hat"), got, want):
            problem = describe_difference(g, w)
            if problem:
                return f"{label}: {problem}"
        return None

    return check_against_reference(predicted_gaussian, reference_predicted_gaussian, cases, "predicted_gaussian",
                                   hint="the mean moves like a latent, A mean + B u; the covariance is A Sigma A^T "
                                        "with Sigma = diag(var), and u adds no variance.", difference=difference)


def check_gaussian_kl(gaussian_kl, seed: int = 0) -> int:
    """gaussian_kl(mean_p, cov_p, mean_q, cov_q) -> KL(p || q) per row, against torch.distributions."""
    rng = np.random.default_rng(seed)
    cases = [(*_random_gaussians(rng, 6, n), *_random_gaussians(rng, 6, n)) for n in (2, 2, 3, 1)]
    p_equals_q = _random_gaussians(rng, 4, 2)
    cases.append((*p_equals_q, *p_equals_q))
    return check_against_reference(
        gaussian_kl, lambda mp, cp, mq, cq: kl_divergence(MultivariateNormal(mp, cp), MultivariateNormal(mq, cq)),
        cases, "gaussian_kl",
        hint="KL(p||q) = 0.5 [tr(Sq^-1 Sp) + (mq - mp)^T Sq^-1 (mq - mp) - n + log det Sq - log det Sp], one value per row.")


def reference_vad_terms(decoder, A, B, batch: dict) -> dict:
    """The four VAD loss terms with the given reparameterisation noise (see problem set 02)."""
    with torch.no_grad():
        std_t = torch.exp(0.5 * batch["log_var_t"])
        z_t = batch["mean_t"] + std_t * batch["eps_t"]                                 # (M, b, n)
        z_hat = (batch["mean_t"] + std_t * batch["eps_hat"]) @ A.T + batch["u"] @ B.T  # A (mu + s eps) + B u
        q_hat = _dynamics(A, B).gaussian(batch["mean_t"], torch.diag_embed(std_t ** 2), batch["u"])
        q_next = MultivariateNormal(batch["mean_next"], torch.diag_embed(torch.exp(batch["log_var_next"])))
        return {"rec": bce(decoder(z_t), batch["x_t"], 2).mean(),
                "pred": bce(decoder(z_hat), batch["x_next"], 2).mean(),
                "cons": kl_divergence(q_hat, q_next).mean(),
                "reg": (standard_normal_kl(batch["mean_t"], batch["log_var_t"])
                        + standard_normal_kl(batch["mean_next"], batch["log_var_next"])).mean()}


def random_vad_batch(rng: np.random.Generator, b: int = 6, n_samples: int = 3) -> dict:
    """Inputs of vad_loss_terms: moving-block observations, actions, codebook Gaussians and noise."""
    env = make_env("moving_block")
    states = env.sample_states(b, rng)
    u = env.sample_actions(b, rng)
    t = lambda a: torch.as_tensor(a, dtype=torch.float64)   # noqa: E731
    return {"x_t": t(env.observe(states)), "x_next": t(env.observe(env.step(states, u))), "u": t(u),
            "mean_t": t(rng.standard_normal((b, 2))), "log_var_t": t(rng.uniform(-4, 0, (b, 2))),
            "mean_next": t(rng.standard_normal((b, 2))), "log_var_next": t(rng.uniform(-4, 0, (b, 2))),
            "eps_t": t(rng.standard_normal((n_samples, b, 2))), "eps_hat": t(rng.standard_normal((n_samples, b, 2)))}


def check_vad_loss_terms(vad_loss_terms, seed: int = 0) -> int:
    """vad_loss_terms(decoder, A, B, batch) -> {"rec", "pred", "cons", "reg"} scalars."""
    from .models import make_model
    rng = np.random.default_rng(seed)
    decoder = make_model("vad", make_env("moving_block")).decoder.double()
    cases = [(decoder, torch.as_tensor(np.eye(2) + 0.2 * rng.standard_normal((2, 2))),
              torch.as_tensor(rng.standard_normal((2, 2))), random_vad_batch(rng)) for _ in range(4)]

    def difference(got, want):
        if not isinstance(got, dict) or set(got) != set(want):
            return f"return a dict with the keys {sorted(want)}"
        for term in ("rec", "pred", "cons", "reg"):
            problem = describe_difference(got[term], want[term], rtol=1e-4)
            if problem:
                return f"the term {term!r} is off: {problem}"
        return None

    return check_against_reference(vad_loss_terms, reference_vad_terms, cases, "vad_loss_terms",
                                   hint="average every term over the batch (and the M samples); BCE sums over pixels.",
                                   difference=difference)


# ---------------------------------------------------------------- problem set 03: inference by search

def _search_cases(seed: int, n: int = 3):
    """(model, z (B, K, 2) float32, obs (B, 8, 12)) triples with a small untrained decoder."""
    from .models import make_model
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    model = make_model("ad", env, hidden=32, init_seed=seed)
    return [(model, torch.as_tensor(rng.standard_normal((b, k, 2)), dtype=torch.float32),
             torch.as_tensor(env.observe(env.sample_states(b, rng)))) for b, k in [(1, 5), (4, 8), (3, 1)][:n]]


def check_candidate_losses(candidate_losses, seed: int = 0) -> int:
    """candidate_losses(decoder, z, obs) -> the BCE (B, K) of every candidate's decoded logits."""
    from .inference import candidate_losses as reference
    triples = _search_cases(seed)
    cases, model = [(m.decoder, z, obs) for m, z, obs in triples], triples[0][0]
    return check_against_reference(
        candidate_losses, lambda decoder, z, obs: reference(model, z, obs), cases, "candidate_losses",
        hint="decoder(z) has shape (B, K, 8, 12); compare it with obs[:, None] (one observation per row, shared by "
             "its K candidates) and sum the BCE over the 8 x 12 pixels.",
        difference=lambda got, want: describe_difference(got, want, atol=1e-4, rtol=1e-5))


def check_search(search, seed: int = 0) -> int:
    """search(decoder, z0, obs, steps, lr) -> the candidates after `steps` Adam steps, (B, K, n_z)."""
    from .inference import refine
    cases = [(m, z, obs, steps, lr) for (m, z, obs), (steps, lr) in zip(_search_cases(seed), [(5, 0.1), (20, 0.05), (1, 0.3)])]
    return check_against_reference(
        lambda m, z, obs, steps, lr: search(m.decoder, z, obs, steps, lr), refine, cases, "search",
        hint="one torch.optim.Adam over the whole (B, K, n_z) tensor; minimise the SUM of all candidate losses "
             "(each candidate's gradient then depends on it alone); decoder weights stay fixed.",
        difference=lambda got, want: describe_difference(got, want, atol=1e-4, rtol=1e-4))


def reference_nearest_entries(train_obs, obs, n: int) -> torch.Tensor:
    """Indices (B, n) of the n training observations closest (Euclidean) to each observation."""
    return torch.cdist(obs.flatten(1), train_obs.flatten(1)).topk(n, dim=1, largest=False).indices


def check_nearest_entries(nearest_entries, seed: int = 0) -> int:
    """nearest_entries(train_obs, obs, n) -> (B, n) entries at the n smallest distances (ties: any)."""
    env, rng = make_env("moving_block"), np.random.default_rng(seed)
    train_obs = torch.as_tensor(collect(env, 30, 10, seed).obs.reshape(-1, 8, 12))
    cases = [(train_obs, torch.as_tensor(env.observe(env.sample_states(b, rng))), n) for b, n in [(1, 5), (6, 16), (3, 1)]]

    def sorted_distances(find):
        """Compare the distances of the chosen entries, so any choice among equally near ones is right."""
        def distances(train_obs, obs, n):
            index = torch.as_tensor(np.asarray(find(train_obs, obs, n))).long()
            if index.shape != (len(obs), n):
                raise CheckFailed(f"nearest_entries(..., n={n}) has shape {tuple(index.shape)}, expected {(len(obs), n)}")
            if any(len(set(row.tolist())) < n for row in index):
                raise CheckFailed("nearest_entries names the same entry twice in a row: pick n different entries")
            return torch.linalg.norm((train_obs[index] - obs[:, None]).flatten(2), dim=2).sort(dim=1).values
        return distances

    return check_against_reference(sorted_distances(nearest_entries), sorted_distances(reference_nearest_entries), cases,
                                   "nearest_entries (compared by the distances of the entries it picks)", hint="flatten the observations to rows and use "
                                   "torch.cdist, then the n smallest per row (torch.topk with largest=False).")


# ---------------------------------------------------------------- problem set 04: LQR and MPC

def random_system(rng: np.random.Generator, n: int = 2, m: int = 2):
    """A stabilisable (A, B) near an integrator and SPD costs Q, R."""
    A = np.eye(n) + 0.15 * rng.standard_normal((n, n))
    B = np.eye(n, m) + 0.3 * rng.standard_normal((n, m))
    q, r = rng.standard_normal((n, n)), rng.standard_normal((m, m))
    return A, B, q @ q.T + 0.5 * np.eye(n), 0.1 * (r @ r.T) + 0.1 * np.eye(m)


def check_dare_iteration(dare_iteration, seed: int = 0) -> int:
    """dare_iteration(A, B, Q, R) -> S must match control.dare's X."""
    import control
    rng = np.random.default_rng(seed)
    cases = [random_system(rng) for _ in range(4)] + [random_system(rng, 3, 1)]
    return check_against_reference(dare_iteration, lambda A, B, Q, R: control.dare(A, B, Q, R)[0], cases,
                                   "dare_iteration", hint="start from S = Q and repeat S <- Q + A'SA - A'SB "
                                   "(R + B'SB)^-1 B'SA until it stops changing (a few hundred iterations).",
                                   difference=lambda got, want: describe_difference(got, want, atol=1e-6, rtol=1e-6))


def _box_model(A, B, low, high):
    from types import SimpleNamespace
    return SimpleNamespace(A=A, B=B, action_low=low, action_high=high)


def check_lqr_step(lqr_step, seed: int = 0) -> int:
    """lqr_step(K, z, z_goal, low, high) -> clip(-K (z - z_goal)) row by row."""
    from .control import LQR
    rng = np.random.default_rng(seed)
    cases = []
    for scale in (0.1, 1.0, 10.0, 10.0):
        A, B, Q, R = random_system(rng)
        K = LQR(_box_model(A, B, -3, 3), Q=Q, R=R).K
        cases.append((K, scale * rng.standard_normal((6, 2)), scale * rng.standard_normal((6, 2)), -np.full(2, 3.0),
                      np.full(2, 3.0)))
    return check_against_reference(
        lqr_step, lambda K, z, g, lo, hi: np.clip(-(z - g) @ K.T, lo, hi), cases, "lqr_step",
        hint="z and z_goal are batches of rows, so the feedback is -(z - z_goal) @ K.T; then clip to [low, high].")


def check_mpc_action(mpc_action, seed: int = 0) -> int:
    """mpc_action(A, B, Q, R, S, z0, z_goal, horizon, low, high) -> the first optimal action (n_u,)."""
    import control
    from .control import MPC
    rng = np.random.default_rng(seed)
    cases = []
    for scale in (0.3, 5.0, 20.0):
        A, B, Q, R = random_system(rng)
        cases.append((A, B, Q, R, control.dare(A, B, Q, R)[0], scale * rng.standard_normal(2), np.zeros(2), 6,
                      -np.full(2, 1.0), np.full(2, 1.0)))

    def reference(A, B, Q, R, S, z0, goal, horizon, low, high):
        return MPC(_box_model(A, B, low, high), horizon=horizon, Q=Q, R=R).act(z0[None], goal[None])[0]

    return check_against_reference(mpc_action, reference, cases, "mpc_action",
                                   hint="cost: sum over t=1..H-1 of (z_t - z_g)'Q(z_t - z_g), plus u_t'Ru_t for "
                                        "t=0..H-1, plus the terminal (z_H - z_g)'S(z_H - z_g); constraints: the "
                                        "dynamics from z_0 and low <= u_t <= high.",
                                   difference=lambda got, want: describe_difference(got, want, atol=2e-3, rtol=1e-3))


# ---------------------------------------------------------------- problem set 05: latent analysis

def check_noise_start(noise_start, seed: int = 0) -> int:
    """noise_start(codebook, z_gth, level, eps) -> z_gth + level * (per-dimension std of the codebook) * eps."""
    rng = np.random.default_rng(seed)
    cases = []
    for level in (0.0, 0.02, 0.5):
        codebook = torch.as_tensor(rng.standard_normal((200, 2)) * [3.0, 0.5])
        cases.append((codebook, codebook[:7], level, torch.as_tensor(rng.standard_normal((7, 2)))))
    return check_against_reference(noise_start, lambda c, z, level, eps: z + level * c.std(0) * eps, cases,
                                   "noise_start", hint="the noise is proportional to the latent dispersion: scale "
                                   "each dimension by that dimension's std over the codebook (codebook.std(0)).")


def check_neighbour_preservation(neighbour_preservation, seed: int = 0) -> int:
    """neighbour_preservation(states, latents, k) on points without ties, against the library's."""
    from .analysis import neighbour_preservation as reference
    rng = np.random.default_rng(seed)
    states = rng.uniform(0, 10, (80, 2))
    cases = [(states, states * [2.0, 0.5], 5), (states, rng.standard_normal((80, 2)), 5),
             (states, states + 0.5 * rng.standard_normal((80, 2)), 10), (states, states[::-1].copy(), 3)]
    return check_against_reference(neighbour_preservation, lambda s, z, k: reference(s, z, k, n_points=None), cases,
                                   "neighbour_preservation", hint="for each point, take its k nearest OTHER points "
                                   "in latent space and in state space; score |common| / k; average over points.")


def check_median_time(median_time, seed: int = 0) -> int:
    """median_time(fn, repeats, clock) -> the median of `repeats` timed calls after one untimed warm-up."""
    from .analysis import median_time as reference
    rng = np.random.default_rng(seed)

    def fake(durations):
        """fn, repeats and a fake clock that advances by durations[i] during fn's i-th call (0: the warm-up)."""
        state = {"now": 0.0, "calls": 0}

        def fn():
            state["now"] += durations[min(state["calls"], len(durations) - 1)]
            state["calls"] += 1

        return fn, len(durations) - 1, lambda: state["now"]

    def timed(timer):
        return lambda durations: timer(*fake(durations))

    cases = [([5.0, 1.0, 2.0, 3.0],), ([9.0, *rng.uniform(0, 1, 7)],), ([100.0, 0.1, 0.3],)]
    return check_against_reference(timed(median_time), timed(lambda fn, r, clock: reference(fn, r, clock=clock)[0]),
                                   cases, "median_time (on a fake clock; the argument lists each call's duration)",
                                   hint="call fn() once before timing (the first call pays for warm-up), then time "
                                        "each of the `repeats` calls with clock() and return the median.")


__all__ = ["CheckFailed", "check_aliasing_classes", "check_encoder_floor", "check_gaussian_kl", "check_observe_state",
           "check_predicted_gaussian", "check_vad_loss_terms", "check_dare_iteration", "check_lqr_step",
           "check_candidate_losses", "check_search", "check_nearest_entries", "check_noise_start",
           "check_neighbour_preservation", "check_median_time",
           "check_mpc_action"]
