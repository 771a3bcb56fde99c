"""Multi-candidate latent tracking over trajectories (paper section 4.3, Algorithm 1).

`LatentTracker` keeps K latent candidates per trajectory like a particle filter: each is
scored by how well its trajectory, rolled back through the dynamics, explains every
observation seen, and the best one is returned. With `walls`, a move the world cut short puts
the candidates at the end of the training data's range (`at_walls`).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from .models.latent_models import LatentModel
from .models.loss import bce
from .models.search import SearchConfig, pick, refine
from .settings import Settings, count, flag, positive, real


@dataclass(frozen=True)
class TrackerConfig(Settings):
    """How a LatentTracker starts and updates its K candidates per trajectory.

    The defaults: the starting search stops once its best candidate has converged, and each
    update refines by up to 10 Adam steps, stopping likewise; as accurate as 64 candidates and
    40 steps in a fifth of the time (benchmarks/bench_tracking.py measures both)."""

    n_candidates: int = count(32)                  # K candidates per trajectory
    seed: int = count(0, minimum=0)                # the starting search's and the process noise's
    start_steps: int = count(40, minimum=0)        # Adam steps of the starting search, at most
    start_tol: float = real(0.01, minimum=0.0)     # ... which stops once converged (BCE; 0: never)
    process_noise: float = real(0.05, minimum=0.0)   # x the codebook's std, added at each update
    update_steps: int = count(10, minimum=0)       # Adam steps per update, at most
    update_lr: float = positive(0.1)
    update_tol: float = real(0.01, minimum=0.0)    # an update stops once converged (BCE; 0: never)
    window: int | None = count(None, optional=True)   # score on the latest `window` observations only
    walls: bool = flag(False)                      # a move the world cut short puts the candidates at its range end
    goal_steps: int | None = count(None, optional=True)   # the goal's search: all these steps (None: as the start's)

    def start_search(self) -> SearchConfig:
        """The inference search that starts the candidates."""
        return SearchConfig(n_candidates=self.n_candidates, seed=self.seed, steps=self.start_steps, tol=self.start_tol)

    def for_goal(self) -> "TrackerConfig":
        """The config that infers the goal's latent: with goal_steps, its starting search runs
        that many steps and never stops early (a chart that holds the goal's region more than
        once has local optima there, and every trial steers to the one found)."""
        return self if self.goal_steps is None else self.replace(start_steps=self.goal_steps, start_tol=0.0)


TRACKER = TrackerConfig()


class LatentTracker:
    """Track B trajectories at once with K latent candidates each (config: a TrackerConfig,
    with `options`, its field names, replacing some fields).

    reset(obs) starts the candidates by inference search (config.start_search()).
    update(action, obs) propagates them with (A, B) plus Gaussian noise (process_noise x the
    codebook's std; drawn once for the K candidates and shared by every trajectory, so that a
    trajectory's track does not depend on the others in its batch), refines them against the
    new observation (up to update_steps Adam steps at update_lr, stopping once converged by
    update_tol, see models.search.refine) and
    returns, per trajectory, the candidate whose rolled-back trajectory has the lowest summed
    BCE against every observation seen, or only the latest `window` ones (for a world that
    also moves by itself, unknown to the dynamics). For AE/E2C the latent is simply the
    encoder's (K = 1). `candidates` (B, K, n_z) is the current set, `losses` (B, K) their scores.

    update(action, obs, executed) also takes the move the world carried out (env.executed_actions),
    which is less than `action` where the state box stopped it. With config.walls the candidates
    move by it, and where it fell short they are put at the range end (at_walls); otherwise
    `executed` is ignored.
    """

    def __init__(self, model: LatentModel, config: TrackerConfig = TRACKER, **options):
        self.model = model
        self.config = config.replace(**options)
        self.gen = torch.Generator().manual_seed(self.config.seed + 1)
        self.candidates: torch.Tensor | None = None
        self.losses: torch.Tensor | None = None
        self.observations: list[torch.Tensor] = []
        self.actions: list[torch.Tensor] = []

    def reset(self, obs) -> torch.Tensor:
        """obs (B, *obs_shape) -> z (B, n_z); forgets earlier observations."""
        obs = self.model.check_obs(obs)
        self.observations, self.actions = [obs], []
        if not self.model.decoder_only:
            return self.encode(obs)
        z, self.candidates, self.losses = self.model.search(obs, self.config.start_search())
        return z

    def update(self, action, obs, executed=None) -> torch.Tensor:
        """action (B, n_u) taken after the last observation, the new obs (B, *obs_shape) and,
        optionally, the move the world carried out (B, n_u) -> z (B, n_z)."""
        if not self.observations:
            raise RuntimeError("call reset(obs) before update(action, obs)")
        action, obs = self.model.check_action(action), self.model.check_obs(obs)
        walled = self.config.walls and executed is not None
        moved = self.model.check_action(executed, "executed") if walled else action
        if len(action) != len(self.observations[0]) or len(obs) != len(action) or len(moved) != len(action):
            raise ValueError(f"action, obs and executed must have B = {len(self.observations[0])} rows, "
                             f"got {len(action)}, {len(obs)} and {len(moved)}")
        self.observations.append(obs)
        self.actions.append(moved)
        window = self.config.window
        if window is not None:
            self.observations = self.observations[-window:]
            self.actions = self.actions[len(self.actions) - (window - 1):]
        if not self.model.decoder_only:
            return self.encode(obs)
        decoder = self.model.decoder
        with torch.no_grad():
            _, _, std = self.model.codebook.stats()
            z = self.model.dynamics(self.candidates, moved[:, None])
            noise = torch.randn(z.shape[1:], generator=self.gen)      # (K, n_z), the same for every row:
            z = z + self.config.process_noise * std * noise          # a row's track is its own alone
            if walled:
                z = self.at_walls(z, action, moved)
        self.candidates = refine(decoder, z, obs, self.config.update_steps, self.config.update_lr, self.config.update_tol)
        with torch.no_grad():
            self.losses = self.window_losses(self.candidates)
            return pick(self.candidates, self.losses)

    def at_walls(self, z: torch.Tensor, action: torch.Tensor, moved: torch.Tensor) -> torch.Tensor:
        """Candidates z (B, K, n_z) after a move: in each action dimension where the move
        carried out `moved` (B, n_u) fell short of `action`, the state box stopped it, so each
        candidate's coordinate in action units, w = B^+ z, is set to the end of the codebook's
        range in that direction (z moves along B's column). The perfect filter knows the box;
        this is the same knowledge taken from the training data, and it holds where the chart is
        affine in the state (analysis.chart): on the moving block's shipped chart it harms."""
        short = (action - moved).abs() > 1e-6                                   # (B, n_u)
        if not short.any():
            return z
        B = self.model.B.detach()
        to_units = torch.linalg.pinv(B)                                         # (n_u, n_z)
        units = self.model.codebook.mean.detach() @ to_units.T                  # (C, n_u)
        end = torch.where(action < moved, units.min(0).values, units.max(0).values)   # (B, n_u)
        w = z @ to_units.T                                                      # (B, K, n_u)
        shift = torch.where(short[:, None], end[:, None] - w, 0.0)
        return z + shift @ B.T

    def window_losses(self, z: torch.Tensor) -> torch.Tensor:
        """Summed BCE of each candidate's rolled-back trajectory against every observation
        seen: z (B, K, n_z) at the latest time -> (B, K). One decoder call for the window."""
        latents = [z]
        for action in reversed(self.actions):
            latents.append(self.model.dynamics.rollback(latents[-1], action[:, None]))
        latents = torch.stack(latents[::-1])                                   # (t+1, B, K, n_z)
        seen = torch.stack(self.observations)[:, :, None]                       # (t+1, B, 1, *obs_shape)
        return bce(self.model.decoder(latents), seen, len(self.model.obs_shape)).sum(0)

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.model.embed(obs)
        self.candidates, self.losses = z[:, None], torch.zeros(len(z), 1)
        return z
