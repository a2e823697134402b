"""Reading sweep results: the table, shard merging, per-point summaries, labelled grids.

    df = swarm_jax.results.load("outputs/sweep/default/...")      # pandas DataFrame
    da = swarm_jax.results.load_grid(path, "escape_rate")          # readings x sets x axes
    ds = swarm_jax.results.to_dataset(df)                          # every metric, labelled
    swarm_jax.results.export(path, "study.nc")                     # ... as NetCDF (or .zarr)

A path is a study directory (its verified chunks), a multirun directory whose sub-directories
are the shards of one study (merged on the fly: refused if they belong to different studies
or layouts, or if any variant is missing or duplicated), or a ``.parquet`` file. An
incomplete study is refused with a :class:`StudyError` naming what is missing, unless
``allow_partial=True``: then the table holds what there is, ``df.attrs["partial"]`` says what
is missing and a :class:`PartialStudyWarning` is issued.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from swarm_jax import names
from swarm_jax.files import verify, write_sealed
from swarm_jax.sweep import (
    MANIFEST,
    RESULTS,
    Layout,
    StudyError,
    collect,
    describe_missing,
    id_ranges,
    mark_partial,
    parquet_bytes,
    read_manifest,
    read_parquet_bytes,
    verify_shard,
)
from swarm_jax.sweep import (
    PartialStudyWarning as PartialStudyWarning,  # re-exported: results.load warns with it
)
from swarm_jax.sweep.layout import asked_chunk_size

#: What a user tunes for: reached the target with no collision and a finite state.
SUCCESS = "success"


def shard_dirs(path: Path) -> list[Path]:
    """Sub-directories of a multirun directory that hold a sweep manifest."""
    return sorted(p.parent for p in Path(path).glob(f"*/{MANIFEST}"))


def _variant_coverage(df: pd.DataFrame, layout: Layout) -> tuple[dict, dict]:
    """From the tables' own ids: ``({reading: duplicated ids}, {reading: missing ids})``."""
    dup, missing = {}, {}
    unknown = sorted(set(df["reading"]) - set(layout.readings)) if len(df) else []
    if unknown:
        raise StudyError(f"the shards' tables hold readings {unknown} that the study has not")
    for name in layout.readings:
        v = df.loc[df["reading"] == name, "variant"].to_numpy() if len(df) else np.zeros(0, int)
        if len(v) and (v.min() < 0 or v.max() >= layout.n_per_reading):
            raise StudyError(f"the shards' tables hold variant ids outside [0, "
                             f"{layout.n_per_reading}) for reading {name!r}")
        counts = np.bincount(v.astype(np.int64), minlength=layout.n_per_reading)
        if (counts > 1).any():
            dup[name] = np.flatnonzero(counts > 1)
        if (counts == 0).any():
            missing[name] = np.flatnonzero(counts == 0)
    return dup, missing


