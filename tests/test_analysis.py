"""``swarm_jax.analysis``: aggregates checked against tables worked by hand, fields against
the force laws and the invariants of the paper, runs and figures on tiny cases; the package
index re-exports every public name of its modules."""

import ast
import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swarm_jax import analysis as A
from swarm_jax import fields as F
from swarm_jax import results as R
from swarm_jax import scenarios as S
from swarm_jax.params import (
    DEFAULT_MODEL,
    ESCAPE_UNLIMITED,
    PAPER_LITERAL,
    Gains,
    Params,
    SimOptions,
    replace_flat,
)

G = Gains()


def _table() -> pd.DataFrame:
    """2 x 2 grid of (c1, c2) x 2 scenarios, results chosen by hand."""
    rows = []
    success = {  # (c1, c2, scenario) -> reached
        (0.0, 2.0, 0): True, (0.0, 2.0, 1): False,
        (0.0, 3.0, 0): True, (0.0, 3.0, 1): True,
        (1.0, 2.0, 0): False, (1.0, 2.0, 1): False,
        (1.0, 3.0, 0): True, (1.0, 3.0, 1): False,
    }
    fe = {(0.0, 2.0): 1.0, (0.0, 3.0): 2.0, (1.0, 2.0): np.nan, (1.0, 3.0): 0.5}
    base = {k: float(v) for k, v in A.TABLE_I.items()}
    for point, (c1, c2) in enumerate([(0.0, 2.0), (0.0, 3.0), (1.0, 2.0), (1.0, 3.0)]):
        for s in (0, 1):
            rows.append({
                "reading": "default", "variant": len(rows), "point": point, **base,
                "gains.c1": c1, "gains.c2": c2,
                "scenario.name": "u_trap", "scenario.index": s,
                "reached": success[(c1, c2, s)], "collisions": 0, "nonfinite": False,
                "stalled": False, "formation_error": fe[(c1, c2)] + s,
                "time_to_target": 100.0 + point, "min_pair_distance": 15.0,
            })
    return pd.DataFrame(rows)


