"""A study directory's manifest: read and checked field by field (a damaged one is
refused naming the file), and written atomically."""

from __future__ import annotations

import json
from pathlib import Path

from swarm_jax.errors import SwarmJaxError
from swarm_jax.space import parse_constraint
from swarm_jax.sweep.files import MANIFEST, _damaged, _read, atomic_write_bytes
from swarm_jax.sweep.study import study_size_problem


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
    ex = need(m, "execution", dict)
    if need(ex, "chunk_size", int, "execution.") < 1:
        raise _damaged(path, "execution.chunk_size < 1")
    if "requested_chunk_size" in ex and (
            need(ex, "requested_chunk_size", int, "execution.") < ex["chunk_size"]):
        raise _damaged(path, "execution.requested_chunk_size < execution.chunk_size")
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
