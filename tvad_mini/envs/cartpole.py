"""The tactile cartpole (paper section 5.4, Fig. 1): a gripper holds, by friction, the rod of
the rod world, whose lower end is hinged to a cart on a rail; moving the cart perturbs the grasp.

Units mm, kg, s; the plane is the pad plane, vertical, gravity -9810 mm/s^2 (1 N = 1000 kg mm/s^2).
The scene is a pymunk Space: a cart (0.5 kg, no rotation) on a GrooveJoint along the rail,
pulled by a kinematic driver through a PivotJoint of at most 200 N; the pole (the rod world's
capsule, 30 g), hinged at its lower cap centre to the top of the cart; the gripper, a kinematic
body at the pad centre carrying the pads. The grasp is friction: a PivotJoint at the pad centre
of at most mu 2 N = 5 N and a GearJoint of at most 75 N mm, both with max_bias 0, so that
whatever slips stays slipped.

The sensors see the rod world's state s = (x, y, theta): the gripper's position in the pole's
frame and the wrapped difference of their angles, with the rod world's imprint. One step
(`CartpoleTrial`): the cart is moved by dc ~ U(-25, 25) mm (0.4 s, (1 - cos)/2 profile, 0.1 s
settling, the gripper still); the imprint is observed; the low level regrasps to
s' = clip(s + clip(u)); the high level, from proprioception only, assumes s = the goal and turns
the gripper about the hinge that this implies by minus the pole angle it implies (0.3 s, then
0.1 s settling). A trial starts with the cart at 0, the pole upright and s = the goal
(0, 40, 0) mm, mm, rad (the rod world's goal is 5 mm higher, too near the state box's y = 50 mm
for the upward slip of a perturbation); with handle="collar" the pole is the 300 mm rod with a
collar and the goal (0, 0, 0), the collar centred in the hand. The trial fails when the rod
slips out of hand (s leaves the state box, or the pads no longer touch the rod) or drops
(|pole angle| > pi/4, or the pole touches the ground).
"""
from __future__ import annotations

import numpy as np
import pymunk

from ..arrays import as_array
from ..settings import check_real
from .base import as_rng
from .rod import RodGrasp, draw_space

NEWTON = 1000.0                         # kg mm / s^2
GRAVITY = -9810.0                       # mm / s^2
DT = 0.004                              # s, one physics substep
CART_KG, POLE_KG = 0.5, 0.03
CART_SIZE = (60.0, 30.0)                # mm; the cart's centre runs along the rail at RAIL_Y
RAIL_Y, RAIL_HALF_LENGTH = 15.0, 300.0
HINGE_HEIGHT = RAIL_Y + CART_SIZE[1] / 2  # mm: the pole's lower cap centre, on top of the cart at rest
GROUND_RADIUS = 1.0                     # mm: the ground is a segment this thick around y = 0
DRIVE_FORCE = 200 * NEWTON
FRICTION, SQUEEZE = 0.5, 5 * NEWTON     # mu, and the normal force of each pad
GRASP_FORCE = FRICTION * 2 * SQUEEZE    # 5 N
GRASP_TORQUE = 75 * NEWTON              # N mm: mu 2 N times a torsional friction radius of 15 mm
PERTURB_MM = 25.0                       # dc ~ U(-PERTURB_MM, PERTURB_MM)
PERTURB_S, TURN_S, SETTLE_S = 0.4, 0.3, 0.1
MAX_ANGLE = np.pi / 4                   # rad: a pole tilted further has dropped
POLE, GROUND = 1, 2                     # collision types
GOAL_STATE = np.array([0.0, 40.0, 0.0])  # plain handle: 5 mm below the rod world's goal, room for the slip along the rod

SLIP, DROP = "slip", "drop"             # why a trial ends (or None while it goes on)


