"""The interface every world shares."""
from __future__ import annotations

import numpy as np

from ..arrays import as_array
from ..settings import check_count


def as_rng(rng, name: str = "rng") -> np.random.Generator:
    """Accept a numpy Generator or an integer seed >= 0 (ValueError naming `name` otherwise)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise ValueError(f"{name} must be a numpy Generator or an integer seed >= 0, got {rng!r}")


def sampler(n, rng) -> tuple[int, np.random.Generator]:
    """Validate the arguments of a sample_* method: a count n >= 0 and a Generator or seed."""
    check_count("n", n, minimum=0)
    return int(n), as_rng(rng)


class Env:
    """A batched world: every method takes and returns arrays with a leading batch axis n.

    Everything a protocol, an analysis or a widget may use of a world is declared here, and
    every world sets or implements all of it: `name`, `state_dim`, `action_dim`, `obs_shape`,
    the action box `action_low`/`action_high` and the state box `state_low`/`state_high`
    (each (dim,)), `state_labels` (each coordinate's name and unit, for plots), `error_unit`
    (the unit of `pose_error`), the aliasing
    scales `distinct` and `scan_step` (each (state_dim,): two
    states this far apart in one coordinate are different; the aliasing scan's grid), and
    `check_states`, `sample_states`, `sample_actions_in_bounds`, `observe`, `step`,
    `pose_error`, `goal_states` (the goals of the world's control protocol), `goal_state` (one
    such goal, (state_dim,): the rod's and cartpole's only one), `class_candidates`
    (the states an observation's class is looked up among) and `draw` (the scene at a state, on
    matplotlib axes). `settings` holds the keyword arguments the world
    was made with (make_env(name, **settings) makes it again). Every world inherits
    `sample_actions`, `applied_actions` (the action box) and `executed_actions` (the move
    `step` carried out, which the state box may cut short).
    """

    name: str
    state_dim: int
    action_dim: int
    obs_shape: tuple[int, ...]
    action_low: np.ndarray
    action_high: np.ndarray
    state_low: np.ndarray
    state_high: np.ndarray
    state_labels: tuple[str, ...]
    error_unit: str
    distinct: np.ndarray
    scan_step: np.ndarray
    goal_state: np.ndarray
    discrete: bool = False

    @property
    def settings(self) -> dict:
        """The world's own options, as make_env takes them."""
        return {}

    def all_states(self) -> np.ndarray:
        """Every state of a discrete world, (n_states, state_dim)."""
        raise NotImplementedError(f"{self.name} is continuous: it has no finite list of states")

    def check_states(self, states, name: str = "states") -> np.ndarray:
        """`states` validated: (n, state_dim) inside the state box; ValueError naming `name`."""
        raise NotImplementedError

    def sample_states(self, n: int, rng) -> np.ndarray:
        """n states drawn uniformly, (n, state_dim)."""
        raise NotImplementedError

    def goal_states(self, n: int, rng) -> np.ndarray:
        """n goals of the world's control protocol, (n, state_dim)."""
        raise NotImplementedError

    def class_candidates(self, states) -> np.ndarray:
        """For each state (n, state_dim), the states whose observations are compared with its own
        to find its class (every state whose observation is alike), (n, m, state_dim): every state
        of a discrete world; for a continuous one, a reference set dense enough that the class
        stops changing. The state itself is among them."""
        if not self.discrete:
            raise NotImplementedError(f"{self.name} declares no reference set for observation classes")
        states = self.check_states(states)
        return np.broadcast_to(self.all_states()[None], (len(states), *self.all_states().shape))

    def draw(self, state, ax=None, **options):
        """The scene at `state` (state_dim,) on matplotlib axes `ax` (new ones if None); returns ax."""
        raise NotImplementedError

    def sample_actions(self, n: int, rng) -> np.ndarray:
        """n actions drawn uniformly from the action box, (n, action_dim)."""
        n, rng = sampler(n, rng)
        return rng.uniform(self.action_low, self.action_high, size=(n, self.action_dim))

    def sample_actions_in_bounds(self, states, rng) -> np.ndarray:
        """One action per state (n, state_dim) drawn uniformly among those of the box that keep
        the state inside its bounds, so that no step is clipped, (n, action_dim)."""
        raise NotImplementedError

    def observe(self, states) -> np.ndarray:
        """(n, state_dim) -> (n, *obs_shape) float32."""
        raise NotImplementedError

    def step(self, states, actions) -> np.ndarray:
        """(n, state_dim), (n, action_dim) -> next states (n, state_dim)."""
        raise NotImplementedError

    def pose_error(self, states, goals) -> np.ndarray:
        """(n, state_dim), (n, state_dim) -> (n,)."""
        raise NotImplementedError

    def applied_actions(self, actions) -> np.ndarray:
        """The actions `step` carries out: validated and clipped to the action box, (n, action_dim)."""
        actions = as_array(actions, "actions", (None, self.action_dim))
        return np.clip(actions, self.action_low, self.action_high)

    def executed_actions(self, states, actions) -> np.ndarray:
        """The moves `step` carries out from `states` (n, state_dim), (n, action_dim) ->
        (n, action_dim) float64: in every world an action is the state's change (the rod's and
        the cartpole's regrasp, the block's move), so this is step(states, actions) - states, the
        applied action cut short where the state box stops it. A robot knows how far it moved;
        where that is less than it asked, it stands at the end of its range."""
        return self.step(states, actions) - np.asarray(states, dtype=np.float64)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(state_dim={self.state_dim}, action_dim={self.action_dim}, "
                f"obs_shape={self.obs_shape})")
