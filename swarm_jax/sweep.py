"""The sweep engine: parameter points x scenarios x readings, run in chunks through one
compiled function per reading, sharded over the local devices, resumable, checked.

Layout of a study directory (one per run, or one per shard of a multirun):

    manifest.json          the study, its id, shard and chunk size, the chunks done (rows,
                           sha256, seconds), ``complete``, the runs (overrides) and timing
    chunks/r000_c00000.parquet ...  one file per chunk, written atomically (temp file + rename)
    sweep.lock             while a writer holds the directory (see :func:`study_lock`)
    results.parquet        every variant (written once all chunks are verified)
    summary.json, heatmap.png

Variant ``v = point * n_scenarios + scenario`` within a reading; chunk ``k`` of reading ``r``
holds variants ``[k C, (k + 1) C)`` (:class:`Layout`). Each variant's numbers depend only on
its own inputs (everything is element-wise in the batch), so neither the chunk size nor an
interruption changes any result. A table is only ever built from chunks that exist, match
their checksums and hold exactly their variant ids; an incomplete one is refused, or
returned marked as partial when asked for.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import io
import json
import math
import os
import socket
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pyarrow as pa
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from swarm_jax import neighbours as N
from swarm_jax import scenarios as S
from swarm_jax.controller import PAPER, Controller
from swarm_jax.errors import SwarmJaxError
from swarm_jax.files import write_bytes
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
    as_arrays,
    flat_params,
    limits_name,
    replace_flat,
)
from swarm_jax.rollout import LANES, jit, make_rollout
from swarm_jax.space import Space, parse_constraint

MANIFEST = "manifest.json"
RESULTS = "results.parquet"
LOCK = "sweep.lock"
#: written by ``swarm-sweep`` once a study is complete; stale (removed) when chunks are redone
OUTPUTS = (RESULTS, RESULTS + ".sha256", "summary.json", "heatmap.png")


class StudyError(SwarmJaxError):
    """A study that cannot run or be read: bad input, a directory that holds another study
    or is being written, damaged files (the message names the file), missing chunks."""


class PartialStudyWarning(UserWarning):
    """A table returned with ``allow_partial=True`` lacks chunks (the message says which)."""


@dataclass(frozen=True)
class ScenarioSet:
    """Scenarios of a study, padded into one batch, with their labels (each ``(S,)``)."""

    batch: S.Scenario
    name: np.ndarray
    family: np.ndarray
    seed: np.ndarray
    index: np.ndarray

    @property
    def size(self) -> int:
        return len(self.name)


def scenario_set(parts: list[tuple[str, str, int, S.Scenario]]) -> ScenarioSet:
    """``parts``: ``(name, family, seed, batch)`` for each scenario family of the study."""
    batch = S.stack([b for *_, b in parts])
    lab = {k: [] for k in ("name", "family", "seed", "index")}
    for name, family, seed, b in parts:
        n = S.batch_size(b)
        lab["name"] += [name] * n
        lab["family"] += [family] * n
        lab["seed"] += [seed] * n
        lab["index"] += list(range(n))
    return ScenarioSet(batch, *(np.asarray(lab[k]) for k in ("name", "family", "seed", "index")))


@dataclass(frozen=True)
class Reading:
    """A model variant of a study: the static reading, and the parameters it sets on top of the
    study's base, as dotted names (``("gains.k_ov", 0.5)``, ``("sim.v_max", inf)``)."""

    name: str
    model: ModelOptions
    params: tuple[tuple[str, float], ...] = ()

    def base(self, base: Params) -> Params:
        return replace_flat(base, **dict(self.params))


