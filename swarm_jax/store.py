"""Stored runs: a trajectory and its scenario as an ``xarray.Dataset``, written as NetCDF.

    ds = store.trajectory_dataset(scn, traj, metrics=m, params=p, model=model, config=yaml)
    store.write(ds, run_dir / "trajectory.nc")
    store.write_run(run_dir / "trajectory.nc", scn, traj, metrics=m, ...)  # the same bytes
    ds = store.read(run_dir / "trajectory.nc")
    scn, traj = store.scenario_of(ds), store.trajectory_of(ds)     # what the figures take

Layout of the Dataset (one run, no batch axis):

* dims ``time`` (the recorded samples), ``robot``, ``obstacle``;
* ``time (time)``: simulated time in the model's unit (seconds; sample ``j`` is the state after
  ``(j + 1) * record_every`` steps, the start is ``start_x``, ``start_y``);
* ``x, y, vx, vy (time, robot)``: positions and velocities, as the rollout recorded them;
* ``obstacle_x, obstacle_y (time, obstacle)`` and ``target_x, target_y (time)``: where the
  obstacles and the target were at each sample (they move with ``v_o``, ``v_t``, eqs. 9, 11);
* the scenario at ``t = 0``, field by field (:data:`SCENARIO_VARIABLES`), so that it is
  rebuilt exactly;
* attributes: ``config`` (the resolved config, YAML), ``model`` (the switches of the reading,
  JSON), ``reading`` and ``departures`` (:meth:`~swarm_jax.params.ModelOptions.departures`:
  the switches where it departs from the literal text), ``params`` (every parameter, JSON),
  ``metrics`` (JSON, as ``metrics.json``: NaN as ``null``, infinities as ``"inf"``),
  ``swarm_jax_version``, ``title``, ``record_every``, ``source``.

NetCDF goes through SciPy (NetCDF3, 64-bit offsets): no extra dependency; floats are stored in
their own width, so a written and read trajectory has the same bits. :func:`write_run` writes
a run without building the Dataset (without importing xarray), the bytes xarray writes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from swarm_jax.errors import SwarmJaxError
from swarm_jax.rollout import Trajectory
from swarm_jax.scenarios import Scenario

#: File name of a stored run inside its run directory.
TRAJECTORY = "trajectory.nc"
#: The NetCDF engine: SciPy's NetCDF3 writer, a dependency already.
ENGINE = "scipy"

#: Scenario field -> (variable name, dimension) in the Dataset.
SCENARIO_VARIABLES: dict[str, tuple[str, tuple[str, ...]]] = {
    "robot_x": ("start_x", ("robot",)),
    "robot_y": ("start_y", ("robot",)),
    "robot_mask": ("robot_mask", ("robot",)),
    "obstacle_x": ("obstacle_x0", ("obstacle",)),
    "obstacle_y": ("obstacle_y0", ("obstacle",)),
    "obstacle_vx": ("obstacle_vx", ("obstacle",)),
    "obstacle_vy": ("obstacle_vy", ("obstacle",)),
    "obstacle_mask": ("obstacle_mask", ("obstacle",)),
    "rotation_dir": ("rotation_dir", ("obstacle",)),
    "target_x": ("target_x0", ()),
    "target_y": ("target_y0", ()),
    "target_vx": ("target_vx", ()),
    "target_vy": ("target_vy", ()),
    "is_trap": ("is_trap", ()),
}
_STATE = {"px": "x", "py": "y", "vx": "vx", "vy": "vy"}  # Trajectory field -> variable


class StoreError(SwarmJaxError):
    """A stored run that cannot be read: missing, not NetCDF, or lacking a variable (the
    message names the file)."""


def json_value(v):
    """A metric or parameter as JSON holds it: a Python scalar, NaN as ``None``, infinities
    as ``"inf"`` / ``"-inf"`` (the encoding of ``metrics.json``)."""
    v = np.asarray(v).item()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return v


def from_json_value(v):
    """The inverse of :func:`json_value` (``None`` -> NaN, ``"inf"`` -> inf)."""
    if v is None:
        return math.nan
    if v in ("inf", "-inf"):
        return float(v)
    return v


class RunLayout(NamedTuple):
    """A stored run in NumPy (:func:`run_layout`): ``data`` and ``coords`` ``{name: (dims,
    array)}`` in the order they are written, ``units`` ``{variable: unit}``, ``attrs`` the
    file's attributes."""

    data: dict
    coords: dict
    units: dict
    attrs: dict


