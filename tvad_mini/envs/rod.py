"""Tactile rod grasping (paper section 5.3, appendix B.3): two fingers squeeze a capsule rod.

The world is the pad plane. Rod frame: origin at the rod's centre, +y along its axis towards
the free tip, +x across it. The state s = (x, y, theta) (mm, mm, rad) is the pose of the pad
centre in the rod frame, in the box S = [-20, 20] x [-20, 50] x [-pi/2, pi/2]. An action is a
regrasp s' = clip(s + clip(u, U), S), translation in the rod frame and rotation about the pad
centre, with U = [-6, 6] x [-5, 5] x [-0.09 pi, 0.09 pi].

The imprint: a pad pixel at pad coordinates (u, v) lies at q = (x, y) + Rot(theta) (u, v);
with r its distance to the rod's axis segment, R(a) the rod's radius at its axial position a
and delta the squeeze depth, the pad is pressed in by max(0, sqrt(R(a)^2 - r^2) - (R0 - delta))
mm, R0 the nominal radius: the pads close to the nominal rod's squeeze. Each sensor smooths
that penetration and maps it to [0, 1]; channel 0 is the left finger, channel 1 the right
(channel 0 mirrored in u: the two cameras face each other). Along the axis, wherever neither
end of the rod is in view, the imprint does not change: the geometric aliasing of this world.

Two handles (`handle`): "plain", the paper's 120 mm rod, goal (0, 45, 0) near its tip, every
aliased pose below the goal; "collar", a 300 mm rod whose ends never come into view, with a
collar at its middle (10 mm long at mid-ramp, 4 mm thicker, its edges ramped over 3 mm), y in
[-60, 60] mm and the goal (0, 0, 0) on the collar: poses on both sides of the goal then share
an imprint, and what the imprint hides matters for the move.

The scene is a pymunk Space (the rod a static capsule, the gripper a kinematic body carrying
the pads); `reference_penetration` takes the penetration from pymunk's point queries and is
the oracle for the batched numpy renderer `penetration`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk
from scipy.ndimage import gaussian_filter

from ..arrays import as_array
from ..settings import check_real
from .base import Env, as_rng, sampler

ACTION_HIGH = np.array([6.0, 5.0, 0.09 * np.pi])
X_RANGE, THETA_RANGE = (-20.0, 20.0), (-np.pi / 2, np.pi / 2)


@dataclass(frozen=True)
class Handle:
    """The rod's shape: `length` mm tip to tip and, at its middle, a collar `collar_length` mm
    long (measured at mid-ramp) and `collar_rise` mm thicker in radius, its edges ramped
    linearly over `ramp` mm; with the y range of the state box and the goal's y (mm)."""

    name: str
    length: float
    y_range: tuple[float, float]
    goal_y: float
    collar_length: float = 0.0
    collar_rise: float = 0.0
    ramp: float = 0.0

    def radius(self, axial: np.ndarray, nominal: float) -> np.ndarray:
        """The rod's radius (mm) at axial positions `axial` (any shape, mm from the middle)."""
        if self.collar_rise == 0:
            return np.full(np.shape(axial), nominal)
        rise = np.clip((self.collar_length / 2 + self.ramp / 2 - np.abs(axial)) / self.ramp, 0.0, 1.0)
        return nominal + self.collar_rise * rise

    def collar_outline(self, nominal: float) -> list[tuple[float, float]]:
        """The collar's outline in the rod frame, a convex polygon (8 corners, mm); [] without one."""
        if self.collar_rise == 0:
            return []
        outer, inner = self.collar_length / 2 + self.ramp / 2, self.collar_length / 2 - self.ramp / 2
        top = nominal + self.collar_rise
        half = [(nominal, outer), (top, inner), (top, -inner), (nominal, -outer)]
        return half + [(-x, y) for x, y in reversed(half)]


HANDLES = {
    "plain": Handle("plain", length=120.0, y_range=(-20.0, 50.0), goal_y=45.0),   # goal: tip 15 mm above the pad centre
    "collar": Handle("collar", length=300.0, y_range=(-60.0, 60.0), goal_y=0.0,
                     collar_length=10.0, collar_rise=2.0, ramp=3.0),
}