def merge_shards(path: Path, write: bool = True, allow_partial: bool = False) -> pd.DataFrame:
    """Combine the shards under ``path`` into one table (and ``path/results.parquet``).

    Every shard must be of the same study (id) and layout (shard count, chunk size, points,
    scenarios, readings), each shard index must appear once, and every variant of every
    reading exactly once in the verified chunk tables. Raises :class:`StudyError` for a
    mismatch, a duplicate, damage, or (unless ``allow_partial``; then nothing is written) a
    missing shard, chunk or variant.
    """
    path = Path(path)
    if not path.exists():
        raise StudyError(f"{path} does not exist")
    dirs = shard_dirs(path)
    if not dirs:
        raise StudyError(f"{path} holds no shard directories (*/{MANIFEST})")
    manifests = {d: read_manifest(d) for d in dirs}
    ids = {m["study_id"] for m in manifests.values()}
    if len(ids) > 1:
        found = sorted({(m["study"], m["study_id"]) for m in manifests.values()})
        raise StudyError(f"{path}: shards of different studies cannot be merged: {found}")
    layouts = {d: Layout.of(m) for d, m in manifests.items()}
    if len({lay.signature() for lay in layouts.values()}) > 1:
        found = "; ".join(f"{d.name}: shard {lay.shard_index} of {lay.shard_count}, chunk_size "
                          f"{asked_chunk_size(manifests[d])}, {lay.n_per_reading} variants x "
                          f"{len(lay.readings)} readings" for d, lay in layouts.items())
        raise StudyError(f"{path}: shards of different layouts cannot be merged ({found}); "
                         "every shard needs the same shard.count and execution.chunk_size")
    layout = next(iter(layouts.values()))
    by_index: dict[int, list[Path]] = {}
    for d, lay in layouts.items():
        by_index.setdefault(lay.shard_index, []).append(d)
    twice = {i: ds for i, ds in by_index.items() if len(ds) > 1}
    if twice:
        raise StudyError(f"{path}: " + "; ".join(
            f"shard {i} appears {len(ds)} times ({', '.join(d.name for d in ds)})"
            for i, ds in sorted(twice.items())))
    gaps = []
    absent = sorted(set(range(layout.shard_count)) - set(by_index))
    if absent:
        gaps.append(f"shards {absent} of 0..{layout.shard_count - 1} absent")
    frames = []
    for d in dirs:
        got, missing = verify_shard(d, manifests[d])
        frames += got
        if missing:
            gaps.append(f"{d.name}: {describe_missing(layouts[d], missing)}")
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        {"reading": [], "variant": []})
    dup, lost = _variant_coverage(df, layout)
    if dup:
        raise StudyError(f"{path}: variants appear more than once: " + "; ".join(
            f"reading {r!r}: {id_ranges(v)}" for r, v in dup.items()))
    if lost:
        gaps.append("variants missing: " + "; ".join(f"reading {r!r}: {id_ranges(v)}"
                                                     for r, v in lost.items()))
    order = {name: i for i, name in enumerate(layout.readings)}
    df["_r"] = df["reading"].map(order)
    df = df.sort_values(["_r", "variant"], kind="stable", ignore_index=True).drop(columns="_r")
    if gaps:
        what = f"{path}: the study is incomplete, " + "; ".join(gaps)
        if not allow_partial:
            raise StudyError(f"{what}; run the missing shards (the same command), or load "
                             "with allow_partial=True")
        return mark_partial(df, what)
    if write:
        write_sealed(path / RESULTS, parquet_bytes(df))
    return df


#: The columns every study's table has (what the reports read): a table without one of
#: them is no study's table.
REQUIRED_COLUMNS: tuple[str, ...] = (
    "reading", "variant", "point", "scenario.name", "reached", "collisions", "nonfinite",
    "stalled", "formation_error", "time_to_target", "min_pair_distance",
)


def _sealed_table(path: Path) -> pd.DataFrame:
    """A results table read alone: checked against its checksum when it has one (the tables
    the apps write do: a flipped byte is refused, not read as another table), then for the
    columns of a study's table."""
    data = path.read_bytes()
    verify(path, data, StudyError, required=False)
    return _study_table(read_parquet_bytes(data, path), path)


def _study_table(df: pd.DataFrame, path: Path) -> pd.DataFrame:
    """``df`` if it is a study's table, else :class:`StudyError` naming ``path``."""
    lacking = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if lacking:
        raise StudyError(f"{path} is not a study's results table: it lacks the columns "
                         f"{lacking[:5]}{' ...' if len(lacking) > 5 else ''}")
    return df


def load(path, allow_partial: bool = False) -> pd.DataFrame:
    """The results table (one row per variant) of a study, as a pandas DataFrame.

    ``path``: a study directory, a multirun directory of shards, or a ``.parquet`` file (a
    directory holding only ``results.parquet`` is read as that file). Raises
    :class:`StudyError` for a path that does not exist, damaged files (named), and, unless
    ``allow_partial``, an incomplete study (what is missing is named). With ``allow_partial``
    an incomplete study's table is returned with ``df.attrs["partial"]`` set and a
    :class:`PartialStudyWarning`.
    """
    path = Path(path)
    if not path.exists():
        raise StudyError(f"{path} does not exist")
    if path.is_file():
        if path.suffix != ".parquet":
            raise StudyError(f"{path} is neither a study directory nor a .parquet file")
        return _sealed_table(path)
    if (path / MANIFEST).exists():
        return collect(path, allow_partial)
    if not shard_dirs(path) and (path / RESULTS).is_file():
        return _sealed_table(path / RESULTS)
    return merge_shards(path, write=False, allow_partial=allow_partial)


