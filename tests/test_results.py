"""``swarm_jax.results.load_grid``: a labelled grid that averages nothing but the scenarios of
a cell, checked on tables worked by hand (two readings, two scenario sets)."""

import numpy as np
import pandas as pd
import pytest

from swarm_jax import results as R


def _table() -> pd.DataFrame:
    """2 readings x 2 x 2 grid of (c1, c2) x (1 paper case + 3 random U-traps).

    ``limited`` escapes everywhere; ``unlimited`` escapes the paper case only (1 of 4) at
    c1 = 0 and nowhere at c1 = 1. The readings differ in their limits (``sim.v_max``)."""
    rows = []
    scenarios = [("paper_u_trap", 0)] + [("u_trap", i) for i in range(3)]
    for reading, limits, v_max in (("limited", "paper", 2.0), ("unlimited", "none", np.inf)):
        for point, (c1, c2) in enumerate([(0.0, 2.0), (0.0, 3.0), (1.0, 2.0), (1.0, 3.0)]):
            for name, index in scenarios:
                ok = reading == "limited" or (c1 == 0.0 and name == "paper_u_trap")
                rows.append({
                    "reading": reading, "point": point, "limits": limits,
                    "model.obstacle_sum": "mean", "gains.c1": c1, "gains.c2": c2,
                    "gains.k_tp": 2.8, "sim.v_max": v_max,
                    "scenario.name": name, "scenario.index": index,
                    "reached": ok, "success": ok, "collisions": 0, "nonfinite": False,
                    "stalled": not ok, "formation_error": 1.0 + c2, "time_to_target": 100.0,
                    "min_pair_distance": 15.0, "max_speed": 2.0 if limits == "paper" else 9.0,
                })
    return pd.DataFrame(rows)


def test_grid_keeps_the_readings_apart():
    grid = R.load_grid(_table(), "escape_rate", pool_scenarios=True)
    assert grid.dims == ("reading", "gains.c1", "gains.c2")
    assert list(grid["reading"].values) == ["limited", "unlimited"]  # table order
    assert list(grid["limits"].values) == ["paper", "none"]  # a coordinate along reading
    assert np.array_equal(grid.sel(reading="limited").values, np.ones((2, 2)))
    # the unlimited reading escapes 1 scenario of 4 at c1 = 0, none at c1 = 1
    assert np.array_equal(grid.sel(reading="unlimited").values, [[0.25, 0.25], [0.0, 0.0]])
    assert grid.attrs["scenarios"] == "paper_u_trap[1] + u_trap[3]"


def test_grid_keeps_the_scenario_sets_apart_unless_pooled():
    grid = R.load_grid(_table(), "escape_rate")
    assert grid.dims == ("reading", "scenario.name", "gains.c1", "gains.c2")
    assert list(grid["scenario.name"].values) == ["paper_u_trap", "u_trap"]
    un = grid.sel(reading="unlimited")
    assert np.array_equal(un.sel({"scenario.name": "paper_u_trap"}).values, [[1, 1], [0, 0]])
    assert np.array_equal(un.sel({"scenario.name": "u_trap"}).values, np.zeros((2, 2)))


def test_raw_metric_is_the_mean_over_the_scenarios_of_a_cell():
    grid = R.load_grid(_table(), "max_speed", axes=["gains.c2", "gains.c1"],
                       pool_scenarios=True)
    assert grid.dims == ("reading", "gains.c2", "gains.c1")
    assert np.array_equal(grid.sel(reading="limited").values, np.full((2, 2), 2.0))
    assert np.array_equal(grid.sel(reading="unlimited").values, np.full((2, 2), 9.0))


def test_one_reading_is_a_scalar_coordinate():
    df = _table()
    grid = R.load_grid(df[df["reading"] == "limited"], pool_scenarios=True)
    assert grid.dims == ("gains.c1", "gains.c2")
    assert grid["reading"].item() == "limited" and grid["limits"].item() == "paper"


def test_a_swept_axis_left_out_is_refused_not_averaged():
    with pytest.raises(ValueError, match=r"gains\.c2 varies within a cell.*swept but not in"):
        R.load_grid(_table(), axes=["gains.c1"])
    with pytest.raises(ValueError, match="no column"):
        R.load_grid(_table(), axes=["gains.c9"])


def test_labels_that_differ_under_one_reading_name_are_refused():
    df = _table()
    other = df["reading"] == "unlimited"
    # two tables concatenated, each of a reading named "default": the limits and a model
    # switch tell them apart (a limit that differs in value would be a swept axis instead)
    df.loc[:, "reading"] = "default"
    df.loc[:, "sim.v_max"] = 2.0
    df.loc[other, "model.obstacle_sum"] = "sum"
    with pytest.raises(ValueError, match=r"limits, model.obstacle_sum varies within a cell"):
        R.load_grid(df, pool_scenarios=True)