@dataclass(frozen=True)
class Study:
    """Everything that decides a study's numbers (its id hashes this, nothing else)."""

    name: str
    space: Space
    base: Params
    scenarios: ScenarioSet
    readings: tuple[Reading, ...]
    sim: SimOptions
    definition: dict  # the resolved config that produced the above, for the id and manifest
    #: the control law every reading runs (:class:`swarm_jax.controller.Controller`, default
    #: the paper's) and its own params pytree (shared by every variant; not swept)
    controller: Controller = PAPER
    own: Any = None

    def limits(self, reading: Reading) -> str:
        """The named actuator limits a reading runs under (:func:`swarm_jax.params.limits_name`),
        or ``"swept"`` where ``sim.v_max`` / ``sim.u_max`` is an axis of the study."""
        if {"sim.v_max", "sim.u_max"} & {a.name for a in self.space.axes}:
            return "swept"
        sp = reading.base(self.base).sim
        return limits_name(sp.v_max, sp.u_max, self.sim.saturation)

    @property
    def study_id(self) -> str:
        d = self.definition
        if self.controller != PAPER:  # another law: other numbers, another id (the default's
            # ids are those of the studies run before the law was an argument)
            d = {**d, "controller": self.controller.name,
                 "controller_params": jax.tree_util.tree_map(np.asarray, self.own)}
        blob = json.dumps(d, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


@dataclass(frozen=True)
class Execution:
    """How to run (changes no number): chunk size, shard, progress bar."""

    chunk_size: int = 2048
    shard_index: int = 0
    shard_count: int = 1
    progress: bool = True

    def __post_init__(self):
        if self.chunk_size < 1:
            raise StudyError(f"execution.chunk_size must be >= 1, got {self.chunk_size}")
        if self.shard_count < 1 or not 0 <= self.shard_index < self.shard_count:
            raise StudyError(f"shard.index must be in [0, shard.count), got index="
                             f"{self.shard_index}, count={self.shard_count}")


# ------------------------------------------------------------------------------------------
# The compiled chunk function


def make_chunk_fn(model: ModelOptions, sim: SimOptions, swept: tuple[str, ...],
                  controller: Controller = PAPER) -> Callable:
    """``f(base, points, scenarios, p_idx, s_idx, own=None) -> Metrics (C,)``: gathers each
    variant's parameters and scenario inside the compiled program, then rolls the chunk out
    under ``controller`` (``own``: its params).

    On the neighbour path (``sim.neighbours == "cells"``, with ``sim.capacities``) it returns
    ``(Metrics (C,), overflow (C,))``: the variants flagged in ``overflow`` outgrew the
    capacities and are rerun by the engine (:func:`_rerun_overflows`)."""
    cells = sim.neighbours == "cells"
    rollout = make_rollout(model, sim, report_overflow=cells, controller=controller)

    def chunk(base: Params, points: dict, scn: S.Scenario, p_idx, s_idx, own=None):
        over = {k: points[k][p_idx] for k in swept}
        params = replace_flat(base, **over) if over else base
        out = rollout(params, jax.tree_util.tree_map(lambda x: x[s_idx], scn), own)
        return (out[0], out[2]) if cells else out[0]

    return chunk


# ------------------------------------------------------------------------------------------
# Files: atomic writes, the manifest, a chunk's checks


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that no reader ever sees a partial file
    (:func:`swarm_jax.files.write_bytes`)."""
    write_bytes(path, data)


def parquet_bytes(df: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def read_parquet_bytes(data: bytes, path: Path) -> pd.DataFrame:
    """A table from Parquet bytes; :class:`StudyError` naming ``path`` if they are no table."""
    try:
        return pd.read_parquet(io.BytesIO(data))
    except (pa.ArrowException, OSError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise StudyError(f"{path} is damaged: not a readable Parquet file ({first})") from None


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _damaged(path: Path, what: str) -> StudyError:
    return StudyError(f"{path} is damaged: {what}")


#: The most rows a study's table may have: at about :data:`ROW_BYTES` a row (some 60 columns
#: of 8 bytes, and pandas' copies), 2^27 rows are some 64 GiB in memory.
MAX_STUDY_ROWS = 2 ** 27
ROW_BYTES = 512


def study_size_problem(n_points: int, n_scenarios: int, n_readings: int) -> str | None:
    """Why a study of this shape is too large to hold (its table's estimated memory), or
    ``None``: checked from the numbers alone, before anything of that size is allocated."""
    rows = n_points * n_scenarios * n_readings
    if rows <= MAX_STUDY_ROWS:
        return None
    return (f"{n_points} points x {n_scenarios} scenarios x {n_readings} readings = {rows} "
            f"variants, whose table would take about {rows * ROW_BYTES / 2 ** 30:.3g} GiB, "
            f"above the {MAX_STUDY_ROWS} rows ({MAX_STUDY_ROWS * ROW_BYTES / 2 ** 30:.3g} GiB) "
            "a study may hold")


def _check_manifest(m, path: Path) -> dict:
    """``m`` if it has the structure :func:`run_study` writes, else a :class:`StudyError`."""
    if not isinstance(m, dict):
        raise _damaged(path, f"expected a JSON object, found {type(m).__name__}")

    def need(obj, key, kind, where=""):
        if key not in obj:
            raise _damaged(path, f"{where}{key!r} is missing")
        v = obj[key]
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            raise _damaged(path, f"{where}{key!r} has the wrong type ({type(v).__name__})")
        return v

    need(m, "study", str)
    need(m, "study_id", str)
    shard = need(m, "shard", dict)
    count, index = need(shard, "count", int, "shard."), need(shard, "index", int, "shard.")
    if count < 1 or not 0 <= index < count:
        raise _damaged(path, f"shard index {index} of count {count}")
    if need(need(m, "execution", dict), "chunk_size", int, "execution.") < 1:
        raise _damaged(path, "execution.chunk_size < 1")
    if need(m, "n_points", int) < 1 or need(m, "n_scenarios", int) < 1:
        raise _damaged(path, "n_points and n_scenarios must be >= 1")
    readings = need(m, "readings", list)
    if not readings or not all(isinstance(r, str) for r in readings):
        raise _damaged(path, "'readings' must be a non-empty list of names")
    too_large = study_size_problem(m["n_points"], m["n_scenarios"], len(readings))
    if too_large:
        raise _damaged(path, too_large)
    need(m, "complete", bool)
    need(m, "timing", list)
    for name, rec in need(m, "chunks", dict).items():
        if not isinstance(rec, dict):
            raise _damaged(path, f"chunks[{name!r}] is not an object")
        for key, kind in (("file", str), ("reading", str), ("chunk", int), ("rows", int),
                          ("sha256", str)):
            need(rec, key, kind, f"chunks[{name!r}].")
    if "definition" in m:
        _check_definition(need(m, "definition", dict), path)
    return m


def _check_definition(d: dict, path: Path) -> None:
    """Refuse a recorded study definition that would run anything when rebuilt: a constraint
    outside the expression language (:func:`swarm_jax.space.parse_constraint`; nothing of it
    is ever run as Python, this refuses it before anything else reads the manifest) or an
    OmegaConf interpolation ``${...}`` (a definition is recorded resolved, so it has none)."""

    def walk(v, where):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, f"{where}.{k}")
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(x, f"{where}[{i}]")
        elif isinstance(v, str) and "${" in v:
            raise _damaged(path, f"{where} holds an interpolation ({v[:60]!r}); a recorded "
                                 "definition is resolved")

    try:
        walk(d, "definition")
    except RecursionError:
        raise _damaged(path, "its definition is nested too deeply") from None
    sweep = d.get("sweep")
    space = sweep.get("space") if isinstance(sweep, dict) else None
    constraints = space.get("constraints", []) if isinstance(space, dict) else []
    if not isinstance(constraints, list):
        raise _damaged(path, "'definition.sweep.space.constraints' is not a list")
    for i, c in enumerate(constraints):
        try:
            parse_constraint(c, f"definition.sweep.space.constraints[{i}]")
        except SwarmJaxError as e:
            raise _damaged(path, str(e)) from None


def _read(path: Path) -> bytes | None:
    """The bytes of a study file, ``None`` if it is missing; any other failure to read it is
    a :class:`StudyError` naming the file."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as e:
        raise StudyError(f"{path} cannot be read: {e}") from None


def read_manifest(out_dir: Path) -> dict | None:
    """The manifest of a study directory, ``None`` if it has none.

    Raises :class:`StudyError` naming the file when it is empty, not JSON, or lacks a field.
    """
    p = Path(out_dir) / MANIFEST
    data = _read(p)
    if data is None:
        return None
    if not data.strip():
        raise _damaged(p, "the file is empty")
    try:
        m = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise _damaged(p, f"not UTF-8 text (byte {data[e.start]:#04x} at {e.start})") from None
    except json.JSONDecodeError as e:
        raise _damaged(p, f"not valid JSON ({e.msg} at line {e.lineno} column {e.colno})"
                       ) from None
    except RecursionError:
        raise _damaged(p, "its JSON is nested too deeply") from None
    return _check_manifest(m, p)


def write_manifest(out_dir: Path, manifest: dict) -> None:
    atomic_write_bytes(out_dir / MANIFEST, (json.dumps(manifest, indent=2, default=str) + "\n")
                       .encode())


def check_writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write_probe{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise StudyError(f"output directory {out_dir} is not writable: {e}") from None


def chunk_name(reading: int, chunk: int) -> str:
    return f"r{reading:03d}_c{chunk:05d}.parquet"


@dataclass(frozen=True)
class Layout:
    """Which variants each chunk holds and which chunks a shard takes.

    Chunk ``k`` of reading ``r`` holds variants ``[k C, min((k + 1) C, n))`` of that reading
    (``n = n_points * n_scenarios``); shard ``i`` of ``count`` takes every ``count``-th chunk
    of the list ``(r, k)`` ordered by reading, then chunk.
    """

    readings: tuple[str, ...]
    n_per_reading: int
    chunk_size: int
    shard_index: int = 0
    shard_count: int = 1

    @classmethod
    def of(cls, manifest: dict) -> Layout:
        return cls(tuple(manifest["readings"]),
                   manifest["n_points"] * manifest["n_scenarios"],
                   manifest["execution"]["chunk_size"], manifest["shard"]["index"],
                   manifest["shard"]["count"])

    @property
    def n_chunks(self) -> int:
        """Chunks per reading."""
        return math.ceil(self.n_per_reading / self.chunk_size)

    def chunks(self, shard_index: int | None = None) -> list[tuple[int, int]]:
        """``(reading, chunk)`` of a shard (this layout's shard by default), in order."""
        i = self.shard_index if shard_index is None else shard_index
        plan = [(r, k) for r in range(len(self.readings)) for k in range(self.n_chunks)]
        return plan[i::self.shard_count]

    def variants(self, chunk: int) -> np.ndarray:
        """Variant ids ``(rows,)`` of chunk ``chunk`` (the same in every reading)."""
        c = self.chunk_size
        return np.arange(chunk * c, min((chunk + 1) * c, self.n_per_reading))

    def signature(self) -> tuple:
        """What every shard of one study shares (all but the shard index)."""
        return self.readings, self.n_per_reading, self.chunk_size, self.shard_count


def id_ranges(v: np.ndarray) -> str:
    """``[0 1 2 5 7 8]`` -> ``"0-2, 5, 7-8"`` (sorted, distinct ids)."""
    if len(v) == 0:
        return "none"
    cut = np.flatnonzero(np.diff(v) != 1) + 1
    parts = [f"{g[0]}-{g[-1]}" if len(g) > 1 else f"{g[0]}" for g in np.split(v, cut)]
    return ", ".join(parts[:8]) + (f", ... ({len(parts) - 8} more ranges)" if len(parts) > 8
                                   else "")


def _names(names: list[str]) -> str:
    return ", ".join(names[:6]) + (f", ... ({len(names) - 6} more)" if len(names) > 6 else "")


def read_chunk(out_dir: Path, manifest: dict, reading: int, chunk: int
               ) -> pd.DataFrame | None:
    """The verified table ``(rows, columns)`` of one chunk, or ``None`` if it is missing (not
    recorded in the manifest, or its file is gone).

    Raises :class:`StudyError` naming the file when the bytes fail their checksum, are no
    Parquet table, or do not hold exactly the chunk's variant ids of its reading.
    """
    layout = Layout.of(manifest)
    name = chunk_name(reading, chunk)
    rec = manifest["chunks"].get(name)
    if rec is None:
        return None
    mpath = Path(out_dir) / MANIFEST
    expected = layout.variants(chunk)
    if (rec["file"], rec["reading"], rec["chunk"], rec["rows"]) != (
            name, layout.readings[reading], chunk, len(expected)):
        raise _damaged(mpath, f"the record of chunk {name} does not describe that chunk")
    path = Path(out_dir) / "chunks" / name
    data = _read(path)
    if data is None:
        return None
    if sha256(data) != rec["sha256"]:
        raise StudyError(f"{path} is damaged: it does not match its checksum in {mpath} "
                         "(delete the file and rerun the study to recompute it)")
    df = read_parquet_bytes(data, path)
    if "variant" not in df.columns or "reading" not in df.columns:
        raise _damaged(path, "no 'variant' or 'reading' column")
    got = df["variant"].to_numpy()
    if len(got) != len(expected) or not np.array_equal(got, expected) or not (
            df["reading"] == layout.readings[reading]).all():
        raise _damaged(path, f"it should hold variants {id_ranges(expected)} of reading "
                             f"{layout.readings[reading]!r}, it holds "
                             f"{id_ranges(np.unique(got))} of {sorted(set(df['reading']))}")
    return df


def verify_shard(out_dir: Path, manifest: dict
                 ) -> tuple[list[pd.DataFrame], list[tuple[int, int]]]:
    """Every chunk of the directory's shard, checked: ``(tables in order, missing (r, k))``.

    A chunk recorded in the manifest that is not the shard's is damage, not a missing chunk.
    """
    layout = Layout.of(manifest)
    mine = layout.chunks()
    names = {chunk_name(r, k) for r, k in mine}
    stray = sorted(set(manifest["chunks"]) - names)
    if stray:
        raise _damaged(Path(out_dir) / MANIFEST,
                       f"it records chunks that are not those of shard "
                       f"{layout.shard_index}/{layout.shard_count}: {_names(stray)}")
    frames, missing = [], []
    for r, k in mine:
        df = read_chunk(out_dir, manifest, r, k)
        if df is None:
            missing.append((r, k))
        else:
            frames.append(df)
    return frames, missing


def describe_missing(layout: Layout, missing: list[tuple[int, int]]) -> str:
    """``"2 of 7 chunks missing: r000_c00003.parquet, ... (reading 'x': variants 12-15)"``."""
    per = {}
    for r, k in missing:
        per.setdefault(r, []).append(layout.variants(k))
    vs = "; ".join(f"reading {layout.readings[r]!r}: variants {id_ranges(np.concatenate(v))}"
                   for r, v in sorted(per.items()))
    return (f"{len(missing)} of {len(layout.chunks())} chunks missing: "
            f"{_names([chunk_name(r, k) for r, k in missing])} ({vs})")


def mark_partial(df: pd.DataFrame, description: str) -> pd.DataFrame:
    """Say that ``df`` is partial: ``df.attrs["partial"]`` and a :class:`PartialStudyWarning`."""
    df.attrs["partial"] = description
    warnings.warn(PartialStudyWarning(f"partial table ({len(df)} rows): {description}"),
                  stacklevel=3)
    return df


def collect(out_dir: Path, allow_partial: bool = False) -> pd.DataFrame:
    """The table of one study directory, from its verified chunks, in (reading, variant) order.

    Every chunk of the directory's shard must exist, match its checksum and hold exactly its
    variant ids. Raises :class:`StudyError` naming the file for damage, and naming the
    missing chunks and variants for an incomplete study unless ``allow_partial``: then the
    chunks there are are returned, marked by :func:`mark_partial`.
    """
    out_dir = Path(out_dir)
    manifest = read_manifest(out_dir)
    if manifest is None:
        if not out_dir.exists():
            raise StudyError(f"{out_dir} does not exist")
        raise StudyError(f"{out_dir} has no {MANIFEST}: not a swarm-sweep directory")
    frames, missing = verify_shard(out_dir, manifest)
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if missing:
        what = f"{out_dir}: the study is incomplete, " + describe_missing(Layout.of(manifest),
                                                                          missing)
        if not allow_partial:
            raise StudyError(f"{what}; run the same command again to compute them, or load "
                             "with allow_partial=True")
        mark_partial(df, what)
    return df


# ------------------------------------------------------------------------------------------
# The writer's lock


_held: dict[str, list] = {}  # realpath of a study directory -> [fd of its lock file, depth]


def _holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {info['pid']} on {info['host']}, since {info['since']}"
    except (ValueError, KeyError, TypeError, OSError):
        return "a process that has not yet said who it is"


def _acquire(path: Path, log: Callable[[str], None]) -> int:
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise StudyError(f"cannot create the lock file {path}: {e}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise StudyError(f"{path.parent} is being written by another process ({holder}); "
                             "wait for it to finish, or use another directory "
                             "(hydra.run.dir=...)") from None
        except OSError as e:
            os.close(fd)
            raise StudyError(f"cannot lock {path}: {e}") from None
        try:
            st = os.stat(path)
            fs = os.fstat(fd)
            if (st.st_ino, st.st_dev) == (fs.st_ino, fs.st_dev):
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # its holder removed this file between our open and our lock: again
    if os.fstat(fd).st_size:  # a clean release removes the file: its holder was killed
        log(f"{path}: taking over a stale lock ({_holder(fd)}, which ended without "
            "releasing it)")
    me = {"pid": os.getpid(), "host": socket.gethostname(),
          "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
    os.fsync(fd)
    return fd


@contextmanager
def study_lock(out_dir: Path, log: Callable[[str], None] = print):
    """Hold the one writer's lock of the study directory ``out_dir`` (created if needed).

    An exclusive ``fcntl.flock`` on ``out_dir/sweep.lock``, which records who holds it. A
    second process is refused with a :class:`StudyError` naming the holder. The kernel drops
    the lock when its holder dies, so a lock file left by a killed process is taken over
    (with a log line). Re-entrant within a process; released, and its file removed, on exit.
    """
    out_dir = Path(out_dir)
    check_writable(out_dir)
    key = os.path.realpath(out_dir)
    if key in _held:
        _held[key][1] += 1
        try:
            yield
        finally:
            _held[key][1] -= 1
        return
    path = out_dir / LOCK
    fd = _acquire(path, log)
    _held[key] = [fd, 1]
    try:
        yield
    finally:
        del _held[key]
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)  # while still holding it: a waiter that opened it will retry
        os.close(fd)


# ------------------------------------------------------------------------------------------
# Running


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
                   metrics: dict) -> pd.DataFrame:
    n_s = study.scenarios.size
    p, s = v // n_s, v % n_s
    rd = study.readings[reading]
    cols: dict = {"reading": rd.name, "variant": v, "point": p}
    for k, val in dataclasses.asdict(rd.model).items():
        cols[f"model.{k}"] = val
    for k, val in flat_params(rd.base(study.base)).items():
        cols[k] = points[k][p] if k in points else float(val)
    sc = study.scenarios
    cols.update({"scenario.name": sc.name[s], "scenario.family": sc.family[s],
                 "scenario.seed": sc.seed[s], "scenario.index": sc.index[s],
                 "scenario.is_trap": np.asarray(sc.batch.is_trap)[s] > 0})
    for k in METRIC_NAMES:
        cols[k] = metrics[k]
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
    old = (manifest["execution"]["chunk_size"], manifest["shard"])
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


@functools.lru_cache(maxsize=8)
def _chunk_program(model: ModelOptions, sim: SimOptions, swept: tuple[str, ...],
                   devices: tuple, controller: Controller = PAPER
                   ) -> tuple[Callable, NamedSharding, NamedSharding]:
    """The jitted chunk function of a reading, and its (replicated, batch) shardings.

    Kept per process, so that a second run of the same shapes (a resume, another shard, a
    notebook rerun) reuses the compiled program instead of compiling again.
    """
    mesh = Mesh(np.asarray(devices), ("v",))
    rep, bat = NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec("v"))
    fn = jit(make_chunk_fn(model, sim, swept, controller),
             in_shardings=(rep, rep, rep, bat, bat, rep), out_shardings=bat)
    return fn, rep, bat


def _neighbour_sim(sim: SimOptions, scn: S.Scenario, base: Params, pts: dict) -> SimOptions:
    """``sim`` with the path decided and, for the neighbour path, the capacities sized from
    the whole scenario set and the largest swept ranges (:func:`swarm_jax.neighbours.resolve`).
    Capacities change no number while nothing overflows, so neither the chunk nor the shard
    a variant lands in changes its bits. Radii for which the lists would miss a contact are
    refused first (:func:`swarm_jax.neighbours.check_params`)."""
    if N.mode(sim, scn.n_robots, scn.n_obstacles) == "dense":
        return N.resolve(sim, scn, base)
    over = {k: v for k, v in pts.items() if k.startswith(("gains.", "metric."))}
    sized = replace_flat(base, **over) if over else base
    try:
        N.check_params(sized)
    except ValueError as e:
        raise StudyError(str(e)) from None
    return N.resolve(dataclasses.replace(sim, neighbours="cells"), scn, sized)


def _rerun_overflows(host: dict, overflow: np.ndarray, v: np.ndarray, model: ModelOptions,
                     sim: SimOptions, swept: tuple[str, ...], devices: tuple, base: Params,
                     pts: dict, scn: S.Scenario, n_s: int, controller: Controller = PAPER,
                     own=None) -> int:
    """Rerun the variants of a chunk whose neighbour lists overflowed (``overflow`` ``(C,)``,
    the bits of :data:`swarm_jax.neighbours.OVERFLOW`) with the capacities they outgrew
    doubled, until none overflows; their rows of ``host`` are replaced in place. A variant's
    bits do not depend on its batch nor on capacities it does not outgrow, so a rerun gives the
    numbers a run with the larger capacities from the start would give. Returns the number
    of variant reruns."""
    reruns = 0
    bits = overflow.astype(np.int64)
    while bits.any():
        todo = np.flatnonzero(bits)
        flags = int(np.bitwise_or.reduce(bits[todo]))
        grown = N.grow(sim.capacities, flags, scn.n_robots, scn.n_obstacles)
        skin = sim.neighbour_skin * (2.0 if flags & N.OVERFLOW["skin"] else 1.0)
        if grown == sim.capacities and skin == sim.neighbour_skin:
            raise StudyError(f"neighbour lists overflow at their largest capacities "
                             f"({sim.capacities}), flags {flags}")
        sim = dataclasses.replace(sim, capacities=grown, neighbour_skin=skin)
        fn, _, bat = _chunk_program(model, sim, swept, devices, controller)
        block = len(devices) * LANES
        size = math.ceil(len(todo) / block) * block
        vt = v[todo]
        vp = np.concatenate([vt, np.full(size - len(vt), vt[-1])])
        out, again = fn(base, pts, scn, jax.device_put(jnp.asarray(vp // n_s, jnp.int32), bat),
                        jax.device_put(jnp.asarray(vp % n_s, jnp.int32), bat), own)
        for f in METRIC_NAMES:
            host[f][todo] = np.asarray(getattr(out, f))[: len(todo)]
        reruns += len(todo)
        bits = np.zeros_like(bits)
        bits[todo] = np.asarray(again)[: len(todo)]
    return reruns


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
    C = execution.chunk_size
    devices = tuple(jax.local_devices())
    n_dev = len(devices)
    # every device gets whole lane blocks (swarm_jax.rollout.LANES): the same compiled loops
    # for every chunk size and device count, hence the same bits for every variant
    C_pad = math.ceil(C / (n_dev * LANES)) * n_dev * LANES
    with study_lock(out_dir, log):
        manifest = read_manifest(out_dir)
        if manifest is not None:
            _refuse_other(manifest, study, execution, n_points, out_dir)
        else:
            manifest = {
                "study": study.name, "study_id": study.study_id, "definition": study.definition,
                "shard": {"index": execution.shard_index, "count": execution.shard_count},
                "execution": {"chunk_size": C, "devices": n_dev},
                "points": report, "n_points": n_points, "n_scenarios": n_s,
                "readings": [r.name for r in study.readings],
                "limits": {r.name: study.limits(r) for r in study.readings},
                "n_variants": n_var * len(study.readings), "n_steps": study.sim.n_steps,
                "chunks": {}, "complete": False, "timing": [], "runs": [],
            }
        layout = Layout.of(manifest)
        mine = layout.chunks()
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
            f"steps each; {len({r for r, _ in todo})} program(s) to compile")
        _compute(study, out_dir, manifest, points, todo, C, C_pad, devices, execution.progress)

        _, missing = verify_shard(out_dir, manifest)
        manifest["complete"] = not missing
        write_manifest(out_dir, manifest)
    return manifest


def _compute(study: Study, out_dir: Path, manifest: dict, points: dict,
             todo: list[tuple[int, int]], C: int, C_pad: int, devices: tuple,
             progress: bool) -> None:
    """Compute the chunks ``todo``, writing each file and then its manifest record."""
    n_s = study.scenarios.size
    n_var = manifest["n_points"] * n_s
    dtype = study.scenarios.batch.robot_x.dtype
    pts = {k: jnp.asarray(v, dtype) for k, v in points.items()}
    (out_dir / "chunks").mkdir(exist_ok=True)
    timing = {"compile_seconds": 0.0, "run_seconds": 0.0, "io_seconds": 0.0,
              "variants": 0, "started": time.time()}
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=sum(min(C, n_var - k * C) for _, k in todo), unit="variant",
                   desc=study.name, smoothing=0.1)
    t_wall = time.perf_counter()
    n_written = 0
    timing["overflow_reruns"] = 0
    for r in sorted({r for r, _ in todo}):
        rd = study.readings[r]
        base = as_arrays(rd.base(study.base), dtype)
        sim = _neighbour_sim(study.sim, study.scenarios.batch, base, pts)
        fn, _, bat = _chunk_program(rd.model, sim, tuple(points), devices, study.controller)
        idx0 = jax.device_put(jnp.zeros(C_pad, jnp.int32), bat)
        t0 = time.perf_counter()
        if bar is not None:  # the bar says why it stands still
            bar.set_postfix_str(f"compiling reading {rd.name}")
        compiled = fn.lower(base, pts, study.scenarios.batch, idx0, idx0, study.own).compile()
        timing["compile_seconds"] += time.perf_counter() - t0
        if bar is not None:
            bar.set_postfix_str(f"reading {rd.name}")
        for rr, k in todo:
            if rr != r:
                continue
            v = np.arange(k * C, min((k + 1) * C, n_var))
            vp = np.concatenate([v, np.full(C_pad - len(v), v[-1])])  # pad with a repeat
            t0 = time.perf_counter()
            out = compiled(base, pts, study.scenarios.batch,
                           jax.device_put(jnp.asarray(vp // n_s, jnp.int32), bat),
                           jax.device_put(jnp.asarray(vp % n_s, jnp.int32), bat), study.own)
            if sim.neighbours == "cells":
                out, overflow = out
                host = {f: np.array(getattr(out, f))[: len(v)] for f in METRIC_NAMES}
                timing["overflow_reruns"] += _rerun_overflows(
                    host, np.asarray(overflow)[: len(v)], v, rd.model, sim, tuple(points),
                    devices, base, pts, study.scenarios.batch, n_s, study.controller, study.own)
            else:
                host = {f: np.asarray(getattr(out, f))[: len(v)] for f in METRIC_NAMES}
            t1 = time.perf_counter()
            df = _variant_frame(study, r, points, v, host)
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
