"""The files of a study directory: their names, atomic writes, Parquet bytes, checksums,
and the errors that name a damaged or unreadable file."""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa

from swarm_jax.files import write_bytes
from swarm_jax.sweep.study import StudyError

if TYPE_CHECKING:  # pandas is imported where a table is made or read: swarm-sim never needs it
    import pandas as pd


MANIFEST = "manifest.json"
RESULTS = "results.parquet"
LOCK = "sweep.lock"
#: written by ``swarm-sweep`` once a study is complete; stale (removed) when chunks are redone
OUTPUTS = (RESULTS, RESULTS + ".sha256", "summary.json", "heatmap.png")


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
    import pandas as pd

    try:
        return pd.read_parquet(io.BytesIO(data))
    except (pa.ArrowException, OSError, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise StudyError(f"{path} is damaged: not a readable Parquet file ({first})") from None


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _damaged(path: Path, what: str) -> StudyError:
    return StudyError(f"{path} is damaged: {what}")


def _read(path: Path) -> bytes | None:
    """The bytes of a study file, ``None`` if it is missing; any other failure to read it is
    a :class:`StudyError` naming the file."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as e:
        raise StudyError(f"{path} cannot be read: {e}") from None


def check_writable(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write_probe{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise StudyError(f"output directory {out_dir} is not writable: {e}") from None
