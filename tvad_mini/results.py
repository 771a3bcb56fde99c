"""Measured numbers, typed: what one method measured on each training seed, and their statistics.

A `Measured` holds, per training seed (None for a reference that trains nothing), per metric
the values of that seed's trials (n,), or its one number (1,). A metric is a name ("lqr") or
a name and a parameter (("pose", 20.0)), never a string to parse. Every table cell is one of
its summaries; `public` writes it all as JSON.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import statistics

@dataclass(frozen=True)
class Summary:
    """A metric over the training seeds: median, mean, min and max of the seeds' numbers, and
    the bootstrap 95% interval of the mean (low, high) over seeds and trials."""

    median: float
    mean: float
    min: float
    max: float
    low: float
    high: float


NOT_A_NUMBER = Summary(*[float("nan")] * 6)


@dataclass(frozen=True)
class Measured:
    """One method's measurements: by_seed {seed: {metric: values (n,) or (1,)}}."""

    by_seed: dict

    @classmethod
    def of(cls, rows: dict) -> "Measured":
        """{seed: {metric: a number or per-trial values}} -> Measured (values as float arrays)."""
        return cls({seed: {metric: np.atleast_1d(np.asarray(value, float)) for metric, value in row.items()}
                    for seed, row in rows.items()})

    @property
    def seeds(self) -> list:
        return list(self.by_seed)

    def values(self, metric, per_seed=None) -> np.ndarray:
        """(S, n): each seed's values of `metric`; with `per_seed` (values (n,) -> a number, e.g.
        np.std) that one number per seed, (S, 1)."""
        rows = [row[metric] for row in self.by_seed.values()]
        return np.array([[per_seed(v)] for v in rows] if per_seed else rows, dtype=float)

    def summary(self, metric, per_seed=None) -> Summary:
        """statistics.summary of values(metric, per_seed): NaN throughout where a value is NaN."""
        values = self.values(metric, per_seed)
        return Summary(**statistics.summary(values)) if np.isfinite(values).all() else NOT_A_NUMBER


def by_method(keys: list, rows: list) -> dict:
    """The rows of jobs keyed (group, method, seed) as {group: {method: Measured}}, in order."""
    grouped = {}
    for (group, method, seed), row in zip(keys, rows):
        grouped.setdefault(group, {}).setdefault(method, {})[seed] = row
    return {group: {method: Measured.of(runs) for method, runs in methods.items()} for group, methods in grouped.items()}


def contrasts(methods: dict, metrics, reference: str = "vad") -> dict:
    """{metric: {method: statistics.difference(reference, method)}} for the methods {method:
    Measured} other than `reference` ({} when it is not among them)."""
    if reference not in methods:
        return {}
    return {metric: {method: statistics.difference(methods[reference].values(metric), measured.values(metric))
                     for method, measured in methods.items() if method != reference} for metric in metrics}


def label(metric) -> str:
    """A metric as JSON names it: "lqr", ("pose", 20.0) -> "pose 20"."""
    if isinstance(metric, tuple):
        return " ".join(f"{part:g}" if isinstance(part, float) else str(part) for part in metric)
    return str(metric)


def public(value):
    """`value` as JSON can hold it: a Measured as its values per seed and the summary of every
    metric, dataclasses as dicts, metrics as labels, arrays as lists; keys that start with "_"
    (models, arrays for figures) left out."""
    if isinstance(value, Measured):
        metrics = list(next(iter(value.by_seed.values())))
        return {"per_seed": {str(seed): {label(m): v.tolist() for m, v in row.items()} for seed, row in value.by_seed.items()},
                "summary": {label(m): dataclasses.asdict(value.summary(m)) for m in metrics}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return public(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {label(k): public(v) for k, v in value.items() if not label(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [public(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value.item() if isinstance(value, np.generic) else value
