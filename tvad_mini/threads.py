"""Pick torch's thread count by measurement: tiny models often run far faster on 1 thread.

`use_fastest_threads()` times a few forward/backward passes of a small decoder-sized MLP
at 1 thread and at torch's default and keeps the faster setting. Results differ in the last
bits between thread counts, so the choice is measured once per machine and kept in the cache
folder: every later process on the machine computes with the same count, and the same seed
gives the same numbers. It also
flushes denormal floats to zero (torch.set_flush_denormal): as training converges, tiny
gradients and Adam moments become denormal and each CPU op on them gets slow; measured on
2 cores, an AD training step went from 8 ms to 16-18 ms after 400 steps without it, and
stayed at 8 ms with it (values below ~1e-38 become 0, nothing else changes).
"""
from __future__ import annotations

import functools
import json
import time

import torch

from .cache import cache_dir, write_json_atomically
from .models.decoder import mlp


@torch.enable_grad()
def time_passes(n_threads: int, repeats: int = 10, batch: int = 256) -> float:
    """Median seconds of one forward/backward pass of a 2-128-128-96 MLP at n_threads."""
    torch.set_num_threads(n_threads)
    with torch.random.fork_rng():
        torch.manual_seed(0)
        net, z = mlp([2, 128, 128, 96]), torch.randn(batch, 2)
    times = []
    for _ in range(repeats + 2):   # the first two warm up
        start = time.perf_counter()
        net(z).square().mean().backward()
        times.append(time.perf_counter() - start)
    return sorted(times[2:])[repeats // 2]


@functools.cache
def fastest_num_threads() -> int:
    """The faster of 1 thread and torch's default thread count: read from
    cache_dir()/threads.json when it was measured on this machine already, else measured and
    written there."""
    default = torch.get_num_threads()
    if default == 1:
        return 1
    path = cache_dir() / "threads.json"
    key = f"torch {torch.__version__}, default {default} threads"
    try:
        known = json.loads(path.read_text())
    except (OSError, ValueError):
        known = {}
    if not isinstance(known, dict):
        known = {}
    if known.get(key) not in (1, default):
        timings = {1: time_passes(1), default: time_passes(default)}
        known[key] = min(timings, key=timings.get)
        write_json_atomically(path, known)
    return known[key]


def use_fastest_threads() -> int:
    """Flush denormals, then set torch to the measured fastest thread count; returns the count.

    The flush flag is per CPU thread and torch's worker threads copy it when they start, so
    it is set before the measurement starts them (torch ops run earlier in the process may
    have started workers without it)."""
    torch.set_flush_denormal(True)
    n = fastest_num_threads()
    torch.set_num_threads(n)
    return n