@dataclass(frozen=True)
class Sensor:
    """A pad of rows x cols pixels at `pitch` mm, squeezed `depth` mm into the rod, its
    penetration smoothed by a Gaussian of `sigma` mm. `shading` adds the slope of the
    smoothed surface to its height (GelSlim's contact brightness plus shading)."""

    name: str
    rows: int
    cols: int
    pitch: float
    depth: float
    sigma: float
    shading: bool

    @property
    def size(self) -> tuple[float, float]:
        """(width along u, height along v) of the pad in mm."""
        return self.cols * self.pitch, self.rows * self.pitch

    def pixel_coords(self) -> np.ndarray:
        """Pad coordinates (u, v) of the pixel centres in mm, (rows, cols, 2); row 0 at the top
        (+v, towards the rod's tip when theta = 0), column 0 at -u."""
        u = (np.arange(self.cols) - (self.cols - 1) / 2) * self.pitch
        v = ((self.rows - 1) / 2 - np.arange(self.rows)) * self.pitch
        return np.stack(np.meshgrid(u, v, indexing="xy"), axis=-1)

    def imprint(self, penetration: np.ndarray) -> np.ndarray:
        """Penetration (n, rows, cols) mm -> one finger's image (n, rows, cols) in [0, 1]."""
        sigma = (0.0, self.sigma / self.pitch, self.sigma / self.pitch)
        height = gaussian_filter(penetration, sigma, mode="constant")
        value = height / self.depth
        if self.shading:
            d_v, d_u = np.gradient(height, self.pitch, axis=(1, 2))
            value = 0.5 * value + 0.5 * np.hypot(d_u, d_v) / 0.6
        return np.clip(value, 0.0, 1.0)


SENSORS = {
    "bubbles": Sensor("bubbles", rows=25, cols=20, pitch=2.5, depth=4.0, sigma=4.0, shading=False),
    "gelslim": Sensor("gelslim", rows=20, cols=20, pitch=2.0, depth=1.5, sigma=1.0, shading=True),
}