def wrap(angle: float) -> float:
    """An angle in rad wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def relative_pose(gripper: pymunk.Body, pole: pymunk.Body) -> np.ndarray:
    """The rod world's state (3,): the gripper's position in the pole's frame (mm) and the
    wrapped difference of their angles (rad)."""
    x, y = pole.world_to_local(gripper.position)
    return np.array([x, y, wrap(gripper.angle - pole.angle)])


class TactileCartpole(RodGrasp):
    """The tactile cartpole seen through the rod world's sensor: a rod world (states, actions,
    imprints, pose errors, aliasing scales) whose goal is GOAL_STATE, and whose `trial(seed)`
    builds one physics trial. Its `step` is the rod world's, the low level's regrasp; a whole
    cartpole step is a CartpoleTrial's perturb, regrasp and turn."""

    name = "cartpole"

    def __init__(self, sensor: str = "bubbles", rod_diameter_mm: float = 20.0, handle: str = "plain"):
        super().__init__(sensor, rod_diameter_mm, handle)
        if self.radius >= HINGE_HEIGHT - GROUND_RADIUS:
            raise ValueError(f"rod_diameter_mm must be below {2 * (HINGE_HEIGHT - GROUND_RADIUS):g} for the cartpole: "
                             f"the pole is hinged {HINGE_HEIGHT:g} mm above the ground at its lower cap's centre, so a "
                             f"thicker one rests in the ground; got {rod_diameter_mm!r}")
        if self.handle.name == "plain":
            self.goal_state = GOAL_STATE.copy()

    def touches(self, states) -> np.ndarray:
        """Whether the rod presses into the pads at all at each pose (n,) bool."""
        states = self.check_states(states)
        depth = self.penetration(states)                                  # (n, rows, cols)
        return depth.max(axis=(1, 2), initial=0.0) > 0

    def trial(self, seed) -> CartpoleTrial:
        """One trial's physics, cart at 0, pole upright, held at the goal pose; `seed` (an int
        >= 0 or a numpy Generator) draws its perturbations."""
        return CartpoleTrial(self, as_rng(seed, "seed"))

    def draw(self, state=None, ax=None, cart: float = 0.0, tilt: float = 0.0, title: str | None = None):
        """The cartpole's pymunk scene (world frame, mm): the cart on its rail at `cart` mm, the
        pole tilted by `tilt` rad, the gripper's pads at the relative pose `state` (default the
        goal)."""
        import matplotlib.pyplot as plt
        ax = plt.subplots(figsize=(3.2, 3.2))[1] if ax is None else ax
        trial = self.trial(0)
        trial.place(cart, tilt, self.goal_state if state is None else state)
        draw_space(trial.space, ax)
        top = max(190.0, HINGE_HEIGHT + self.goal_state[1] + self.axis_end + 60)
        ax.set(xlim=(cart - 110, cart + 110), ylim=(-10, top), aspect="equal", xlabel="x [mm]", ylabel="height [mm]",
               title=title if title is not None else f"cart {cart:.1f} mm, pole {tilt:+.3f} rad")
        return ax