def param_columns(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if names.is_param(c)]


def swept_columns(df: pd.DataFrame) -> list[str]:
    """Parameters that take more than one value within a reading (the study's axes; a gain
    set by a reading, such as ``k_ov``, is not an axis), in column order."""
    by = df.groupby("reading") if "reading" in df.columns else None
    return [c for c in param_columns(df)
            if (by[c].nunique().max() if by is not None else df[c].nunique()) > 1]


def with_success(df: pd.DataFrame) -> pd.DataFrame:
    """The table with ``success`` (reached, no collision, finite, within the run's limits:
    the escape criterion of sweeps and search). Tables from before the limits were part of
    the model lack the column: it is derived from the others there."""
    if SUCCESS in df.columns:
        return df
    out = df.copy()
    out[SUCCESS] = out["reached"] & (out["collisions"] == 0) & ~out["nonfinite"]
    return out


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """One row per (reading, parameter point): rates over the scenarios, formation-error
    quantiles, collisions. ``escape_rate`` is the fraction of scenarios with ``success``
    (reached, no collision, finite, within the limits); ``overspeed_escape_rate`` the fraction
    that succeeded with some robot above ``metric.overspeed_factor`` x the cruise speed."""
    df = with_success(df)
    keys = ["reading", "point"]
    params = param_columns(df)
    g = df.groupby(keys, sort=True)
    out = g[params].first()
    out["n_scenarios"] = g.size()
    out["escape_rate"] = g[SUCCESS].mean()
    if "overspeed_time" in df.columns:
        # escapes that took a robot above overspeed_factor x the cruise speed (the physics
        # of an unlimited study) and variants flagged implausible (> implausible_factor x)
        fast = df[SUCCESS] & (df["overspeed_time"] > 0)
        out["overspeed_escape_rate"] = fast.groupby([df[k] for k in keys]).mean()
        out["implausible_rate"] = g["implausible"].mean()
    out["reached_rate"] = g["reached"].mean()
    out["collision_rate"] = g["collisions"].apply(lambda c: float((c > 0).mean()))
    out["stalled_rate"] = g["stalled"].mean()
    fe = g["formation_error"]
    out["formation_error_mean"] = fe.mean()
    for q in (0.1, 0.5, 0.9):
        out[f"formation_error_q{int(q * 100)}"] = fe.quantile(q)
    out["time_to_target_median"] = g["time_to_target"].median()
    out["min_pair_distance_min"] = g["min_pair_distance"].min()
    out["nonfinite"] = g["nonfinite"].sum()
    return out.reset_index()


def best_points(summary: pd.DataFrame, k: int = 5) -> pd.DataFrame:
    """Highest escape rate first, then lowest mean formation error."""
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise StudyError(f"best_points: k (rows) must be a positive integer, got {k!r}")
    return summary.sort_values(["escape_rate", "formation_error_mean"],
                               ascending=[False, True], na_position="last").head(k)


#: Columns of the results table that label a scenario (``scenario.name``: its set).
_SCENARIO_SET = "scenario.name"