def run_layout(scn: Scenario, traj: Trajectory, *, metrics=None, params=None, model=None,
               config: str = "", title: str = "", record_every: int = 0, source: str = "",
               attrs: dict | None = None) -> RunLayout:
    """The run's variables and attributes in NumPy (layout in the module docstring): what
    :func:`trajectory_dataset` makes a Dataset of and :func:`write_run` writes.

    ``scn``: one scenario (leaves ``(n,)``, ``(m,)``, ``()``); ``traj``: its trajectory
    (``t (T,)``, ``px .. vy (T, n)``); ``metrics``: :class:`~swarm_jax.metrics.Metrics` or a
    dict of scalars; ``params``: :class:`~swarm_jax.params.Params` or a flat dict;
    ``model``: :class:`~swarm_jax.params.ModelOptions`; ``config``: the resolved config (YAML);
    ``attrs``: more attributes, after these.
    """
    from swarm_jax.params import flat_params

    t = np.asarray(traj.t)
    if t.ndim != 1:
        raise ValueError(f"trajectory_dataset takes one run: traj.t must be (T,), got {t.shape}")
    data = {v: (("time", "robot"), np.asarray(getattr(traj, f))) for f, v in _STATE.items()}
    for field, (name, dims) in SCENARIO_VARIABLES.items():
        data[name] = (dims, np.asarray(getattr(scn, field)))
    # where the obstacles and the target were at each sample, as the rollout moves them
    # (swarm.world_at: position + velocity * t)
    ox, oy = (np.asarray(getattr(scn, f)) for f in ("obstacle_x", "obstacle_y"))
    ovx, ovy = (np.asarray(getattr(scn, f)) for f in ("obstacle_vx", "obstacle_vy"))
    tc = t[:, None].astype(ox.dtype)
    data["obstacle_x"] = (("time", "obstacle"), ox[None] + ovx[None] * tc)
    data["obstacle_y"] = (("time", "obstacle"), oy[None] + ovy[None] * tc)
    tt = t.astype(np.asarray(scn.target_x).dtype)
    data["target_x"] = (("time",), np.asarray(scn.target_x) + np.asarray(scn.target_vx) * tt)
    data["target_y"] = (("time",), np.asarray(scn.target_y) + np.asarray(scn.target_vy) * tt)
    import swarm_jax

    top = {"title": title, "config": config, "record_every": int(record_every),
           "source": source, "swarm_jax_version": swarm_jax.__version__}
    if model is not None:
        top["model"] = json.dumps(dataclasses.asdict(model))
        top["reading"] = model.describe()
        top["departures"] = model.departures()
    if params is not None:
        flat = params if isinstance(params, dict) else flat_params(params)
        top["params"] = json.dumps({k: json_value(v) for k, v in flat.items()})
    if metrics is not None:
        m = metrics if isinstance(metrics, dict) else vars(metrics)
        top["metrics"] = json.dumps({k: json_value(v) for k, v in m.items()})
    top.update(attrs or {})
    # int32 labels: NetCDF3 has no 64-bit integers, and the round trip keeps the dtype
    coords = {"time": (("time",), t),
              "robot": (("robot",), np.arange(scn.n_robots, dtype=np.int32)),
              "obstacle": (("obstacle",), np.arange(scn.n_obstacles, dtype=np.int32))}
    units = {"time": "s"}  # "s", not "seconds": xarray would decode a timedelta
    units.update(dict.fromkeys(("x", "y", "start_x", "start_y", "obstacle_x", "obstacle_y",
                                "target_x", "target_y"), "length unit"))
    units.update(dict.fromkeys(("vx", "vy"), "length unit / s"))
    return RunLayout(data, coords, units, top)


def trajectory_dataset(scn: Scenario, traj: Trajectory, **kwargs):
    """The run as an ``xarray.Dataset`` (layout in the module docstring; the arguments are
    :func:`run_layout`'s)."""
    import xarray as xr

    lay = run_layout(scn, traj, **kwargs)
    ds = xr.Dataset(lay.data, coords=lay.coords, attrs=lay.attrs)
    for v, unit in lay.units.items():
        ds[v].attrs["units"] = unit
    return ds


def write_run(path, scn: Scenario, traj: Trajectory, **kwargs) -> Path:
    """The run written to ``path`` (arguments: :func:`run_layout`'s) as :func:`write` writes
    its :func:`trajectory_dataset`, the same bytes (tested), with SciPy's NetCDF writer alone:
    a command that stores a run need not import xarray (and pandas under it), which took
    longer than the rest of writing it."""
    lay = run_layout(scn, traj, **kwargs)
    return _sealed(path, lambda tmp: _write_netcdf3(tmp, lay))


def _write_netcdf3(path: Path, lay: RunLayout) -> None:
    """``lay`` as xarray encodes a Dataset for SciPy's NetCDF3 writer (64-bit offsets): the
    data variables in their order, then the coordinates; floats with a NaN ``_FillValue``
    after their units, booleans as int8 with a ``dtype`` attribute."""
    from scipy.io import netcdf_file

    with netcdf_file(path, mode="w", version=2) as f:
        variables = {**lay.data, **lay.coords}
        for dims, a in variables.values():  # in the order they first appear, as xarray does
            for d, size in zip(dims, np.shape(a), strict=True):
                if d not in f.dimensions:
                    f.createDimension(d, size)
        for name, (dims, a) in variables.items():
            a = np.asarray(a)
            attrs = {"units": lay.units[name]} if name in lay.units else {}
            if a.dtype == bool:
                a, attrs = a.astype(np.int8), {**attrs, "dtype": "bool"}
            elif a.dtype.kind == "f":
                attrs["_FillValue"] = a.dtype.type(np.nan)
            var = f.createVariable(name, a.dtype, dims)
            for k, v in attrs.items():
                setattr(var, k, v)
            var[...] = a
        for k, v in lay.attrs.items():
            setattr(f, k, v)


