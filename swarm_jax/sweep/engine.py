"""Running a study: accept (or refuse) its directory, compute the missing chunks, write
each chunk's rows and its manifest record, verify the shard."""

from __future__ import annotations

import dataclasses
import math
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import jax
import numpy as np

from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import (
    ModelOptions,
    as_arrays,
    flat_params,
    limits_name,
)
from swarm_jax.sweep.building import Programs
from swarm_jax.sweep.files import (
    MANIFEST,
    OUTPUTS,
    _damaged,
    atomic_write_bytes,
    parquet_bytes,
    sha256,
)
from swarm_jax.sweep.layout import (
    Layout,
    asked_chunk_size,
    balanced_rows,
    chunk_name,
    verify_shard,
)
from swarm_jax.sweep.lock import study_lock
from swarm_jax.sweep.manifest import read_manifest, write_manifest
from swarm_jax.sweep.program import (
    _chunk_program,
    _neighbour_sim,
    padded_tables,
    program_reading,
    variant_indices,
)
from swarm_jax.sweep.reruns import _rerun_overflows
from swarm_jax.sweep.study import Execution, Study, StudyError, study_size_problem

if TYPE_CHECKING:  # pandas is imported where a table is made or read: swarm-sim never needs it
    import pandas as pd


def _environment() -> dict:
    import subprocess

    import swarm_jax

    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "status", "--porcelain"], capture_output=True,
                                    text=True, cwd=Path(__file__).parent, timeout=5).stdout)
    except (OSError, subprocess.SubprocessError):
        rev, dirty = None, None
    return {"swarm_jax": swarm_jax.__version__, "jax": jax.__version__,
            "jaxlib": jax.lib.__version__ if hasattr(jax.lib, "__version__") else None,
            "devices": [str(d) for d in jax.local_devices()], "git_revision": rev,
            "git_dirty": dirty}


def _variant_frame(study: Study, reading: int, points: dict, v: np.ndarray,
                   metrics: dict, columns: dict) -> pd.DataFrame:
    """The table rows of variants ``v`` of a reading; ``columns``: the reading's parameters
    by their column names (:func:`~swarm_jax.params.flat_params`, once per reading), a swept
    one replaced by each row's point."""
    n_s = study.scenarios.size
    p, s = v // n_s, v % n_s
    rd = study.readings[reading]
    cols: dict = {"reading": rd.name, "variant": v, "point": p}
    for k, val in dataclasses.asdict(rd.model).items():
        cols[f"model.{k}"] = val
    for k, val in columns.items():
        cols[k] = points[k][p] if k in points else float(val)
    sc = study.scenarios
    cols.update({"scenario.name": sc.name[s], "scenario.family": sc.family[s],
                 "scenario.seed": sc.seed[s], "scenario.index": sc.index[s],
                 "scenario.is_trap": np.asarray(sc.batch.is_trap)[s] > 0})
    for k in METRIC_NAMES:
        cols[k] = metrics[k]
    import pandas as pd
    df = pd.DataFrame(cols)
    # the named limits each variant ran under (limits_name: paper, none or custom; with
    # "+smooth" where the smooth saturation imposed them)
    sat = study.sim.saturation
    df.insert(3, "limits", [limits_name(a, b, sat)
                            for a, b in zip(df["sim.v_max"], df["sim.u_max"], strict=True)])
    return df


def _fault(point: str, done: int) -> None:
    """Fault injection for the crash tests: ``SWARM_JAX_FAULT=point:n`` kills this process
    with SIGKILL (as ``kill -9`` would) the ``n``-th time ``point`` is reached. Points:
    ``after_chunk_file`` (chunk written, not yet in the manifest) and ``after_manifest``."""
    spec = os.environ.get("SWARM_JAX_FAULT")
    if spec and spec == f"{point}:{done}":
        import signal

        os.kill(os.getpid(), signal.SIGKILL)


def _refuse_other(manifest: dict, study: Study, execution: Execution, n_points: int,
                  out_dir: Path) -> None:
    """Refuse a directory that holds another study, chunking or shard than this run's."""
    if manifest["study_id"] != study.study_id:
        raise StudyError(
            f"{out_dir} holds another study ({manifest['study']!r}, id "
            f"{manifest['study_id']}); this one is {study.name!r} (id {study.study_id}). "
            "Use a new directory (hydra.run.dir=...).")
    old = (asked_chunk_size(manifest), manifest["shard"])
    new = (execution.chunk_size, {"index": execution.shard_index,
                                  "count": execution.shard_count})
    if old != new:
        raise StudyError(f"{out_dir} was run with chunk_size/shard {old}, not {new}; "
                         "resume with the same values or use a new directory")
    shape = (manifest["n_points"], manifest["n_scenarios"], manifest["readings"])
    if shape != (n_points, study.scenarios.size, [r.name for r in study.readings]):
        raise _damaged(out_dir / MANIFEST, f"its study id is this study's, but its points x "
                                           f"scenarios x readings {shape} are not")