class RodGrasp(Env):
    name = "rod"
    state_dim = 3
    action_dim = 3
    action_low = -ACTION_HIGH
    action_high = ACTION_HIGH
    state_labels = ("x [mm]", "y [mm] (along the rod)", "theta [rad]")   # the pad's pose on the rod
    error_unit = "mm"
    distinct = np.array([2.0, 2.0, 0.05])      # poses this far apart in one coordinate are different
    scan_step = np.array([0.5, 0.5, 0.01])     # the aliasing scan's grid along each coordinate

    def __init__(self, sensor: str = "bubbles", rod_diameter_mm: float = 20.0, handle: str = "plain"):
        if not isinstance(sensor, str) or sensor not in SENSORS:
            raise ValueError(f"sensor must be one of {list(SENSORS)}, got {sensor!r}")
        if not isinstance(handle, str) or handle not in HANDLES:
            raise ValueError(f"handle must be one of {list(HANDLES)}, got {handle!r}")
        check_real("rod_diameter_mm", rod_diameter_mm, minimum=0.0, strict=True)
        self.sensor, self.handle = SENSORS[sensor], HANDLES[handle]
        if not 2 * self.sensor.depth < rod_diameter_mm < self.handle.length:
            raise ValueError(f"rod_diameter_mm must lie between twice the {sensor} squeeze depth "
                             f"({2 * self.sensor.depth} mm) and the rod's length ({self.handle.length} mm), "
                             f"got {rod_diameter_mm!r}")
        self.rod_diameter_mm = float(rod_diameter_mm)
        self.radius = self.rod_diameter_mm / 2                 # R0, the nominal radius
        self.axis_end = self.handle.length / 2 - self.radius   # the axis segment is (0, +-axis_end)
        self.state_low = np.array([X_RANGE[0], self.handle.y_range[0], THETA_RANGE[0]])
        self.state_high = np.array([X_RANGE[1], self.handle.y_range[1], THETA_RANGE[1]])
        self.obs_shape = (2, self.sensor.rows, self.sensor.cols)
        self.goal_state = np.array([0.0, self.handle.goal_y, 0.0])
        self.pixels = self.sensor.pixel_coords()

    @property
    def settings(self) -> dict:
        return {"sensor": self.sensor.name, "rod_diameter_mm": self.rod_diameter_mm, "handle": self.handle.name}

    @property
    def radius_of_gyration(self) -> float:
        """The rod's radius of gyration about a transverse axis, sqrt(L^2/12 + R^2/4), mm."""
        return float(np.sqrt(self.handle.length ** 2 / 12 + self.radius ** 2 / 4))

    def check_states(self, states, name: str = "states") -> np.ndarray:
        """Validate poses: finite (n, 3) inside the state box."""
        states = as_array(states, name, (None, 3))
        if np.any(states < self.state_low) or np.any(states > self.state_high):
            raise ValueError(f"{name} must lie in the state box [-20, 20] mm x {list(self.handle.y_range)} mm x "
                             f"[-pi/2, pi/2] rad")
        return states

    def sample_states(self, n: int, rng) -> np.ndarray:
        """n poses uniform in the state box, (n, 3) float64."""
        n, rng = sampler(n, rng)
        return rng.uniform(self.state_low, self.state_high, size=(n, 3))

    def goal_states(self, n: int, rng) -> np.ndarray:
        """The rod protocol's goals: n copies of goal_state, (n, 3) float64 (rng unused)."""
        n, _ = sampler(n, rng)
        return np.repeat(self.goal_state[None], n, axis=0)

    def class_candidates(self, states) -> np.ndarray:
        """Each pose (n, 3) and the line through it along the rod at scan_step (0.5 mm), the
        whole y range, (n, G + 1, 3): the imprint shows x and theta (the rod's edges cross the
        pad), so only poses along the axis can share it."""
        states = self.check_states(states)
        low, high, step = self.state_low[1], self.state_high[1], self.scan_step[1]
        line = np.linspace(low, high, int(round((high - low) / step)) + 1)
        out = np.repeat(states[:, None], len(line) + 1, axis=1)
        out[:, 1:, 1] = line
        return out

    def sample_actions_in_bounds(self, states, rng) -> np.ndarray:
        """Per state, an action uniform in the part of the action box that keeps the pose in
        the state box, (n, 3) float64."""
        states, rng = self.check_states(states), as_rng(rng)
        low = np.maximum(self.action_low, self.state_low - states)
        high = np.minimum(self.action_high, self.state_high - states)
        return rng.uniform(low, high)

    def step(self, states, actions) -> np.ndarray:
        """The regrasp s' = clip(s + clip(u, U), S), (n, 3), (n, 3) -> (n, 3) float64."""
        states = self.check_states(states)
        actions = self.applied_actions(actions)
        if len(actions) != len(states):
            raise ValueError(f"actions must have one row per state: got {len(actions)} actions "
                             f"for {len(states)} states")
        return np.clip(states + actions, self.state_low, self.state_high)

    def pad_points(self, states) -> tuple[np.ndarray, np.ndarray]:
        """Rod-frame positions (qx, qy) of the pixel centres, each (n, rows, cols) mm."""
        states = self.check_states(states)
        x, y, theta = (states[:, i, None, None] for i in range(3))
        u, v = self.pixels[..., 0], self.pixels[..., 1]
        c, s = np.cos(theta), np.sin(theta)
        return x + c * u - s * v, y + s * u + c * v

    def depth(self, r2: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """Penetration in mm, max(0, sqrt(R(a)^2 - r^2) - (R0 - delta)), of a pad point at squared
        distance r2 (mm^2) from the rod's axis segment where the rod's radius is `radius` (mm)."""
        chord = np.sqrt(np.maximum(radius ** 2 - r2, 0.0))
        return np.maximum(chord - (self.radius - self.sensor.depth), 0.0)

    def penetration(self, states) -> np.ndarray:
        """How far the rod presses into the pad at each pixel, (n, rows, cols) mm: batched numpy."""
        qx, qy = self.pad_points(states)
        axial = np.clip(qy, -self.axis_end, self.axis_end)
        beyond = qy - axial                                             # along the axis, past its ends
        return self.depth(qx * qx + beyond * beyond, self.handle.radius(axial, self.radius))

    def observe(self, states) -> np.ndarray:
        """Both fingers' imprints, (n, 2, rows, cols) float32 in [0, 1]."""
        right = self.sensor.imprint(self.penetration(states))
        return np.stack([right[:, :, ::-1], right], axis=1).astype(np.float32)

    def pose_error(self, states, goals) -> np.ndarray:
        """SE(2) distance in mm, sqrt(dx^2 + dy^2 + (r_g dtheta)^2), (n,) float64."""
        d = self._difference(states, goals)
        return np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + (self.radius_of_gyration * d[:, 2]) ** 2)

    def pose_score(self, states, goals) -> np.ndarray:
        """The paper's eq. (6) as printed, dx^2 + dy^2 + r_g dtheta^2, (n,) float64."""
        d = self._difference(states, goals)
        return d[:, 0] ** 2 + d[:, 1] ** 2 + self.radius_of_gyration * d[:, 2] ** 2

    def _difference(self, states, goals) -> np.ndarray:
        states, goals = self.check_states(states), self.check_states(goals, "goals")
        if len(goals) != len(states):
            raise ValueError(f"goals must have one row per state: got {len(goals)} for {len(states)}")
        return states - goals

    # pymunk: the scene itself, its drawing, and the reference renderer

    def rod_shapes(self, body: pymunk.Body) -> tuple[pymunk.Segment, pymunk.Poly | None]:
        """The rod's pymunk shapes on `body` (its frame the rod frame): the capsule of the
        nominal radius and the collar's polygon (None for the plain handle)."""
        rod = pymunk.Segment(body, (0.0, -self.axis_end), (0.0, self.axis_end), self.radius)
        outline = self.handle.collar_outline(self.radius)
        return rod, pymunk.Poly(body, outline) if outline else None

    def scene(self, state) -> tuple[pymunk.Space, pymunk.Body, pymunk.Segment]:
        """A pymunk Space with the rod (a static capsule in the rod frame, and its collar, a static
        polygon) and the gripper (a kinematic body at the pad centre carrying the two pads, which
        do not collide) at `state` (3,). Returns (space, gripper, rod)."""
        x, y, theta = self.check_states(np.reshape(as_array(state, "state", (3,)), (1, 3)))[0]
        space = pymunk.Space()
        rod, collar = self.rod_shapes(space.static_body)
        if collar is not None:
            space.add(collar)
        gripper = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        gripper.position, gripper.angle = (x, y), theta
        pads = [pymunk.Poly.create_box(gripper, self.sensor.size) for _ in ("left", "right")]
        for pad in pads:
            pad.filter = pymunk.ShapeFilter(group=1)
            pad.color = (70, 130, 180, 110)          # translucent, for DrawOptions
        space.add(rod, gripper, *pads)
        space.reindex_shapes_for_body(gripper)
        return space, gripper, rod

    def pad_outline(self, state) -> np.ndarray:
        """The corners of the pad at `state` (3,) in the rod frame, (4, 2) mm."""
        _, gripper, _ = self.scene(state)
        return np.array([gripper.local_to_world(v) for v in next(iter(gripper.shapes)).get_vertices()])

    def draw(self, state, ax=None, title: str | None = None, path=None, others=()):
        """The pymunk scene at `state` (x, y, theta) drawn by pymunk's own DrawOptions: the rod
        (static capsule) and the gripper's pads (kinematic), in the rod frame (mm); `path`
        (m, 3) optionally traces the pad centre's earlier poses, and `others` (m, 3) marks other
        pad poses (e.g. those that leave the same imprint): their centres, and the outlines of the
        first and the last; a star marks the goal's pad centre, and a legend names it all."""
        import matplotlib.pyplot as plt
        from matplotlib.patches import Polygon
        ax = plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax
        space, gripper, _ = self.scene(state)
        draw_space(space, ax)
        others = np.asarray(others, dtype=float).reshape(-1, 3)
        if len(others):
            ax.plot(others[:, 0], others[:, 1], ".", c="k", ms=2, label="pad centres with the same imprint")
            for k, other in enumerate(others[[0, -1]]):
                ax.add_patch(Polygon(self.pad_outline(other), fill=False, ec="k", ls=":", lw=0.8,
                                     label=None if k else "their first and last pads"))
        if path is not None:
            path = np.asarray(path)
            ax.plot(path[:, 0], path[:, 1], ".-", c="tab:red", lw=1, ms=3, label="pad centre")
        ax.plot(*self.goal_state[:2], "*", c="tab:green", ms=9, label="goal (pad centre)")
        tip = gripper.local_to_world((0, self.sensor.size[1] / 2))
        ax.annotate("", xy=tip, xytext=gripper.position, arrowprops={"arrowstyle": "->", "color": "tab:blue"})
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), frameon=False)
        ax.set(xlim=(-50, 50), ylim=(self.state_low[1] - 55, self.state_high[1] + 35), aspect="equal", xlabel="x [mm]", ylabel="y [mm] (along the rod)",
               title=title if title is not None else f"pose ({state[0]:.1f} mm, {state[1]:.1f} mm, {state[2]:.2f} rad)")
        return ax

    def reference_penetration(self, states) -> np.ndarray:
        """`penetration` from pymunk: each pixel placed by the gripper body; its distance r to
        the axis from `Segment.point_query` (distance r - R0), its axial position from the query's
        nearest point, and the rod's radius there from a ray across the collar's polygon
        (`Poly.segment_query`), (n, rows, cols) mm. Slow: the test oracle."""
        states = self.check_states(states)
        out = np.empty((len(states), self.sensor.rows, self.sensor.cols))
        if len(states) == 0:
            return out
        space, gripper, rod = self.scene(states[0])
        collar = collar_of(space)
        for k, (x, y, theta) in enumerate(states):
            gripper.position, gripper.angle = (x, y), theta
            space.reindex_shapes_for_body(gripper)
            for i, j in np.ndindex(self.pixels.shape[:2]):
                point = gripper.local_to_world(tuple(self.pixels[i, j]))
                query = rod.point_query(point)
                r, radius = query.distance + self.radius, self.radius
                if collar is not None:
                    axial = float(np.clip(query.point.y, -self.axis_end, self.axis_end))
                    hit = collar.segment_query((-2 * self.radius - 10.0, axial), (0.0, axial))
                    radius = -hit.point.x if hit is not None else self.radius
                out[k, i, j] = self.depth(np.array(r * r), np.array(radius))
        return out


