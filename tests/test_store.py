"""Stored runs (``swarm_jax.store``): trajectory <-> xarray Dataset <-> NetCDF, bit for bit."""

import math

import numpy as np
import pytest

from swarm_jax import store
from swarm_jax.params import DEFAULT_MODEL, Params, flat_params
from swarm_jax.rollout import Trajectory
from swarm_jax.scenarios import from_points


def _run(dtype=np.float32, T=7, n=3, n_obstacles=2):
    """A scenario of 3 robots with moving obstacles (2, or 3) and target and a trajectory of
    random bits (no simulation: the store only moves arrays)."""
    scn = from_points([(0, 0), (5, 1), (2, 7)], [(30, 40), (50, 60), (70, 10)][:n_obstacles],
                      (90, 80), rotation=[1.0, -1.0, 1.0][:n_obstacles],
                      target_velocity=(0.5, -0.25),
                      obstacle_velocity=[(1.0, 0.0), (0.0, -2.0), (0.5, 0.5)][:n_obstacles])
    scn = type(scn)(**{k: np.asarray(v).astype(dtype) if np.asarray(v).dtype.kind == "f"
                       else np.asarray(v) for k, v in vars(scn).items()})
    rng = np.random.default_rng(0)
    arr = lambda: rng.standard_normal((T, n)).astype(dtype) * 100  # noqa: E731
    px = arr()
    px[2, 1] = np.nan  # non-finite values survive the file too
    traj = Trajectory(t=(np.arange(1, T + 1) * 1.05).astype(dtype), px=px, py=arr(), vx=arr(),
                      vy=arr())
    return scn, traj


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_round_trip_is_bit_for_bit(tmp_path, dtype):
    scn, traj = _run(dtype)
    metrics = {"reached": True, "collisions": np.int32(2), "time_to_target": np.float32(12.5),
               "formed_time": np.float32(np.nan), "max_speed": np.float32(np.inf)}
    ds = store.trajectory_dataset(scn, traj, metrics=metrics, params=Params(),
                                  model=DEFAULT_MODEL, config="sim:\n  dt: 0.05\n",
                                  title="a run", record_every=20, source="test")
    assert ds["x"].dims == ("time", "robot") and ds["obstacle_x"].dims == ("time", "obstacle")
    store.write(ds, tmp_path / store.TRAJECTORY)
    back = store.read(tmp_path)  # a run directory reads as its trajectory.nc
    t2, s2 = store.trajectory_of(back), store.scenario_of(back)
    for f in ("t", "px", "py", "vx", "vy"):
        a, b = np.asarray(getattr(traj, f)), getattr(t2, f)
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), f
    for f, v in vars(scn).items():
        a, b = np.asarray(v), getattr(s2, f)
        assert a.dtype == b.dtype and np.array_equal(a, b), f
    # the obstacles and the target where they were at each sample (they move)
    t = np.asarray(traj.t)
    np.testing.assert_allclose(back["obstacle_y"].values[:, 1], 60 - 2.0 * t, rtol=1e-6)
    np.testing.assert_allclose(back["target_x"].values, 90 + 0.5 * t, rtol=1e-6)
    assert back["time"].attrs["units"] == "s" and back["time"].dtype == dtype
    # the attributes: config, reading and its departures, version, parameters, metrics
    assert back.attrs["config"] == "sim:\n  dt: 0.05\n" and back.attrs["record_every"] == 20
    assert store.model_of(back) == DEFAULT_MODEL
    assert back.attrs["departures"] == DEFAULT_MODEL.departures()
    assert back.attrs["swarm_jax_version"]
    assert store.params_of(back) == flat_params(Params())
    m = store.metrics_of(back)
    assert m["reached"] is True and m["collisions"] == 2 and m["time_to_target"] == 12.5
    assert math.isnan(m["formed_time"]) and m["max_speed"] == math.inf


def test_unreadable_stored_runs_are_refused_naming_the_file(tmp_path):
    with pytest.raises(store.StoreError, match="does not exist"):
        store.read(tmp_path)
    bad = tmp_path / "junk.nc"
    bad.write_bytes(b"not a netcdf file at all")
    with pytest.raises(store.StoreError, match=f"{bad}.*not a readable NetCDF"):
        store.read(bad)
    scn, traj = _run()
    ds = store.trajectory_dataset(scn, traj).drop_vars(["vx", "start_x"])
    store.write(ds, tmp_path / "partial.nc")
    with pytest.raises(store.StoreError, match=r"lacks the variables \['vx', 'start_x'\]"):
        store.read(tmp_path / "partial.nc")


def test_one_run_only():
    scn, traj = _run()
    batched = Trajectory(*(np.stack([np.asarray(x)] * 2) for x in vars(traj).values()))
    with pytest.raises(ValueError, match="one run"):
        store.trajectory_dataset(scn, batched)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("n_obstacles", [2, 3])  # 3: as many obstacles as robots
def test_write_run_writes_the_bytes_of_the_dataset(tmp_path, dtype, n_obstacles):
    """``write_run`` (SciPy's writer alone, what swarm-sim and swarm-replay use) writes the
    bytes ``write`` writes for the run's ``trajectory_dataset``: the same variables in the
    same order, the same encoding (NaN fill values, booleans as int8), the same attributes,
    extra ones included."""
    scn, traj = _run(dtype, n_obstacles=n_obstacles)
    kw = dict(metrics={"reached": True, "collisions": np.int32(2),
                       "formed_time": np.float32(np.nan), "max_speed": np.float32(np.inf)},
              params=Params(), model=DEFAULT_MODEL, config="sim:\n  dt: 0.05\n",
              title="a run", record_every=20, source="test",
              attrs={"study": "s", "variant": 3, "matches_sweep": 1})
    a = store.write(store.trajectory_dataset(scn, traj, **kw), tmp_path / "a" / "t.nc")
    b = store.write_run(tmp_path / "b" / "t.nc", scn, traj, **kw)
    assert a.read_bytes() == b.read_bytes()
    back = store.read(b)  # its checksum beside it
    assert back.attrs["study"] == "s" and back.attrs["variant"] == 3
    assert np.array_equal(back["x"].values, np.asarray(traj.px), equal_nan=True)



def test_write_run_does_not_import_xarray(tmp_path):
    """Storing a run (swarm-sim's outputs) imports neither xarray nor pandas: together they
    took longer than the rest of writing the run."""
    import subprocess
    import sys

    code = ("import sys, numpy as np; from swarm_jax import store; "
            "from swarm_jax.rollout import Trajectory; from swarm_jax.scenarios import "
            "from_points; scn = from_points([(0, 0), (5, 1)], [(30, 40)], (90, 80)); "
            "z = np.zeros((3, 2), np.float32); "
            "traj = Trajectory(t=np.arange(3, dtype=np.float32), px=z, py=z, vx=z, vy=z); "
            f"store.write_run({str(tmp_path / 't.nc')!r}, scn, traj); "
            "print(sorted(m for m in ('xarray', 'pandas') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]", out
    assert (tmp_path / "t.nc").is_file()