def _remove_leftovers(out_dir: Path, outputs: bool) -> None:
    """Temporary files of a killed writer and, when ``outputs``, the outputs of a complete
    state that a rerun with chunks to compute makes stale (they exist only when complete)."""
    for d in (out_dir, out_dir / "chunks"):
        for f in d.glob(".*.tmp*"):
            f.unlink(missing_ok=True)
    if outputs:
        for name in OUTPUTS:
            (out_dir / name).unlink(missing_ok=True)


def run_study(study: Study, out_dir: Path, execution: Execution = Execution(),  # noqa: B008
              log: Callable[[str], None] = print,
              on_accept: Callable[[dict], None] | None = None) -> dict:
    """Run (or resume) the chunks of this shard of ``study`` into ``out_dir``.

    Holds the directory's lock (:func:`study_lock`) throughout. Refuses, before writing
    anything, a directory being written by another process, holding another study, another
    chunk size or shard, a damaged manifest or a chunk that fails its checksum. Once the
    directory is accepted, ``on_accept(manifest)`` may add to the manifest (e.g. the
    overrides of the run) and write its own records; then the manifest is written with
    ``complete: false`` and the missing chunks are computed. ``complete`` becomes true only
    after every chunk of the shard is verified (see :func:`verify_shard`).

    Returns the manifest.
    """
    out_dir = Path(out_dir)
    points, report = study.space.points(study.base)
    n_points = len(next(iter(points.values()))) if points else 1
    n_s = study.scenarios.size
    n_var = n_points * n_s
    too_large = study_size_problem(n_points, n_s, len(study.readings))
    if too_large:
        raise StudyError(f"study {study.name}: {too_large}; narrow the space or split it")
    local = tuple(jax.local_devices())
    L = study.scenarios.lanes
    with study_lock(out_dir, log):
        manifest = read_manifest(out_dir)
        if manifest is not None:
            _refuse_other(manifest, study, execution, n_points, out_dir)
        else:
            rows = balanced_rows(execution.chunk_size, n_var)
            manifest = {
                "study": study.name, "study_id": study.study_id, "definition": study.definition,
                "shard": {"index": execution.shard_index, "count": execution.shard_count},
                "execution": {"chunk_size": rows, "requested_chunk_size": execution.chunk_size,
                              "devices": len(chunk_devices(local, rows, L))},
                "points": report, "n_points": n_points, "n_scenarios": n_s,
                "readings": [r.name for r in study.readings],
                "limits": {r.name: study.limits(r) for r in study.readings},
                "n_variants": n_var * len(study.readings), "n_steps": study.sim.n_steps,
                "chunks": {}, "complete": False, "timing": [], "runs": [],
            }
        layout = Layout.of(manifest)
        mine = layout.chunks()
        C = layout.chunk_size
        # every device gets whole lane blocks (swarm_jax.rollout.LANES) on the lane layout:
        # the same compiled loops for every chunk size and device count, hence the same bits
        # for every variant; one variant at a time (large scenes, swarm_jax.rollout.layout)
        # pads nothing
        devices = chunk_devices(local, C, L)
        n_dev = len(devices)
        C_pad = math.ceil(C / (n_dev * L)) * n_dev * L
        # chunks recorded and present must still be sound (checksum, table, ids): damage is
        # refused, not silently redone; chunks not recorded or gone are computed
        _, todo = verify_shard(out_dir, manifest)
        gone = {chunk_name(r, k) for r, k in todo}
        manifest["chunks"] = {n: rec for n, rec in manifest["chunks"].items() if n not in gone}

        # accepted: from here on the directory is this run's
        _remove_leftovers(out_dir, outputs=bool(todo))
        manifest["environment"] = _environment()
        manifest.setdefault("runs", []).append(
            {"started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "pid": os.getpid(),
             "host": socket.gethostname(), "devices": n_dev, "chunks_to_compute": len(todo)})
        if on_accept is not None:
            on_accept(manifest)
        manifest["complete"] = False
        write_manifest(out_dir, manifest)
        log(f"study {study.name} ({study.study_id}): {n_points} points x {n_s} scenarios x "
            f"{len(study.readings)} readings = {n_var * len(study.readings)} variants; "
            f"{report['infeasible']} infeasible points left out; shard "
            f"{execution.shard_index + 1}/{execution.shard_count}: {len(mine)} chunks, "
            f"{len(mine) - len(todo)} already done, {n_dev} device(s); {study.sim.n_steps} "
            f"steps each; {len({_program_key(study, r) for r, _ in todo})} program(s) to "
            "compile")
        _compute(study, out_dir, manifest, points, todo, C, C_pad, devices, execution.progress)

        _, missing = verify_shard(out_dir, manifest)
        manifest["complete"] = not missing
        write_manifest(out_dir, manifest)
    return manifest


