"""Shared helpers: device setup before JAX starts, timing, the benchmark inputs."""

from __future__ import annotations

import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]


def extract_revision(rev: str, dest: Path) -> Path:
    """The package ``swarm_jax`` of git revision ``rev`` written under ``dest`` (``git
    archive``; its configs included), for a benchmark that runs it beside the working tree
    (``PYTHONPATH=dest``). Exits naming ``rev`` when git cannot give it. Returns ``dest``."""
    r = subprocess.run(["git", "archive", rev, "swarm_jax"], cwd=ROOT, capture_output=True)
    if r.returncode:
        sys.exit(f"error: git archive {rev}: {r.stderr.decode().strip()}")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=r.stdout, check=True)
    return dest


def configure_jax(devices: int = 1, x64: bool = False) -> None:
    """Set the CPU device count and float64 before JAX is imported (both are fixed at start)."""
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split()
             if not f.startswith("--xla_force_host_platform_device_count")]
    if devices > 1:
        flags.append(f"--xla_force_host_platform_device_count={devices}")
    os.environ["XLA_FLAGS"] = " ".join(flags)
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    if x64:
        os.environ["JAX_ENABLE_X64"] = "1"


def median_time(fn, repeats: int = 3) -> tuple[float, list[float]]:
    """Median wall time of ``fn()`` over ``repeats`` calls (``fn`` must block on its result).

    The caller makes a warm-up call first (compilation, first-touch of buffers).
    """
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def peak_rss_mib() -> float:
    """Peak resident memory of this process so far (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def machine() -> dict:
    """What the numbers were measured on."""
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "cpu_count": os.cpu_count()}
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            key, _, val = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Flags",
                               "L1d cache", "L2 cache", "L3 cache", "CPU max MHz", "BogoMIPS"):
                info[key.strip()] = val.strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    try:
        info["loadavg_at_start"] = os.getloadavg()
    except OSError:
        pass
    return info


def write_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=1, default=_default))
    tmp.replace(path)


def _default(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return str(x)


def inputs(n_robots: int, n_obstacles: int, batch: int, dtype: str = "float32", seed: int = 0):
    """``(params, scenario)`` of the benchmark: ``batch`` clutter scenarios, batch-major.

    Every parameter leaf is given the batch shape ``(batch,)`` (variants may differ in any of
    them, as in a sweep). ``n_obstacles = 0`` is the ``open`` family: one obstacle slot, masked
    out (the simulator needs ``m >= 1`` slots).
    """
    import jax
    import jax.numpy as jnp

    from swarm_jax import scenarios as S
    from swarm_jax.params import Params, as_arrays

    family = "clutter" if n_obstacles > 0 else "open"
    spec = S.ScenarioSpec(family=family, n_robots=n_robots, n_obstacles=max(n_obstacles, 1))
    scn = S.make_batch(spec, seed, batch)
    dt = jnp.dtype(dtype)
    scn = jax.tree_util.tree_map(
        lambda x: x.astype(dt) if jnp.issubdtype(x.dtype, jnp.floating) else x, scn)
    params = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,)),
                                    as_arrays(Params(), dt))
    return params, scn


def time_rollout(model, sim, params, scn, repeats: int, hlo: Path | None = None,
                 name: str = "rollout") -> dict:
    """Compile and time ``make_rollout(model, sim)`` on ``(params, scn)`` (the project's
    compiler options): compile seconds, each call's wall (after a warm-up call), the best per
    step in ms, the overflow bits; with ``hlo`` the optimized program is written to
    ``hlo/<name>.hlo.txt`` and its fusions counted."""
    import re

    import jax
    import numpy as np

    from swarm_jax.rollout import jit, make_rollout

    fn = jit(make_rollout(model, sim))
    t0 = time.perf_counter()
    compiled = fn.lower(params, scn).compile()
    rec = {"compile_s": time.perf_counter() - t0}
    if hlo is not None:
        text = compiled.as_text()
        hlo.mkdir(parents=True, exist_ok=True)
        (hlo / f"{name}.hlo.txt").write_text(text)
        rec["fusions"] = len(re.findall(r"^\s*\S+ = \S+ fusion\(", text, re.M))
    out = jax.block_until_ready(compiled(params, scn))  # warm-up
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(params, scn))
        runs.append(time.perf_counter() - t0)
    rec.update(runs_s=runs, best_s=min(runs), per_step_ms=1e3 * min(runs) / sim.n_steps,
               overflow=np.asarray(out.overflow).tolist() if out.overflow is not None else None)
    return rec
