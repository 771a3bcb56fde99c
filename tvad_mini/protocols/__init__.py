"""Each world's protocol: how its trials start, what its controllers do and how long they run,
one module per world, each taking a world and returning tvad_mini.trials.Trials."""
from . import cartpole, moving_block, rod

__all__ = ["cartpole", "moving_block", "rod"]