class CartpoleTrial:
    """One trial: its pymunk Space and the random perturbations of its cart.

    `perturb()`, `regrasp(state)` and `turn()` are the three phases of a step; `pose` is the
    relative pose s (3,), `pole_angle` the pole's angle from upright (rad), `failure()` why the
    trial has ended (SLIP, DROP) or None.
    """

    def __init__(self, world: TactileCartpole, rng: np.random.Generator):
        self.world, self.rng = world, rng
        rod = world
        self.space = space = pymunk.Space()
        space.gravity = (0.0, GRAVITY)
        ground = pymunk.Segment(space.static_body, (-2 * RAIL_HALF_LENGTH, 0.0), (2 * RAIL_HALF_LENGTH, 0.0), GROUND_RADIUS)
        ground.collision_type = GROUND

        self.driver = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.driver.position = (0.0, RAIL_Y)
        self.cart = pymunk.Body(CART_KG, float("inf"))
        self.cart.position = (0.0, RAIL_Y)
        cart_box = pymunk.Poly.create_box(self.cart, CART_SIZE)
        cart_box.sensor = True                      # drawn, never in contact
        rail = pymunk.GrooveJoint(space.static_body, self.cart, (-RAIL_HALF_LENGTH, RAIL_Y),
                                  (RAIL_HALF_LENGTH, RAIL_Y), (0.0, 0.0))
        drive = pymunk.PivotJoint(self.driver, self.cart, (0.0, 0.0), (0.0, 0.0))
        drive.max_force = DRIVE_FORCE

        self.hinge_height = HINGE_HEIGHT
        self.pole = pymunk.Body()
        self.pole.position = (0.0, self.hinge_height + rod.axis_end)
        capsule, collar = rod.rod_shapes(self.pole)
        capsule.mass, capsule.collision_type = POLE_KG, POLE
        capsule.filter = cart_box.filter = pymunk.ShapeFilter(group=1)
        collars = [] if collar is None else [collar]
        for shape in collars:
            shape.sensor, shape.filter = True, capsule.filter    # drawn; the capsule carries the mass
        hinge = pymunk.PivotJoint(self.cart, self.pole, (0.0, self.hinge_height))

        self.gripper = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        pads = [pymunk.Poly.create_box(self.gripper, rod.sensor.size) for _ in ("left", "right")]
        for pad in pads:
            pad.sensor = True
            pad.color = (70, 130, 180, 110)         # translucent, for DrawOptions
        space.add(ground, self.driver, self.cart, cart_box, rail, drive, self.pole, capsule, *collars, hinge,
                  self.gripper, *pads)
        self.on_ground = False
        space.on_collision(POLE, GROUND, begin=self._touch_ground)
        self.grasp: tuple[pymunk.Constraint, ...] = ()
        self.regrasp(world.goal_state)

    def _touch_ground(self, arbiter, space, data) -> None:
        self.on_ground = True

    @property
    def pose(self) -> np.ndarray:
        """The relative pose s = (x mm, y mm, theta rad) that the sensors see, (3,)."""
        return relative_pose(self.gripper, self.pole)

    @property
    def pole_angle(self) -> float:
        """The pole's angle from upright, rad (positive: tilted to -x)."""
        return wrap(self.pole.angle)

    @property
    def cart_position(self) -> float:
        """The cart's position along the rail, mm."""
        return float(self.cart.position.x)

    def failure(self) -> str | None:
        """SLIP if s left the state box or the pads no longer touch the rod, DROP if the pole
        tilts past pi/4 or touched the ground, else None."""
        pose = self.pose
        if (np.any(pose < self.world.state_low) or np.any(pose > self.world.state_high)
                or not self.world.touches(pose[None])[0]):
            return SLIP
        if abs(self.pole_angle) > MAX_ANGLE or self.on_ground:
            return DROP
        return None

    def run(self, seconds: float, driver_velocities=None, gripper_velocities=None, spin: float = 0.0) -> None:
        """Step the physics for `seconds` at DT. Optionally, per substep, the driver's velocity
        and the gripper's velocity (sequences of (vx, vy) in mm/s, one per substep), and the
        gripper's angular velocity `spin` (rad/s); otherwise both hold still."""
        driver, gripper, step = self.driver, self.gripper, self.space.step
        driver.velocity, gripper.velocity, gripper.angular_velocity = (0.0, 0.0), (0.0, 0.0), spin
        for k in range(int(round(seconds / DT))):
            if driver_velocities is not None:
                driver.velocity = driver_velocities[k]
            if gripper_velocities is not None:
                gripper.velocity = gripper_velocities[k]
            step(DT)
        gripper.angular_velocity = 0.0

    def saturation(self, seconds: float, driver_velocities=None) -> np.ndarray:
        """Run the physics as run(seconds, driver_velocities) does and count, per grasp joint
        (slide, twist), the substeps in which it sat at its force limit: (2,) int."""
        counts = np.zeros(2, int)
        for k in range(int(round(seconds / DT))):
            self.run(DT, None if driver_velocities is None else driver_velocities[k:k + 1])
            counts += [joint.impulse / DT >= 0.999 * joint.max_force for joint in self.grasp]
        return counts

    @staticmethod
    def midpoints(seconds: float) -> np.ndarray:
        """The times (s) of the substeps' midpoints over `seconds`."""
        return (np.arange(int(round(seconds / DT))) + 0.5) * DT

    def perturb(self) -> float:
        """Move the cart by dc ~ U(-25, 25) mm over 0.4 s ((1 - cos)/2 profile), then settle
        0.1 s, the gripper holding still. Returns dc (mm)."""
        dc = float(self.rng.uniform(-PERTURB_MM, PERTURB_MM))
        speed = np.pi * dc / (2 * PERTURB_S) * np.sin(np.pi * self.midpoints(PERTURB_S) / PERTURB_S)
        self.run(PERTURB_S, driver_velocities=[(v, 0.0) for v in speed.tolist()])
        self.run(SETTLE_S)
        return dc

    def regrasp(self, state) -> None:
        """Let go, put the pad centre at the relative pose `state` (3,) on the pole, and grasp
        again: the friction joints are removed and made anew around the new pose."""
        x, y, theta = as_array(state, "state", (3,))
        self.space.remove(*self.grasp)
        self.gripper.position = self.pole.local_to_world((x, y))
        self.gripper.angle = self.pole.angle + theta
        self.space.reindex_shapes_for_body(self.gripper)
        slide = pymunk.PivotJoint(self.gripper, self.pole, (0.0, 0.0), (x, y))
        twist = pymunk.GearJoint(self.gripper, self.pole, self.pole.angle - self.gripper.angle, 1.0)
        for joint, limit in ((slide, GRASP_FORCE), (twist, GRASP_TORQUE)):
            joint.max_force, joint.max_bias = limit, 0.0
        self.grasp = (slide, twist)
        self.space.add(*self.grasp)

    def place(self, cart: float, tilt: float, state) -> None:
        """Put the bodies where a recorded step had them, for drawing: the cart at `cart` mm,
        the pole at `tilt` rad about its hinge, the pad centre at the relative pose `state` (3,)."""
        check_real("cart", cart)
        check_real("tilt", tilt)
        self.cart.position = self.driver.position = (float(cart), RAIL_Y)
        self.pole.angle = float(tilt)
        self.pole.position = pymunk.Vec2d(cart, self.hinge_height) + pymunk.Vec2d(0.0, self.world.axis_end).rotated(tilt)
        for body in (self.cart, self.pole):
            self.space.reindex_shapes_for_body(body)
        self.regrasp(state)

    def turn(self) -> float:
        """The high level, from proprioception only: assume s = the goal, so the pole is at
        phi = gripper angle - goal theta and hinged where the goal pose puts its lower cap
        centre; turn the gripper about that hinge by -phi over 0.3 s, then settle 0.1 s.
        Returns the estimated phi (rad)."""
        gx, gy, gtheta = self.world.goal_state
        phi = wrap(self.gripper.angle - gtheta)
        hinge = self.gripper.position - pymunk.Vec2d(gx, gy + self.world.axis_end).rotated(phi)
        omega = -phi / TURN_S
        arm = np.array(self.gripper.position - hinge)
        angles = omega * self.midpoints(TURN_S)        # the arm's turn at each substep's midpoint
        c, s = np.cos(angles), np.sin(angles)
        x, y = c * arm[0] - s * arm[1], s * arm[0] + c * arm[1]
        self.run(TURN_S, gripper_velocities=list(zip((-omega * y).tolist(), (omega * x).tolist())), spin=omega)
        self.run(SETTLE_S)
        return phi


WORLD = TactileCartpole