def collar_of(space: pymunk.Space) -> pymunk.Poly | None:
    """The collar in a rod scene: its static polygon, or None on a plain rod."""
    return next((shape for shape in space.static_body.shapes if isinstance(shape, pymunk.Poly)), None)


def draw_space(space: pymunk.Space, ax) -> None:
    """Draw a pymunk Space on matplotlib axes with pymunk's own DrawOptions (pymunk 7.4 marks
    it deprecated; it works, and pymunk is pinned)."""
    import warnings
    import pymunk.matplotlib_util
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "matplotlib_util.DrawOptions is deprecated", DeprecationWarning)
        options = pymunk.matplotlib_util.DrawOptions(ax)
    space.debug_draw(options)


# The reference recipes of this world (tvad_mini.recipes), paper section 5.3: 500 trajectories of
# 10 regrasps on the 20 mm rod to train on, 500 others to test on; the collar's the same.
ROD_DATA = {"train": {"n_traj": 500, "horizon": 10, "seed": 0}, "test": {"n_traj": 500, "horizon": 10, "seed": 1}}
# How the rod's training came to be, measured on the 20 mm rod (LQR from 50 random starts, 20
# steps, mean pose error in mm; each 3000-step run 45-75 s on one core):
# - without rollouts the codebook's chart folds: VAD 19.7 mm (bubbles) whatever the steps (5000),
#   the width (256), the latent size (6) or init_log_var (0); the pose is not an affine function
#   of the latent (R^2 0.01 for x). Prediction on 3-step rollouts ties each trajectory's entries
#   together: VAD 2.2 and 2.7 mm (bubbles, seeds 0 and 1); 6-step rollouts: 43 mm (gelslim).
# - VAD with init_log_var 1: gelslim 22.0 and 1.6 mm (seeds 0 and 2); init_log_var -1: bubbles
#   10.1 and 11.2, gelslim 2.9, 10.2, 9.9 (seeds 0, 1, 3). w_cons 10: gelslim 24.0.
# - Failures are the starts far off in x and theta: the pose runs into the box at y = 50 or
#   -20, where the world stops it and the linear latent model no longer holds.
# - `reproduce rod` with ROD_TRAIN alone (seeds 0, 1, 2; 50 starts from seed 0), 20 mm rod: VAD
#   2.8, 2.6, 5.0 mm (bubbles) and 16.3, 6.6, 64.7 (gelslim): the charts leave out y.
ROD_TRAIN = {"steps": 3000, "lr": 1e-2, "codebook_lr": 0.1, "w_rec": 3.0, "w_cons": 3.0, "batch_size": 256,
             "rollout_steps": 3}
