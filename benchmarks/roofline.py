"""The machine's ceilings: peak FLOP/s derived from lscpu, memory bandwidth measured.

Peak = cores x SIMD lanes x 2 (an FMA is two FLOPs) x FMA units per core x clock. Lanes come
from the widest vector flag in ``lscpu`` (avx512f: 512 bits; avx2: 256); the clock is
``CPU max MHz`` when lscpu shows it, else the BogoMIPS / 2 of a KVM guest (the TSC rate); the
number of FMA units per core (2 on server cores with AMX / AVX512-FP16, which this one has) is
an assumption, stated in the output.
"""

from __future__ import annotations

import os
import time

import numpy as np


def peak_flops(info: dict) -> dict:
    flags = info.get("Flags", "").split()
    bits = 512 if "avx512f" in flags else 256 if "avx2" in flags else 128
    fma_units = 2 if ("amx_tile" in flags or "avx512_fp16" in flags) else 1
    if info.get("CPU max MHz"):
        ghz, clock_from = float(info["CPU max MHz"]) / 1e3, "lscpu CPU max MHz"
    else:
        ghz, clock_from = float(info.get("BogoMIPS", 4000.0)) / 2e3, "BogoMIPS / 2 (TSC)"
    cores = int(info.get("CPU(s)", os.cpu_count() or 1)) // int(
        info.get("Thread(s) per core", 1) or 1)
    out = {"cores": cores, "simd_bits": bits, "fma_units_per_core": fma_units,
           "clock_ghz": ghz, "clock_from": clock_from}
    for name, width in (("float32", 32), ("float64", 64)):
        lanes = bits // width
        out[f"peak_gflops_{name}"] = cores * lanes * 2 * fma_units * ghz
    out["formula"] = "cores x (simd_bits / dtype bits) x 2 (FMA) x fma_units x GHz"
    return out


def stream_bandwidth(n: int = 1 << 25, repeats: int = 5) -> float:
    """Single-threaded NumPy triad ``a = b + s * c`` on 3 x 128 MiB float32: bytes/s (best).

    NumPy runs it on one core: the figure is the bandwidth one core can draw.
    """
    b = np.ones(n, np.float32)
    c = np.ones(n, np.float32)
    a = np.empty_like(b)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.multiply(c, np.float32(3.0), out=a)
        np.add(a, b, out=a)
        best = min(best, time.perf_counter() - t0)
    return 4 * n * 4 / best  # read c, write a, read a + b, write a