#: Compiled programs a study holds in one process before it releases those it is done with.
#: On Linux each keeps about 600 memory maps until JAX's caches drop it (``python -m
#: benchmarks.memory_maps``) and a process may have ``vm.max_map_count`` of them (65 530 by
#: default): about 100 programs, past which LLVM fails with "Cannot allocate memory".
PROGRAMS_HELD = 32


def _release_programs() -> None:
    """Drop every compiled program this process holds: the chunk functions kept per process
    and JAX's caches, which keep the executables (and their memory maps). A program needed
    again is compiled again, or read from the persistent compilation cache, with its bits."""
    _chunk_program.cache_clear()
    jax.clear_caches()


def chunk_devices(local: tuple, chunk: int, lanes: int) -> tuple:
    """The devices a study's chunks of ``chunk`` variants run on: one per block of ``lanes``
    (:attr:`~swarm_jax.sweep.study.ScenarioSet.lanes`) the chunk fills, at most the ``local``
    ones. A chunk of one block or less runs on one device: split over two, each device computes
    a padded block of its own for half the variants (the CI smoke study's chunks of 16 ran in
    0.6-0.7 s on two devices, 0.2 s on one: ``python -m benchmarks.study_programs --run
    ci_smoke``). A variant's bits do not depend on the devices."""
    return local[: max(1, min(len(local), math.ceil(chunk / lanes)))]


def _program_key(study: Study, r: int) -> ModelOptions:
    """The reading that names reading ``r``'s compiled program (:func:`program_reading`)."""
    return program_reading(study.readings[r].model, study.controller)[0]


