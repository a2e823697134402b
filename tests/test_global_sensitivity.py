"""Global sensitivity (swarm_jax.global_sensitivity) on synthetic results tables of known
indices, the refusals of tables that are not the design, and the study configs."""

import numpy as np
import pandas as pd
import pytest

from swarm_jax import config as C
from swarm_jax import global_sensitivity as G
from swarm_jax.params import Params
from swarm_jax.space import Axis, Space

#: Ishigami (a = 7, b = 0.1) on [-pi, pi]^3: its Sobol' indices in closed form
ISHIGAMI_S1 = [0.3139, 0.4424, 0.0]
ISHIGAMI_ST = [0.5576, 0.4424, 0.2437]


def _table(space, f, n_scenarios=2):
    """A results table of ``space``'s design: one row per (point, scenario), the metric
    ``formation_error`` = f(points) +- a scenario offset that the scenario mean removes."""
    pts, _ = space.points(Params())
    n = len(next(iter(pts.values())))
    y = f(pts)
    rows = []
    for s in range(n_scenarios):
        offset = (s - (n_scenarios - 1) / 2) * 0.25
        rows.append(pd.DataFrame({"reading": "r", "point": np.arange(n),
                                  "scenario.name": f"family{s}", **pts,
                                  "formation_error": y + offset, "success": y > np.median(y)}))
    return pd.concat(rows, ignore_index=True)


def _ishigami(pts):
    x = [(pts[k] - 1.0) * 2 * np.pi - np.pi for k in ("gains.k_1j", "gains.k_2j", "gains.k_jv")]
    return np.sin(x[0]) + 7 * np.sin(x[1]) ** 2 + 0.1 * x[2] ** 4 * np.sin(x[0])


UNIT = tuple(Axis(k, 1.0, 2.0) for k in ("gains.k_1j", "gains.k_2j", "gains.k_jv"))


def test_sobol_indices_of_the_ishigami_function():
    space = Space(axes=UNIT, sampler="saltelli", n=1024, seed=0)
    si = G.sobol_indices(_table(space, _ishigami), space, metrics=("formation_error_mean",),
                         num_resamples=200)
    assert list(si["factor"]) == ["gains.k_1j", "gains.k_2j", "gains.k_jv"]
    assert (si["n_points"] == 1024 * 5).all() and (si["missing"] == 0).all()
    np.testing.assert_allclose(si["S1"], ISHIGAMI_S1, atol=0.04)
    np.testing.assert_allclose(si["ST"], ISHIGAMI_ST, atol=0.04)
    assert (si["S1_conf"] > 0).all() and (si["S1_conf"] < 0.1).all()
    again = G.sobol_indices(_table(space, _ishigami), space, metrics=("formation_error_mean",),
                            num_resamples=200)
    pd.testing.assert_frame_equal(again, si, check_exact=True)  # the intervals reproduce


def test_morris_of_a_linear_function_through_the_offset():
    """f = 2 c2 + log k_1j with c2 = c1 + delta: each elementary effect is the coefficient
    times the factor's range (log range for k_1j), exactly, with no spread."""
    axes = (Axis("gains.c1", -0.5, 2.0), Axis("gains.c2", 0.6, 3.0, offset_of="gains.c1"),
            Axis("gains.k_1j", 10.0, 250.0, log=True), Axis("gains.k_2j", 0.3, 5.0, log=True))
    space = Space(axes=axes, sampler="morris", n=10, seed=1)
    mi = G.morris_indices(_table(space, lambda p: 2 * p["gains.c2"] + np.log(p["gains.k_1j"])),
                          space, metrics=("formation_error_mean",), by_scenario=True)
    assert list(mi["factor"][:4]) == ["gains.c1", "gains.c2 - gains.c1", "gains.k_1j",
                                      "gains.k_2j"]
    assert list(dict.fromkeys(mi["scenarios"])) == ["all", "family0", "family1"]
    for _, part in mi.groupby("scenarios"):
        np.testing.assert_allclose(part["mu_star"], [5.0, 4.8, np.log(25.0), 0.0], atol=1e-9)
        np.testing.assert_allclose(part["mu"], part["mu_star"], atol=1e-9)
        np.testing.assert_allclose(part["sigma"], 0.0, atol=1e-9)