def _public_names(module) -> list[str]:
    """Top-level functions, classes and constants that ``module``'s source defines (not
    ``plt``, which each module takes from ``swarm_jax.plots``)."""
    tree = ast.parse(Path(module.__file__).read_text())
    names = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.append(node.name)
        elif isinstance(node, ast.AnnAssign | ast.Assign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names += [t.id for t in targets if isinstance(t, ast.Name)]
    return [n for n in names if not n.startswith("_") and n != "plt"]


def test_the_package_index_re_exports_every_public_name_of_its_modules():
    modules = ["field_maps", "labels", "paper_cases", "sensitivity_map", "sweeps",
               "wall_formation"]
    assert A.__all__[:len(modules)] == modules
    seen = []
    for name in modules:
        module = importlib.import_module(f"swarm_jax.analysis.{name}")
        assert module.__doc__, f"{name} has no docstring saying what it holds"
        for n in _public_names(module):
            assert n in A.__all__, f"swarm_jax.analysis does not re-export {name}.{n}"
            assert getattr(A, n) is getattr(module, n)
            seen.append(n)
    assert sorted(seen) == sorted(A.__all__[len(modules):])  # each name once, none stale
    assert A.plt is A.sweeps.plt  # the notebooks' A.plt


def test_marginal_effects_by_hand():
    me = A.marginal_effects(_table())
    row = me[(me.axis == "gains.c1") & (me.metric == "success") & (me.value == 0.0)].iloc[0]
    # c1 = 0: scenario 0 succeeds at both c2 (1.0), scenario 1 at one of two (0.5)
    assert (row["mean"], row["min"], row["max"]) == pytest.approx((0.75, 0.5, 1.0))
    assert row["n_scenarios"] == 2
    row = me[(me.axis == "gains.c2") & (me.metric == "success") & (me.value == 2.0)].iloc[0]
    assert (row["mean"], row["min"], row["max"]) == pytest.approx((0.25, 0.0, 0.5))
    # formation error at c1 = 1: the NaN point is skipped, only c2 = 3 counts (0.5 and 1.5)
    row = me[(me.axis == "gains.c1") & (me.metric == "formation_error")
             & (me.value == 1.0)].iloc[0]
    assert (row["min"], row["max"], row["mean"]) == pytest.approx((0.5, 1.5, 1.0))
    assert set(me.axis) == {"gains.c1", "gains.c2"}


def test_pareto_front_keeps_only_undominated_points():
    s = pd.DataFrame({
        "reading": "r", "escape_rate": [1.0, 0.5, 1.0, 0.25, 0.5, 0.9],
        "formation_error_mean": [2.0, 1.0, 3.0, 0.5, 1.5, np.nan],
    })
    front = A.pareto_front(s)
    # (0.5, 0.25), (1.0, 0.5), (2.0, 1.0); 3.0/1.0 is beaten by 2.0/1.0, 1.5/0.5 by 1.0/0.5,
    # the NaN point is left out
    assert list(front.index) == [3, 1, 0]
    assert front["formation_error_mean"].is_monotonic_increasing
    assert front["escape_rate"].is_monotonic_increasing


def test_best_table_orders_by_escape_then_formation():
    summary = R.summarize(_table())
    best = A.best_table(summary, k=2)
    assert list(best["escape_rate"]) == [1.0, 0.5]
    assert (best.loc[0, "gains.c1"], best.loc[0, "gains.c2"]) == (0.0, 3.0)
    assert {"gains.c1", "gains.c2", "formation_error_q90"} <= set(best.columns)


def test_elasticities_are_relative_and_undefined_at_zero_gain():
    sens = pd.DataFrame({
        "value": [10.0, 0.5, 3.0], "n_finite": [4, 4, 4],
        "differentiable": [True, False, True],
        "gains.k_tp": [2.0, np.nan, 0.0], "gains.k_ov": [5.0, np.nan, 1.0],
    }, index=pd.Index(["final_distance", "reached", "path_length"], name="metric"))
    e = A.elasticities(sens)
    assert list(e.index) == ["final_distance", "path_length"]  # reached is not differentiable
    assert e.loc["final_distance", "gains.k_tp"] == pytest.approx(2.0 * 2.8 / 10.0)
    assert e.loc["path_length", "gains.k_tp"] == 0.0
    assert e["gains.k_ov"].isna().all()  # k_ov = 0 in Table I


def test_fields_on_a_grid_match_the_force_laws():
    X, Y = A.square_grid(60.0, n=7)
    fx, fy = A.attractive_field(X, Y, (10.0, -5.0), G)
    ex, ey = F.target_attraction(X[2, 3] - 10.0, Y[2, 3] + 5.0, G)
    assert (fx[2, 3], fy[2, 3]) == pytest.approx((float(ex), float(ey)), rel=1e-5)
    fx, fy = A.repulsive_field(X, Y, (0.0, 0.0), G)
    assert np.all(fx[np.hypot(X, Y) > G.r_beta] == 0)
    assert fx.shape == X.shape


def test_rotational_field_is_tangential_and_clockwise_for_c_or_plus_one():
    # a robot due east of the obstacle is pushed south when c_or = +1 (reading 4)
    for model in (DEFAULT_MODEL, PAPER_LITERAL):
        fx, fy = A.rotational_field(np.array([10.0]), np.array([0.0]), (0, 0), (0, 100), 1.0, G,
                                    model)
        assert fy[0] < 0 and abs(fx[0]) < 1e-6 * abs(fy[0])
        fx, fy = A.rotational_field(np.array([10.0]), np.array([0.0]), (0, 0), (0, 100), -1.0,
                                    G, model)
        assert fy[0] > 0
    X, Y = A.square_grid(25.0, n=9)
    fx, fy = A.rotational_field(X, Y, (0, 0), (100, 0), 1.0, G, DEFAULT_MODEL)
    assert np.allclose(fx * X + fy * Y, 0, atol=1e-3 * np.hypot(fx, fy).max())


def test_rotational_gain_vanishes_at_the_balance_point_only_under_vector_sum():
    sum_of_norms = ESCAPE_UNLIMITED
    bx, by = A.balance_point(G, (0, 0), (100, 0))
    assert by == 0 and -G.r_beta < bx < 0  # behind the obstacle, inside the sensing range
    # there the repulsion balances the constant pull k_tp of the far target
    d, inv, _, _ = F.unit(np.float32(-bx), np.float32(0.0))
    assert float(F.repulsive_magnitude(d, inv, G)) == pytest.approx(G.k_tp, rel=1e-2)
    lit = np.hypot(*A.rotational_field(np.array([bx]), np.array([by]), (0, 0), (100, 0), 1.0,
                                       G, PAPER_LITERAL))
    son = np.hypot(*A.rotational_field(np.array([bx]), np.array([by]), (0, 0), (100, 0), 1.0,
                                       G, sum_of_norms))
    assert lit[0] < 0.02 * son[0]
    assert son[0] > 2 * G.k_tp


def test_link_amplitude_and_its_zeros_under_each_reading():
    G = dataclasses.replace(Gains(), r_alpha=30.0)  # a wide neighbour radius shows the zeros
    assert A.link_equilibria(G, DEFAULT_MODEL) == pytest.approx([G.r0], abs=1e-2)
    a = A.link_amplitude(np.array([10.0, 25.0, 31.0]), G, DEFAULT_MODEL)
    assert a[0] > 0 > a[1]  # repulsive inside r0, attractive outside
    assert a[2] == 0  # no link beyond r_alpha
    r1 = dataclasses.replace(DEFAULT_MODEL, link_kd="eq24_zero_at_r1")
    assert np.any(np.isclose(A.link_equilibria(G, r1), G.r1, atol=1e-2))
    # eq. (25) as printed: attractive from d = 0.5 to r_alpha (its only zero is below 1)
    zeros = A.link_equilibria(G, PAPER_LITERAL)
    assert len(zeros) == 1 and zeros[0] < 1.0
    assert np.all(A.link_amplitude(np.linspace(1, 30, 50), G, PAPER_LITERAL) < 0)


def test_run_grid_matches_the_sweep_table_format_and_a_direct_rollout():
    from swarm_jax.rollout import simulate

    sim = SimOptions(n_steps=200)
    df = A.run_grid({"gains.k_2j": [0.6, 1.2], "gains.c1": [0.7, 5.0]},
                    {"u": S.paper_u_trap()}, sim=sim)
    assert len(df) == 2  # c1 = 5 > c2 = 1.8 is infeasible and left out
    assert list(df["gains.k_2j"]) == [0.6, 1.2]
    summary = R.summarize(df)
    assert len(summary) == 2 and R.swept_columns(df) == ["gains.k_2j"]
    p = dataclasses.replace(Params(), gains=dataclasses.replace(G, k_2j=0.6))
    m, _ = simulate(p, S.paper_u_trap(), DEFAULT_MODEL, sim)
    assert df.loc[0, "min_pair_distance"] == pytest.approx(float(m.min_pair_distance), rel=1e-5)
    with pytest.raises(ValueError, match="infeasible"):
        A.run_grid({"gains.c1": [5.0]}, {"u": S.paper_u_trap()}, sim=sim)


def test_load_results_reads_a_given_path(tmp_path):
    df = _table()
    df.to_parquet(tmp_path / "r.parquet")
    back, path = A.load_results(str(tmp_path / "r.parquet"))
    assert path == str(tmp_path / "r.parquet")
    pd.testing.assert_frame_equal(back, df)


@pytest.fixture(scope="module")
def short_runs():
    return A.paper_runs(n_steps=400, record_every=20)


def test_paper_runs_and_their_table(short_runs):
    assert set(short_runs) == {(c, r) for c in ("paper_u_trap", "paper_wall")
                               for r in ("default", "paper_literal")}
    run = short_runs[("paper_u_trap", "default")]
    assert run.trajectory.px.shape == (20, 4)
    assert run.trajectory.t[-1] == pytest.approx(20.0)  # 400 steps of 0.05 s
    table = A.metrics_table(short_runs)
    assert table.loc[("paper_u_trap", "paper (reported)"), "time_to_target"] == 270.0
    assert table.shape[0] == 6
    lines = A.compare_to_paper(short_runs)
    assert len(lines) == 4 and all("paper" in line for line in lines)


def _assert_labelled(fig):
    """Every plotting axes has x and y labels; every colour bar has a label."""
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            assert ax.get_ylabel() or ax.get_xlabel(), "unlabelled colour bar"
        else:
            assert ax.get_xlabel() and ax.get_ylabel(), f"unlabelled axes {ax.get_title()!r}"
    assert fig.get_size_inches()[0] * fig.dpi >= 1000  # drawn for about 1200 px wide


def test_figures_are_labelled(short_runs):
    figs = [A.plot_fig3(n=21), A.plot_fig4(n=21), A.plot_fig4(model=PAPER_LITERAL, n=21),
            A.plot_fig5(n=15), A.plot_paper_case(short_runs, "paper_wall")]
    df = _table()
    summary = R.summarize(df)
    figs += [A.plot_maps(summary, "gains.c1", "gains.c2", "escape_rate"),
             A.plot_marginal_effects(A.marginal_effects(df)), A.plot_pareto(summary)]
    e = pd.DataFrame([[0.5, -2.0], [np.nan, 30.0]], index=["final_distance", "path_length"],
                     columns=["gains.k_tp", "gains.c1"])
    figs.append(A.plot_sensitivity_map(e))
    for fig in figs:
        _assert_labelled(fig)
        A.plt.close(fig)
    n_colorbars = [sum(ax.get_label() == "<colorbar>" for ax in f.axes) for f in figs[:4]]
    assert n_colorbars == [2, 2, 2, 1]


# ------------------------------------------------------------------------------------------
# wall_formation: a hand-built run past the paper's wall


def _square_run():
    """A square of side 20 (links 1-2, 2-3, 3-4, 4-1 at r_alpha = 22) moving east at 2 per s
    along y = 188-208, through the west arm of the paper's wall between o9 (140, 180) and
    o10 (140, 210); robot 1 pulled out to (-5, -5) from its corner between 40 and 50 s, back
    between 60 and 70 s. Recorded every 0.5 s for 100 s."""
    from swarm_jax import store
    from swarm_jax.rollout import Trajectory

    t = np.arange(1, 201) * 0.5
    corner = np.array([0, 20, 20 + 20j, 20j])
    s = np.clip((t - 40) / 10, 0, 1) - np.clip((t - 60) / 10, 0, 1)  # 0 -> 1 -> 0
    z = (40 + 188j + 2 * t)[:, None] + corner[None] + np.outer(s, [-5 - 5j, 0, 0, 0])
    v = np.gradient(z, t, axis=0)
    traj = Trajectory(t=t, px=z.real, py=z.imag, vx=v.real, vy=v.imag)
    params = replace_flat(Params(), **{"gains.r_alpha": 22.0})
    return store.trajectory_dataset(S.paper_wall(), traj, params=params, model=DEFAULT_MODEL,
                                    metrics={"time_to_target": np.nan})


def test_formation_diagnosis_finds_the_break_and_the_way_through_an_arm():
    from swarm_jax.analysis.wall_formation import _crosses

    # a path through the point two segments of an arm share crosses the arm once
    arm = [140 + 150j, 140 + 180j, 140 + 210j]
    path = [130 + 180j, 150 + 180j]
    assert sum(_crosses(*path, arm[q], arm[q + 1]) for q in range(2)) == 1
    assert not _crosses(130 + 100j, 150 + 100j, arm[0], arm[1])  # below the arm's end
    ds = _square_run()
    d = A.formation_diagnosis(ds)
    assert d["formed"] == 0.5 and sorted(d["formed_links"]) == [(1, 2), (1, 4), (2, 3), (3, 4)]
    # robot 1 is 22 from both neighbours at s = 0.383 (50 s^2 + 200 s = 84): from 43.83 s
    # to 66.17 s, so the samples 44.0 to 66.0 are broken
    (b,) = d["breaks"]
    assert (b["from"], b["to"]) == (44.0, 66.5)
    assert sorted(x["pair"] for x in b["lost"]) == [(1, 2), (1, 4)]
    assert b["components"] == [[1], [2, 3, 4]]
    assert d["connected_after_formed"] == pytest.approx(155 / 200)  # never reached: to the end
    assert d["events"][(1, 2)] == [(0.5, True), (44.0, False), (66.5, True)]
    assert d["events"][(1, 3)] == []  # the diagonal, 28.3 > 22
    for r in (1, 2, 3, 4):  # through the west arm once, past the others
        assert d["sides"][r]["west arm (x = 140, y 150-240)"] == 1
        assert d["sides"][r]["east arm (x = 230, y 240-330)"] == 0
        assert d["sides"][r]["middle arm (y = 240, x 140-230)"] == 0
    assert d["sides"][3]["crossed x = 140 at y"] == pytest.approx(208.0)
    # the link's pull at r_alpha = 22 (eq. 24 with k_d = -k_1j / r0): 1.2 x 2 + 0.023
    assert d["link_pull_at_r_alpha"] == pytest.approx(2.423, abs=1e-3)
    assert d["target_surplus_at_v_max"] == pytest.approx(2.8 - 0.9 * 2.0)
    # due east but while robot 1 is pulled out (40-70 s), by 2 per s
    east = [(tt, a, v) for tt, a, v in d["heading"] if not 40 <= tt <= 70]
    assert len(east) == 8 and all(abs(a) < 1e-4 and v == pytest.approx(2.0) for _, a, v in east)
    text = A.formation_report(d)
    assert "link 1-2 lost" in text and "not connected 44-66.5 s" in text
    fig = A.plot_formation(ds, d)
    assert len(fig.axes) == 2
    A.plt.close(fig)