# Issue 32: every model's B columns are fixed to one action step (action_step 1: a unit latent
# move per half-width of the action box); the decoder-only models roll their codebook out from
# each trajectory's start (rollout_codebook) and search the starts (4 rounds of 500 steps before
# the 3000); the encoders get the same 5000 steps. With 50 fresh starts (seed 7), 20 steps,
# training seeds 0, 1, 2, within 5 mm (before: the recipe without these three):
# - plain rod, 20 mm: VAD 100, 100, 88% (bubbles; before 96, 98, 82) and 100, 100, 100%
#   (gelslim; 12, 84, 0); mean error 0.4, 0.4, 2.9 and 0.4, 0.5, 0.3 mm;
# - collar rod: VAD 46, 6, 42% (bubbles; 0, 2, 10) and 48, 56, 44% (gelslim; 28, 50, 26), where
#   the perfect encoder reaches 86 and 70%: the charts put the two blind sides of the collar together.
# The R^2 of y's step-to-step change from the latent's: 0.99-1.00 for AD and VAD (0.00-0.02).
# On the plain rod action_step harms the encoders, whose chart has no y for B's fixed y column
# (R^2 of y 0.01-0.16). The same fresh starts, mean error with it / without it (5000 steps) /
# without it at 3000 steps: E2C bubbles seed 1 62.2 / 0.7 / 0.6 mm, seed 4 68.5 / 2.3 / 1.7 mm,
# gelslim seed 2 64.8 / 0.2 / 0.1 mm, seed 0 60.0 / 56.0 / 49.7 mm; AE bubbles seed 3 38.9 / 1.4,
# seed 4 59.0 / 1.4 mm. The 2000 steps more change nothing. On the collar rod it helps: E2C
# bubbles seed 0 reaches 56% within 5 mm with it, 0% without (28.3 / 37.7 mm).
# 255-646 s per decoder-only model with 2-4 jobs on 2 cores; 195 s per encoder model. The
# results pages (docs/results) give every model, rod and seed.
ROD_STEP = {"action_step": 1.0}
ROD_DECODER_TRAIN = {**ROD_TRAIN, "rollout_codebook": True, "start_search_rounds": 4}
ROD_MODELS = {
    "ae": {"config": ROD_STEP, "train": {"steps": 5000, "lr": 3e-3, "batch_size": 256, "rollout_steps": 3}},
    "e2c": {"config": ROD_STEP, "train": {"steps": 5000, "lr": 3e-3, "batch_size": 256, "w_cons": 0.1,
                                          "rollout_steps": 3}},
    "ad": {"config": ROD_STEP, "train": ROD_DECODER_TRAIN},
    "vad": {"config": {"init_log_var": 1.0, **ROD_STEP}, "train": ROD_DECODER_TRAIN},
}
# On the plain rod each round of the decoder-only models' start search ends aligning the starts
# (align_starts: a least-squares pose graph over matches between distinctive imprints of
# different trajectories). Same fresh starts, seeds 0, 1, 2, VAD: chart R^2 of y 0.75, 0.77, 0.75
# (bubbles; without it 0.58, 0.27, 0.02) and 0.98, 0.98, 0.99 (gelslim; 0.94, 0.14, 0.89), x and
# theta 1.00; 100% within 5 mm everywhere, mean error 0.4-0.9 mm. Not on the collar rod: there y
# stays out of the chart (R^2 0.02-0.06) and control gains on one sensor and loses on the other
# (within 5 mm, R = 0.1 I: 62, 72, 50% with the bubbles, against 46, 6, 42% without it; 52, 16,
# 60% with the gelslim, against 48, 56, 44%).
ROD_PLAIN_MODELS = {**ROD_MODELS, **{kind: {**ROD_MODELS[kind], "train": {**ROD_DECODER_TRAIN, "align_starts": True}}
                                     for kind in ("ad", "vad")}}