def load_grid(path_or_df, metric: str = "escape_rate", axes: list[str] | None = None,
              pool_scenarios: bool = False):
    """A summary metric on the grid of swept axes, as a labelled ``xarray.DataArray``.

    ``metric``: a column of :func:`summarize` (``escape_rate``, ``formation_error_mean``...,
    over the scenarios of a cell) or of the raw table (its mean over them). The dimensions
    are ``reading`` when the table holds several readings, ``scenario.name`` (the study's
    scenario sets) when it holds several, unless ``pool_scenarios`` (then one value over
    every scenario, the sets weighted by their sizes, as in the study's summary and
    heatmap), then the swept axes (``axes``: every swept parameter, in the order given).

    Nothing else is averaged: a column that varies within a cell (a swept axis left out of
    ``axes``, limits or a model switch that differ under one reading name) is refused with a
    ``ValueError`` naming it; average explicitly instead (``grid.mean("gains.c2")``). A label
    that takes one value (the reading, its limits) is a scalar coordinate, limits and model
    switches that differ by reading are coordinates along ``reading``; ``attrs["scenarios"]``
    says what each cell is over (``"u_trap[63]"``).
    """
    import xarray as xr

    df = path_or_df if isinstance(path_or_df, pd.DataFrame) else load(path_or_df)
    swept = swept_columns(df)
    axes = list(swept if axes is None else axes)
    if not axes:
        raise ValueError("the study sweeps no parameter: there is no grid")
    unknown = [a for a in axes if a not in df.columns]
    if unknown:
        raise ValueError(f"load_grid: no column {unknown} in the table (swept: {swept})")
    split = [c for c in ("reading", _SCENARIO_SET) if c in df.columns
             and not (c == _SCENARIO_SET and pool_scenarios) and df[c].nunique() > 1]
    # what must not vary within a cell: every label but the scenarios the cell is over
    labels = [c for c in ["reading", _SCENARIO_SET, "limits", "point"] +
              [c for c in df.columns if c.startswith("model.")] + param_columns(df)
              if c in df.columns and c not in split and c not in axes
              and not (c == _SCENARIO_SET and pool_scenarios)]
    if labels:
        counts = df.groupby([*split, *axes], sort=False, dropna=False)[labels].nunique(
            dropna=False).max()
        varying = [c for c in labels if counts[c] > 1]
        varying = [c for c in varying if c != "point"] or varying  # the point: as a result
        if varying:
            left_out = [c for c in varying if c in swept]
            hint = (f"swept but not in axes: {left_out}; keep them and average explicitly "
                    "(grid.mean(...))" if left_out else
                    "labels that differ under one reading or scenario-set name")
            raise ValueError(f"load_grid: {', '.join(varying)} varies within a cell of "
                             f"{[*split, *axes]} ({hint}); nothing is averaged silently")
    sets = df.groupby(_SCENARIO_SET, sort=False).size() if _SCENARIO_SET in df.columns else None
    parts = ([(name, part) for name, part in df.groupby(_SCENARIO_SET, sort=False)]
             if _SCENARIO_SET in split else [(None, df)])
    tables = []
    for name, part in parts:
        summary = summarize(part)
        if metric not in summary.columns:
            if metric not in part.columns:
                raise KeyError(f"unknown metric {metric!r}")
            per_point = part.groupby(["reading", "point"])[metric].mean().rename(metric)
            summary = summary.merge(per_point.reset_index(), on=["reading", "point"])
        if name is not None:
            summary[_SCENARIO_SET] = name
        tables.append(summary)
    summary = pd.concat(tables, ignore_index=True)
    da = xr.DataArray.from_series(summary.set_index([*split, *axes])[metric])
    if "reading" in split:  # table order, not sorted
        da = da.reindex(reading=list(dict.fromkeys(df["reading"])))
    if _SCENARIO_SET in split:
        da = da.reindex({_SCENARIO_SET: list(sets.index)})
    for c in ["reading", "limits"] + [c for c in df.columns if c.startswith("model.")]:
        if c not in df.columns or c in split:
            continue
        if df[c].nunique(dropna=False) == 1:
            da.coords[c] = df[c].iloc[0]
        elif "reading" in split and (df.groupby("reading")[c].nunique(dropna=False) == 1).all():
            da.coords[c] = ("reading", df.groupby("reading")[c].first()
                            .reindex(da["reading"].values).to_numpy())
    if sets is not None:  # each cell is over a set's scenarios (all of them when pooled)
        cells = df.groupby(_SCENARIO_SET, sort=False)[["reading", "point"]].apply(
            lambda g: len(g.drop_duplicates()))
        da.attrs["scenarios"] = " + ".join(f"{n}[{k // cells[n]}]" for n, k in sets.items())
    da.name = metric
    return da


def _scenario_labels(df: pd.DataFrame) -> pd.Series:
    """``"u_trap[2]"``: a scenario of the study, by family name and index within it."""
    return df["scenario.name"].astype(str) + "[" + df["scenario.index"].astype(str) + "]"


