"""Which variants each chunk holds and which chunks a shard takes; a chunk read back only
if it matches its checksum and holds exactly its variant ids; a study's table from its chunks."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarm_jax.sweep.files import MANIFEST, _damaged, _read, read_parquet_bytes, sha256
from swarm_jax.sweep.manifest import read_manifest
from swarm_jax.sweep.study import PartialStudyWarning, StudyError

if TYPE_CHECKING:  # pandas is imported where a table is made or read: swarm-sim never needs it
    import pandas as pd


def chunk_name(reading: int, chunk: int) -> str:
    return f"r{reading:03d}_c{chunk:05d}.parquet"


def balanced_rows(requested: int, n: int) -> int:
    """Variants per chunk for ``n`` variants of a reading and at most ``requested`` per chunk
    (``execution.chunk_size``): as many chunks as ``requested`` needs, ``ceil(n / requested)``,
    as equal as they can be. Every chunk runs at one compiled size, so with ``requested``
    itself the last chunk would be mostly padding (6 912 variants in chunks of 2 048: 8 192
    computed; balanced, 1 728 a chunk: 6 912, padded to whole lane blocks per device).
    Depends on the study and the request only, not on the devices: a resume on other devices
    keeps the layout."""
    return math.ceil(n / math.ceil(n / requested))


def asked_chunk_size(manifest: dict) -> int:
    """The ``execution.chunk_size`` a study directory was run with (what a resume or a merge
    is compared with). A manifest written before chunks were balanced records only the size
    it ran with, which was the one asked for."""
    ex = manifest["execution"]
    return ex.get("requested_chunk_size", ex["chunk_size"])


@dataclass(frozen=True)
class Layout:
    """Which variants each chunk holds and which chunks a shard takes.

    Chunk ``k`` of reading ``r`` holds variants ``[k C, min((k + 1) C, n))`` of that reading
    (``n = n_points * n_scenarios``; ``C`` the manifest's ``execution.chunk_size``, the
    :func:`balanced_rows` of the request); shard ``i`` of ``count`` takes every ``count``-th
    chunk of the list ``(r, k)`` ordered by reading, then chunk.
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
    import pandas as pd
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    if missing:
        what = f"{out_dir}: the study is incomplete, " + describe_missing(Layout.of(manifest),
                                                                          missing)
        if not allow_partial:
            raise StudyError(f"{what}; run the same command again to compute them, or load "
                             "with allow_partial=True")
        mark_partial(df, what)
    return df
