"""torch's process-wide settings, applied once, when tvad_mini first loads torch.

1 thread (or $TVAD_THREADS): these small models run slower on 2 threads as soon as anything
else (a browser, a second kernel) uses a core. Denormal floats flushed to zero: tiny Adam
moments late in training otherwise make each CPU op several times slower. arrays.py, the
bottom module of every part of tvad_mini that uses torch, imports this module; no library
function changes either setting afterwards.

The float kernels: MKL and torch's own kernels pick their code path by CPU, and training
amplifies last-bit differences, so two laptops train different models from the same seed. On
an x86 CPU with AVX-512, both are pinned to their AVX2 code paths (MKL_CBWR=AVX2,
ATEN_CPU_CAPABILITY=avx2), which AVX2-only CPUs use anyway: measured on one AVX2 CPU, the
pins leave its models unchanged. Set either variable yourself (before torch loads) to
override; other CPUs (ARM, no AVX-512) are left as they are.
"""
import os
from pathlib import Path


def torch_threads() -> int:
    """The thread count: $TVAD_THREADS if set (a whole number >= 1), else 1."""
    value = os.environ.get("TVAD_THREADS", "1")
    if not value.isdigit() or int(value) < 1:
        raise ValueError(f"TVAD_THREADS must be a whole number >= 1, got {value!r}")
    return int(value)


def kernel_pins(cpu_flags: set[str]) -> dict[str, str]:
    """The environment that pins MKL's and torch's kernels to AVX2 on a CPU with these flags
    (/proc/cpuinfo's): {} unless it has AVX-512 (avx512f) and AVX2."""
    return {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2"} if {"avx512f", "avx2"} <= cpu_flags else {}


def cpu_flags(cpuinfo: Path = Path("/proc/cpuinfo")) -> set[str]:
    """The CPU's feature flags from /proc/cpuinfo (Linux), or none where it cannot be read."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("flags"):
                return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


for _name, _value in kernel_pins(cpu_flags()).items():
    os.environ.setdefault(_name, _value)      # before torch loads; a value the user set wins

import torch  # noqa: E402

torch.set_flush_denormal(True)   # first: torch's worker threads copy the flag when they start
torch.set_num_threads(torch_threads())