def _is_grid(df: pd.DataFrame, axes: list[str]) -> bool:
    """Whether the points lie on the product of the axes' values (a grid sampler, maybe with
    points a constraint left out): distinct on the axes and filling at least half of it."""
    if not axes:
        return True
    pts = df.drop_duplicates(["reading", "point"])
    if pts.duplicated(["reading", *axes]).any():
        return False
    product = int(np.prod([df[a].nunique() for a in axes]))
    return product <= 2 * pts.groupby("reading").size().max()


def to_dataset(df: pd.DataFrame, grid: bool | None = None):
    """The results table as one ``xarray.Dataset``: every metric a variable, labelled.

    On a grid (``grid=True``, or detected when ``None``: the points lie on the product of
    the swept axes' values) the dimensions are ``reading``, every swept axis (``gains.c1``,
    ...) and ``scenario`` (``"name[index]"``); cells with no variant (points a constraint
    left out) are NaN, and there boolean and integer metrics become floats. Otherwise (random
    samplers) they are ``reading`` and ``variant`` (the table's ids), with the axes and the
    scenario labels as coordinates along ``variant``. The ids ``variant`` and ``point`` are
    variables too; the scenario labels are coordinates along ``scenario``, the model switches
    and reading-level parameters coordinates along ``reading`` (scalars where constant).
    """
    import xarray as xr

    from swarm_jax.metrics import METRIC_NAMES

    if df.empty:
        raise ValueError("to_dataset: the table is empty")
    df = df.assign(scenario=_scenario_labels(df))
    axes = swept_columns(df)
    metrics = [m for m in METRIC_NAMES if m in df.columns]
    grid = _is_grid(df, axes) if grid is None else grid
    if grid and df.duplicated(["reading", *axes, "scenario"]).any():
        raise ValueError(f"to_dataset(grid=True): the points are not distinct on the swept "
                         f"axes {axes}; use grid=False")
    dims = ["reading", *axes, "scenario"] if grid else ["reading", "variant"]
    data = [*metrics, "point"] + (["variant"] if grid else [])
    frame = df.set_index(dims)[data]
    if int(np.prod([df[d].nunique() for d in dims])) > len(frame):  # holes in the product
        frame = frame.astype({c: float for c in data if frame[c].dtype.kind in "biu"})
    ds = xr.Dataset.from_dataframe(frame)
    # table order for the labels (from_dataframe sorts them)
    ds = ds.reindex(reading=list(dict.fromkeys(df["reading"])))
    if grid:
        ds = ds.reindex(scenario=list(dict.fromkeys(df["scenario"])))
    along = {"reading": [c for c in df.columns if c.startswith("model.")] +
             [c for c in param_columns(df) if c not in axes],
             ("scenario" if grid else "variant"): [c for c in df.columns
                                                   if c.startswith("scenario.")]}
    if not grid:
        along["variant"] += axes
    for dim, cols in along.items():
        for c in cols:
            if df[c].nunique(dropna=False) == 1:
                ds.coords[c] = df[c].iloc[0]
                continue
            per = df.groupby(dim, sort=False)[c]
            if (per.nunique(dropna=False) > 1).any():  # differs across readings: 2-D
                ds[c] = xr.DataArray.from_series(df.set_index(["reading", dim])[c])
            else:
                ds.coords[c] = (dim, per.first().reindex(ds[dim].values).to_numpy())
    ds.attrs["layout"] = "grid" if grid else "variants"
    return ds


def export(path, out) -> Path:
    """Write the results of the study at ``path`` (what :func:`load` reads) as one Dataset
    (:func:`to_dataset`) to ``out``: NetCDF (SciPy's NetCDF3, no extra dependency), or Zarr
    when ``out`` ends in ``.zarr`` (needs the ``zarr`` package). The study's name, id and
    sampler are attributes. Returns ``out``."""
    path, out = Path(path), Path(out)
    df = load(path)
    manifest = None
    if path.is_dir():
        dirs = [path] if (path / MANIFEST).exists() else shard_dirs(path)
        manifest = read_manifest(dirs[0]) if dirs else None
    sampler = (manifest or {}).get("definition", {}).get("sweep", {}).get("space", {}).get(
        "sampler")
    ds = to_dataset(df, grid=None if sampler is None else sampler == "grid")
    if manifest is not None:
        ds.attrs.update({"study": manifest["study"], "study_id": manifest["study_id"],
                         "sampler": sampler or ""})
    import swarm_jax

    ds.attrs["swarm_jax_version"] = swarm_jax.__version__
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".zarr":
        try:
            import zarr  # noqa: F401
        except ImportError:
            raise StudyError(f"{out}: writing Zarr needs the zarr package (pip install zarr), "
                             "or name a .nc file") from None
        ds.to_zarr(out, mode="w")
    else:
        from swarm_jax.store import write

        write(ds, out)
    return out