def test_escape_rate_is_the_scenario_mean_of_success():
    space = Space(axes=UNIT, sampler="saltelli", n=8)
    df = _table(space, _ishigami, n_scenarios=3)
    df.loc[df["scenario.name"] == "family0", "success"] = True
    y = G.outputs(df, space, "escape_rate", by_scenario=True)
    means = df.groupby("point")["success"].mean().to_numpy()
    assert np.array_equal(y[y["scenarios"] == "all"]["value"].to_numpy(), means)
    assert (y[y["scenarios"] == "family0"]["value"] == 1.0).all()
    si = G.sobol_indices(df, space, by_scenario=True, num_resamples=10)
    # a constant output (family0 always escapes) has no indices, said so, not a crash
    const = si[(si["scenarios"] == "family0") & (si["metric"] == "escape_rate")]
    assert const["S1"].isna().all() and (const["variance"] == 0).all()
    assert si[si["scenarios"] == "all"]["S1"].notna().all()


def test_tables_that_are_not_the_design_are_refused():
    space = Space(axes=UNIT, sampler="saltelli", n=8)
    df = _table(space, _ishigami)
    with pytest.raises(G.DesignError, match="the results hold 39 points"):
        G.sobol_indices(df[df["point"] != 5], space)
    other = Space(axes=UNIT, sampler="saltelli", n=8, seed=1)
    with pytest.raises(G.DesignError, match="gains.k_1j of the results is not the saltelli"):
        G.sobol_indices(df, other)
    with pytest.raises(G.DesignError, match="Morris screening needs the morris design"):
        G.morris_indices(df, space)
    with pytest.raises(G.DesignError, match="sampler is 'sobol': Sobol' indices need"):
        G.sobol_indices(df, Space(axes=UNIT, sampler="sobol", n=48))
    with pytest.raises(G.DesignError, match="metric 'speed': no column 'speed'"):
        G.sobol_indices(df, space, metrics=("speed",))


def _sweep(name):
    """The composed ``sweep`` node of a study config (no scenario is built: cheap)."""
    from omegaconf import OmegaConf

    cfg = C.compose("swarm_sweep", f"sweep={name}")
    return OmegaConf.to_container(cfg.sweep, resolve=True)


@pytest.mark.parametrize("name, points, scenarios", [
    ("global_sensitivity", 128 * 6, 64), ("global_sensitivity_morris", 32 * 5, 64),
    ("global_sensitivity_ci", 8 * 6, 4), ("global_sensitivity_morris_ci", 8 * 5, 4)])
def test_the_study_configs_are_designs_with_c1_below_c2(name, points, scenarios):
    sweep = _sweep(name)
    space = C.space_of(sweep["space"])
    pts, report = space.points(Params())
    assert report["sampled"] == report["feasible"] == points
    assert sum(sc.get("count") or 1 for sc in sweep["scenarios"]) == scenarios
    assert not sweep["readings"] and not sweep["reading_grid"]  # the default reading only
    assert np.all(pts["gains.c1"] < pts["gains.c2"])
    assert space.axes[1].factor == "gains.c2 - gains.c1"
    # the saltelli and morris studies sample the same box: their indices compare
    assert space.axes == C.space_of(_sweep("global_sensitivity")["space"]).axes


@pytest.mark.parametrize("override, message", [
    ("sweep.space.axes.1.offset_of=null",
     "sweep.space.sampler=saltelli: 10 of 48 design points are infeasible ({'gains.c1 must be "
     "< gains.c2 (eq. 20)': 10})"),
    ("sweep.space.n=12", "sweep.space.n must be a power of 2 for sampler saltelli"),
    ("sweep.space.axes.1.offset_of=gains.k_jv",
     "sweep.space.axes[1].offset_of: 'gains.k_jv' is not another axis of the space"),
])
def test_a_bad_design_study_is_refused_before_it_runs(override, message):
    import re

    from swarm_jax.space import SpaceError

    cfg = C.compose("swarm_sweep", "sweep=global_sensitivity_ci", override)
    with pytest.raises(SpaceError, match="^" + re.escape(message)):
        C.study(cfg)


def test_the_space_is_read_back_from_a_study_manifest(tmp_path):
    import json

    sweep = _sweep("global_sensitivity_ci")
    (tmp_path / "manifest.json").write_text(json.dumps({"definition": {"sweep": sweep}}))
    assert G.design_space(tmp_path) == C.space_of(sweep["space"])
    assert G.design_space(tmp_path / "results.parquet") == C.space_of(sweep["space"])
    with pytest.raises(G.DesignError, match="no manifest.json"):
        G.design_space(tmp_path / "elsewhere")