def _compute(study: Study, out_dir: Path, manifest: dict, points: dict,
             todo: list[tuple[int, int]], C: int, C_pad: int, devices: tuple,
             progress: bool) -> None:
    """Compute the chunks ``todo``, writing each file and then its manifest record."""
    n_s = study.scenarios.size
    n_var = manifest["n_points"] * n_s
    dtype = study.scenarios.batch.robot_x.dtype
    # kept on the host: padded_tables puts them on the device as they are (no conversion
    # programs)
    pts = {k: np.asarray(v, dtype) for k, v in points.items()}
    # what the chunk programs take: the tables padded to table_rows rows (64, then powers of
    # two), so that a study of another grid size or scenario count within them passes the
    # same shapes and reads the program back instead of compiling it
    pts_in, scn_in = padded_tables(pts, study.scenarios.batch)
    (out_dir / "chunks").mkdir(exist_ok=True)
    timing = {"run_seconds": 0.0, "io_seconds": 0.0, "variants": 0, "started": time.time()}
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=sum(min(C, n_var - k * C) for _, k in todo), unit="variant",
                   desc=study.name, smoothing=0.1)
    t_wall = time.perf_counter()
    n_written = 0
    timing["overflow_reruns"] = 0
    # readings that differ in parameters (limits=paper and limits=none) or value switches
    # only (the signs, the k_d formula: swarm_jax.params.VALUE_SWITCHES) run one program:
    # compiled once, here, by its program's reading and options. A program's readings run
    # one after another (programs in the order they first appear), so that each program is
    # used in one stretch and those done can be released (PROGRAMS_HELD); the table's order
    # is the readings' whatever order they ran in
    # the horizon is data too (swarm_jax.params.SimOptions.program): studies that differ in
    # their number of steps alone run one program
    horizon = study.sim.horizon()
    plan = []  # per reading: its program (reading, sim), value switches and parameters
    for r in sorted({r for r, _ in todo}):
        key, values = program_reading(study.readings[r].model, study.controller)
        values = None if values is None else as_arrays(values, dtype)
        base = as_arrays(study.reading_params[r], dtype)
        sim = _neighbour_sim(study.sim, study.scenarios.batch, base, pts)
        plan.append((r, (key, sim.program()), values, base))
    order = {k: i for i, k in enumerate(dict.fromkeys(p[1][0] for p in plan))}  # first seen
    plan.sort(key=lambda p: order[p[1][0]])  # stable: a program's readings stay in order
    first: dict = {}  # each program, in the order it is needed, and its first reading's data
    for _, prog, values, base in plan:
        first.setdefault(prog, (values, base))

    def build(prog):  # lowered with its first reading's parameters (any reading's would do)
        fn, _, bat = _chunk_program(*prog, tuple(points), devices, study.controller,
                                    study.scenarios.batching)
        idx0 = jax.device_put(np.zeros(C_pad, np.int32), bat)
        values, base = first[prog]
        return lambda: fn.lower(base, pts_in, scn_in, idx0, idx0, study.own,
                                values, horizon).compile()

    # the next programs compile in threads while this one compiles or runs (building.py);
    # past PROGRAMS_HELD those done are released (each keeps its memory maps until then);
    # the release is looked up when called, so that a test may replace it
    with Programs(list(first), build, PROGRAMS_HELD, lambda: _release_programs()) as programs:
        for r, (key, sim), values, base in plan:
            rd = study.readings[r]
            columns = flat_params(study.reading_params[r])  # the table's parameter columns
            _, _, bat = _chunk_program(key, sim, tuple(points), devices, study.controller,
                                       study.scenarios.batching)  # the index arrays' sharding
            if bar is not None and not programs.ready((key, sim)):  # why the bar stands still
                bar.set_postfix_str(f"compiling reading {rd.name}")
            compiled = programs.get((key, sim)).compiled
            if bar is not None:
                bar.set_postfix_str(f"reading {rd.name}")
            for rr, k in todo:
                if rr != r:
                    continue
                v = np.arange(k * C, min((k + 1) * C, n_var))
                vp = np.concatenate([v, np.full(C_pad - len(v), v[-1])])  # pad with a repeat
                t0 = time.perf_counter()
                out = compiled(base, pts_in, scn_in, *variant_indices(vp, n_s, bat), study.own,
                               values, horizon)
                if sim.neighbours == "cells":
                    out, overflow = out
                    host = {f: np.array(getattr(out, f))[: len(v)] for f in METRIC_NAMES}
                    timing["overflow_reruns"] += _rerun_overflows(
                        host, np.asarray(overflow)[: len(v)], v, key, sim, tuple(points),
                        devices, base, pts_in, scn_in, study.scenarios, n_s, study.controller,
                        study.own, values, horizon)
                else:
                    host = {f: np.asarray(getattr(out, f))[: len(v)] for f in METRIC_NAMES}
                t1 = time.perf_counter()
                df = _variant_frame(study, r, points, v, host, columns)
                data = parquet_bytes(df)
                fname = chunk_name(r, k)
                atomic_write_bytes(out_dir / "chunks" / fname, data)
                n_written += 1
                _fault("after_chunk_file", n_written)
                manifest["chunks"][fname] = {"file": fname, "reading": rd.name, "chunk": k,
                                             "rows": len(v), "sha256": sha256(data),
                                             "seconds": t1 - t0}
                write_manifest(out_dir, manifest)
                _fault("after_manifest", n_written)
                timing["run_seconds"] += t1 - t0
                timing["io_seconds"] += time.perf_counter() - t1
                timing["variants"] += len(v)
                if bar is not None:
                    bar.update(len(v))
        # the seconds the study waited for its programs, and those their threads spent
        timing["compile_seconds"] = programs.waited
        timing["build_seconds"] = programs.seconds
        timing["programs"] = programs.built
        timing["programs_from_compilation_cache"] = programs.cached
        timing["compiles_at_once"] = programs.ahead
    if bar is not None:
        bar.close()
    timing["wall_seconds"] = time.perf_counter() - t_wall
    steps = timing["variants"] * study.sim.n_steps
    timing["swarm_steps_per_second"] = steps / timing["run_seconds"] if timing[
        "run_seconds"] else None
    timing["variants_per_second"] = (timing["variants"] / timing["wall_seconds"]
                                     if timing["wall_seconds"] else None)
    timing["outside_compiled_share"] = (
        1 - timing["run_seconds"] / timing["wall_seconds"] if timing["wall_seconds"] else None)
    manifest["timing"].append(timing)