def format_best(summary: pd.DataFrame, k: int = 5) -> str:
    """A short printed table of the best points."""
    best = best_points(summary, k)
    axes = [c for c in param_columns(summary) if summary[c].nunique() > 1]
    cols = ["reading", *axes, "escape_rate", "formation_error_mean", "collision_rate",
            "time_to_target_median"]
    return best[cols].to_string(index=False, float_format=lambda x: f"{x:.3g}")



def outcome_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per (reading, scenario) outcome of a study without swept axes (the interpretation
    study): reached or stalled, time to target, formation error, minimum distances."""

    def outcome(row) -> str:
        if row["nonfinite"]:
            return "diverged"
        if row["reached"]:
            return "reached" + (" (collision)" if row["collisions"] else "")
        return "stalled" if row["stalled"] else "not reached"

    out = df.assign(outcome=df.apply(outcome, axis=1))
    cols = ["reading", "scenario.name", "outcome", "time_to_target", "formation_error",
            "min_pair_distance", "min_obstacle_clearance", "collisions"]
    return out[cols].reset_index(drop=True)


def outcome_pivot(df: pd.DataFrame) -> pd.DataFrame:
    """:func:`outcome_table` compacted: one row per reading, one column per scenario
    (``reached 167 s`` / ``stalled`` / ...), then the formation error (mean over scenarios),
    the smallest robot-robot and robot-obstacle distances and the total collisions."""
    t = outcome_table(df)
    t["cell"] = [o if o != "reached" else f"reached {tt:.0f} s"
                 for o, tt in zip(t["outcome"], t["time_to_target"], strict=True)]
    order = list(dict.fromkeys(t["reading"]))
    wide = t.pivot(index="reading", columns="scenario.name", values="cell")
    wide = wide[list(dict.fromkeys(t["scenario.name"]))].reindex(order)
    g = t.groupby("reading", sort=False)
    wide["formation error"] = g["formation_error"].mean().reindex(order)
    wide["min pair dist."] = g["min_pair_distance"].min().reindex(order)
    wide["min clearance"] = g["min_obstacle_clearance"].min().reindex(order)
    wide["collisions"] = g["collisions"].sum().reindex(order)
    return wide.reset_index()


def markdown_cell(v, floatfmt: str = ".1f", missing: str = "–") -> str:
    """One cell of :func:`markdown`: a float in ``floatfmt`` (NaN as ``missing``), anything
    else as ``str``."""
    if isinstance(v, float | np.floating):
        return missing if np.isnan(v) else format(v, floatfmt)
    return str(v)


def markdown(df: pd.DataFrame, floatfmt: str = ".1f", missing: str = "–") -> str:
    """A GitHub-flavoured Markdown table of ``df`` (``pandas.DataFrame.to_markdown``, through
    tabulate), without its index: every cell :func:`markdown_cell`, numeric columns aligned
    right. The cells are formatted before tabulate sees them (``disable_numparse``), so a
    label that looks like a number (a reading ``"1e3"``) is printed as it is."""
    cells = pd.DataFrame({i: [markdown_cell(v, floatfmt, missing) for v in df[c]]
                          for i, c in enumerate(df.columns)})
    cells.columns = [str(c) for c in df.columns]
    align = ["right" if pd.api.types.is_numeric_dtype(df[c]) and not
             pd.api.types.is_bool_dtype(df[c]) else "left" for c in df.columns]
    return cells.to_markdown(index=False, tablefmt="github", disable_numparse=True,
                             colalign=align)