# On the collar rod the decoder-only models place their starts again after the steps, by the
# matches whose decoder tangents agree along each action dimension (models.start_search.
# tangent_align), and run the steps again: three rounds of it (tangent_rounds). One round,
# `python benchmarks/bench_chart.py rod_collar_<sensor> vad '{"tangent_rounds": 1}' --seed S
# --bounds 100` (100 fresh starts, seed 11, within 5 mm, the library's tracker / with walls,
# seeds 0, 1, 2): bubbles 69 / 98, 58 / 58, 68 / 88% (without it 51 / 52, 25 / 26, 56 / 67%; the
# perfect encoder 91%), gelslim 70 / 95, 78 / 92, 78 / 96% (62 / 74, 64 / 75, 58 / 59%; 73%).
# With one round the bubbles' seeds 1 and 2 keep the goal's region in copies along y, and their
# VAD stays at or below the perfect encoder. Each round places the starts by the tangents of a
# decoder that has learned the last placement; three rounds were chosen on those two seeds by
# running a second and a third round on from their one-round models (issue 32's notes). 3000
# steps a round, about 100 s with 2 jobs; the whole recipe about 460 s a model with 2 jobs. The
# results page (reproduce aliasing-cost) gives the recipe's models, trained from scratch, and
# `python benchmarks/bench_goal.py rod_collar_bubbles --seed S` how far apart they hold the goal.
ROD_COLLAR_MODELS = {**ROD_MODELS, **{kind: {**ROD_MODELS[kind], "train": {**ROD_DECODER_TRAIN, "tangent_rounds": 3}}
                                      for kind in ("ad", "vad")}}
# VAD trained freely, as the rod recipe trained it before issue 32 (every codebook entry and B
# free): lesson 08's chart before action_step, rollout_codebook and the start search, on the
# collar rod with the gelslim. One kind only, since the shipped models must stay under 20 MB; no
# results page measures it.
ROD_FREE_MODELS = {"vad": {"config": {"init_log_var": 1.0}, "train": ROD_TRAIN}}
RECIPES = {
    **{f"rod_{sensor}": {"world": {"name": "rod", "settings": {"sensor": sensor, "rod_diameter_mm": 20.0,
                                                               "handle": "plain"}},
                         "data": {**ROD_DATA, "policy": "in_bounds"}, "models": ROD_PLAIN_MODELS}
       for sensor in SENSORS},
    **{f"rod_collar_{sensor}": {"world": {"name": "rod", "settings": {"sensor": sensor, "rod_diameter_mm": 20.0,
                                                                      "handle": "collar"}},
                                "data": {**ROD_DATA, "policy": "in_bounds"}, "models": ROD_COLLAR_MODELS}
       for sensor in SENSORS},
}
RECIPES["rod_collar_gelslim_free"] = {**RECIPES["rod_collar_gelslim"], "models": ROD_FREE_MODELS}
WORLD = RodGrasp
