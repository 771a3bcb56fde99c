"""Latent-space analyses of paper appendix B.1: topology (Fig. B.4), noise sensitivity of the
inference search (Table 5) and embedding cost, encoder against search (Table 4); and what a
chart carries of each state coordinate (chart_measure). Plain functions on arrays;
`tvad_mini.tables` formats their results."""
from .chart import affine_r2, chart_measure, chart_metrics, shown
from .cost import BATCH_CANDIDATES, TABLE4_SEARCH, embedding_cost, median_time
from .latents import dispersion, distinct_states, training_latents, training_states
from .noise import NOISE_LEVELS, noise_sensitivity
from .topology import (duplicate_spread, latent_step_jump, latent_topology, neighbour_preservation,
                       trustworthiness)

__all__ = ["BATCH_CANDIDATES", "affine_r2", "chart_measure", "chart_metrics", "shown", "NOISE_LEVELS", "TABLE4_SEARCH", "dispersion", "distinct_states", "duplicate_spread",
           "embedding_cost", "latent_step_jump", "latent_topology", "median_time", "neighbour_preservation",
           "noise_sensitivity", "training_latents", "training_states", "trustworthiness"]