def checksum_path(path) -> Path:
    """Where the SHA-256 of a stored run lives: ``trajectory.nc.sha256`` beside it."""
    from swarm_jax.files import checksum_path as beside

    return beside(path)


def write(ds, path) -> Path:
    """Write ``ds`` to ``path`` as NetCDF, atomically (a temporary file, then a rename), and
    its SHA-256 beside it (:func:`checksum_path`), which :func:`read` verifies: a truncated or
    bit-flipped run is refused, as a study's chunks are."""
    return _sealed(path, lambda tmp: ds.to_netcdf(tmp, engine=ENGINE))


def _sealed(path, write_to) -> Path:
    """``write_to(tmp)`` into a temporary file beside ``path``, then its bytes to ``path``
    with their checksum (:func:`swarm_jax.files.write_sealed`)."""
    from swarm_jax.files import write_sealed

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write_to(tmp)
        data = tmp.read_bytes()
    except OSError as e:  # a full disk or a read-only directory: named, nothing left
        raise OSError(e.errno, e.strerror or str(e), str(path)) from None
    finally:
        tmp.unlink(missing_ok=True)
    return write_sealed(path, data)


def _verify(path: Path, data: bytes) -> None:
    """Refuse ``data`` (the bytes of ``path``) unless they match the checksum beside them."""
    from swarm_jax.files import verify

    verify(path, data, StoreError)


def read(path):
    """A stored run (``trajectory.nc``, or a run directory holding one), loaded in memory.

    Raises :class:`StoreError` naming the file when it is missing, not NetCDF, or lacks a
    variable of the layout."""
    import xarray as xr

    path = Path(path)
    if path.is_dir():
        path = path / TRAJECTORY
    if not path.is_file():
        raise StoreError(f"{path} does not exist (a run of swarm-sim with sim.record_every > 0 "
                         "stores its trajectory there)")
    import io

    data = path.read_bytes()
    if checksum_path(path).exists():  # verified before anything parses the bytes
        _verify(path, data)
    try:
        with xr.open_dataset(io.BytesIO(data), engine=ENGINE, decode_timedelta=False) as ds:
            ds = ds.load()
    except (OSError, ValueError, TypeError, IndexError, KeyError, EOFError, MemoryError,
            OverflowError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise StoreError(f"{path} is not a readable NetCDF file ({first})") from None
    _verify(path, data)  # a readable file without its checksum is refused too
    need = [*_STATE.values(), *(v for v, _ in SCENARIO_VARIABLES.values())]
    lacking = [v for v in need if v not in ds.variables]
    if lacking:
        raise StoreError(f"{path} is not a stored run: it lacks the variables {lacking}")
    return ds


def scenario_of(ds) -> Scenario:
    """The run's scenario at ``t = 0``, as it was simulated (NumPy leaves)."""
    return Scenario(**{f: np.asarray(ds[v].values) for f, (v, _) in SCENARIO_VARIABLES.items()})


def trajectory_of(ds) -> Trajectory:
    """The recorded trajectory: ``t (T,)``, ``px, py, vx, vy (T, n)`` (NumPy leaves)."""
    return Trajectory(t=np.asarray(ds["time"].values),
                      **{f: np.asarray(ds[v].values) for f, v in _STATE.items()})


def _json_attr(ds, name: str) -> dict:
    raw = ds.attrs.get(name)
    return {} if not raw else {k: from_json_value(v) for k, v in json.loads(raw).items()}


def metrics_of(ds) -> dict:
    """The run's metrics, ``{name: scalar}`` (NaN and infinities restored); ``{}`` if none."""
    return _json_attr(ds, "metrics")


def params_of(ds) -> dict:
    """The run's parameters, ``{"gains.c1": 0.7, ...}``; ``{}`` if none were stored."""
    return _json_attr(ds, "params")


def run_params(ds):
    """The run's parameters as a :class:`~swarm_jax.params.Params`: those it stored
    (:func:`params_of`) over the defaults; a stored name that is no parameter (any more) is
    left out."""
    from swarm_jax.params import PARAM_NAMES, Params, replace_flat

    return replace_flat(Params(), **{k: v for k, v in params_of(ds).items() if k in PARAM_NAMES})


def model_of(ds):
    """The run's reading (:class:`~swarm_jax.params.ModelOptions`), ``None`` if not stored."""
    from swarm_jax.params import ModelOptions

    raw = ds.attrs.get("model")
    return None if not raw else ModelOptions(**json.loads(raw))
