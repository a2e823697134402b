"""Search: objectives, Pareto front, strategies on a tiny problem, refusals, the CLI outputs."""

import dataclasses
import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from hydra.core.global_hydra import GlobalHydra

from swarm_jax import config as C
from swarm_jax import scenarios as S
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, replace_flat
from swarm_jax.rollout import simulate
from swarm_jax.search.objectives import Weights, pareto_front, point_objectives, rank
from swarm_jax.search.problem import (
    Problem,
    SearchError,
    make_population_evaluator,
)
from swarm_jax.search.strategies import EVOSAX_MISSING, Strategy, run_search
from swarm_jax.space import Axis

SIM = SimOptions(n_steps=100, metric_every=10)
C1C2 = (Axis("gains.c1", -0.95, 3.8), Axis("gains.c2", 0.05, 4.8))


@pytest.fixture(scope="module")
def problem():
    # the link gains change the formation error within 100 steps, c1 bounds make c1 < c2 bite
    axes = (Axis("gains.k_2j", 0.1, 10.0, log=True), Axis("gains.c1", -0.95, 3.8))
    base = replace_flat(Params(), **{"gains.c2": 1.8, "gains.r_alpha": 30.0})  # linked from t = 0
    return Problem(axes=axes, base=base, scenarios=S.make_batch(S.ScenarioSpec(), 11, 2),
                   model=DEFAULT_MODEL, sim=SIM)


def _metrics(reached, collisions, nonfinite, fe, ttt):
    a = lambda x: np.asarray(x, float)  # noqa: E731
    return {"reached": a(reached), "collisions": a(collisions), "nonfinite": a(nonfinite),
            "formation_error": a(fe), "time_to_target": a(ttt)}


def test_objectives_by_hand_and_diverged_ranked_last():
    m = _metrics(reached=[[1, 1, 0, 1], [1, 1, 1, 1], [1, 1, 1, 1]],
                 collisions=[[0, 2, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]],
                 nonfinite=[[0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0]],
                 fe=[[1.0, 3.0, np.nan, 2.0], [4.0, 4.0, 4.0, 4.0], [1.0, np.nan, 1.0, 1.0]],
                 ttt=[[100, 200, np.nan, 300], [40, 40, 40, 40], [10, 10, 10, 10]])
    o = point_objectives(m, Weights())
    np.testing.assert_allclose(o["escape_rate"], [0.5, 1.0, 0.75])
    np.testing.assert_allclose(o["formation_error"], [2.0, 4.0, 1.0])
    np.testing.assert_allclose(o["time_to_target"], [200.0, 40.0, 10.0])
    np.testing.assert_allclose(o["collision_rate"], [0.25, 0.0, 0.0])
    np.testing.assert_array_equal(o["diverged"], [0, 0, 1])
    # J = (1 - escape) + 0.5 fe/20 + 0.1 t/400 + 0.5 collision_rate
    np.testing.assert_allclose(o["objective"][:2], [0.5 + 0.05 + 0.05 + 0.125,
                                                    0.0 + 0.1 + 0.01], rtol=1e-12)
    assert np.isinf(o["objective"][2])
    assert list(rank(o["objective"])) == [1, 0, 2]
    assert list(rank([np.nan, 1.0, np.inf, 0.5])) == [3, 1, 0, 2]


def test_pareto_front():
    esc = np.array([1.0, 0.9, 0.9, 0.5, 1.0, 0.2, 1.0])
    fe = np.array([3.0, 1.0, 2.0, 0.5, 3.0, 0.1, np.nan])
    valid = np.array([True, True, True, True, True, False, True])
    front = pareto_front(esc, fe, valid)
    # 2 is dominated by 1; 5 is not valid; 6 has no formation error; 0 and 4 tie (both kept)
    np.testing.assert_array_equal(front, [True, True, False, True, True, False, False])
    assert not pareto_front(esc, fe, np.zeros(7, bool)).any()


@pytest.mark.parametrize("seed", range(5))
def test_pareto_front_matches_brute_force(seed):
    """Against the definition, pair by pair (O(P^2)), on random points with many ties and
    duplicates (few distinct values), NaN and invalid points."""
    rng = np.random.default_rng(seed)
    half = 150
    esc = rng.integers(0, 6, half) / 5.0
    fe = rng.integers(0, 8, half) * 0.5
    fe[rng.random(half) < 0.05] = np.nan
    esc[rng.random(half) < 0.02] = np.inf
    valid = rng.random(half) > 0.1
    # every point twice: exact duplicates, on top of the ties of few distinct values
    esc, fe, valid = np.r_[esc, esc], np.r_[fe, fe], np.r_[valid, valid]
    ok = np.isfinite(esc) & np.isfinite(fe) & valid
    want = np.zeros(2 * half, bool)
    for i in np.flatnonzero(ok):
        want[i] = not any(esc[j] >= esc[i] and fe[j] <= fe[i] and
                          (esc[j] > esc[i] or fe[j] < fe[i]) for j in np.flatnonzero(ok))
    got = pareto_front(esc, fe, valid)
    np.testing.assert_array_equal(got, want)
    assert got.any() and np.array_equal(got[:half], got[half:])  # a front point's twin too


def test_population_in_one_call_equals_single_rollouts(problem):
    x = np.array([[1.2, 0.7], [0.3, -0.5], [5.0, 2.5]])  # the last breaks c1 < c2 = 1.8
    # a population of 8 (4 once), padded with repeats: the program the strategies of 8 points
    # below run (random, sobol, es, es_grad, evosax), not one of its own
    obj = make_population_evaluator(problem, 8)(x)
    np.testing.assert_array_equal(obj["feasible"], [True, True, False])
    assert np.isinf(obj["objective"][2]) and np.isnan(obj["escape_rate"][2])
    for i in range(2):
        p = replace_flat(problem.base, **{"gains.k_2j": x[i, 0], "gains.c1": x[i, 1]})
        m, _ = simulate(p, problem.scenarios, problem.model, problem.sim)
        fe = np.asarray(m.formation_error)
        assert obj["formation_error"][i] == pytest.approx(np.nanmean(fe), rel=1e-5)
        assert obj["escape_rate"][i] == pytest.approx(
            np.mean(np.asarray(m.reached) & (np.asarray(m.collisions) == 0)))


@pytest.mark.parametrize("strategy, budget", [
    (Strategy("grid", grid_num=3), 20),
    (Strategy("random", population=8), 20),
    (Strategy("sobol", population=8), 16),
    (Strategy("es", population=8, sigma=0.3), 24),
    (Strategy("optax", population=4, learning_rate=0.1), 12),
    (Strategy("es_grad", population=1, directions=4, sigma=0.1), 24),
])
def test_strategies_spend_budget_on_feasible_points(problem, strategy, budget):
    if strategy.name == "optax":
        # its forward-mode gradient program is its own (no other test runs it) and compiles in
        # a time that grows steeply with robots x obstacles: the same two scenes cut to their
        # first 4 obstacles compile it in about 10 s instead of 24 s. What is tested (the budget
        # spent on feasible points, c1 < c2 held, the descent iterated) does not need the trap.
        scn = problem.scenarios
        problem = dataclasses.replace(problem, scenarios=dataclasses.replace(scn, **{
            f: getattr(scn, f)[:, :4] for f in ("obstacle_x", "obstacle_y", "obstacle_vx",
                                                "obstacle_vy", "obstacle_mask", "rotation_dir")}))
    hist = run_search(problem, strategy, budget)
    df = hist.frame()
    assert strategy.min_budget(2) <= hist.evaluations <= budget
    feas = df[df["feasible"]]
    assert len(feas) == hist.evaluations
    assert (feas["gains.c1"] < 1.8).all()  # c1 < c2 held for every simulated point
    assert feas["gains.k_2j"].between(0.1, 10.0).all()
    assert feas["gains.c1"].between(-0.95, 3.8).all()
    assert np.isfinite(feas["objective"]).all()
    conv = hist.convergence()["best_objective"].to_numpy()
    assert (np.diff(conv) <= 0).all() and conv[-1] == pytest.approx(feas["objective"].min())
    if strategy.name in ("grid", "es", "optax", "es_grad"):
        assert df["round"].nunique() >= 2  # it iterated
    if strategy.name == "grid":
        assert hist.infeasible > 0  # the grid's c1 >= c2 corner was rejected, not simulated


def test_refusals_before_compute(problem):
    with pytest.raises(SearchError, match="budget=8 is below the minimum of strategy 'grid'"):
        run_search(problem, Strategy("grid", grid_num=3), 8)
    bad = Problem(axes=(Axis("gains.c1", 2.0, 3.0), Axis("gains.c2", 0.1, 1.5)),
                  base=Params(), scenarios=problem.scenarios, model=DEFAULT_MODEL, sim=SIM)
    with pytest.raises(SearchError, match="infeasible bounds"):
        run_search(bad, Strategy("sobol", population=4), 8)
    with pytest.raises(SearchError, match=r"search.population=4096 x 2 training scenarios"):
        run_search(problem, Strategy("sobol", population=4096), 4096, memory_limit_bytes=1 << 20)
    with pytest.raises(SearchError, match="search.name must be one of"):
        run_search(problem, Strategy("cmaes"), 64)


needs_evosax = pytest.mark.skipif(importlib.util.find_spec("evosax") is None,
                                  reason="evosax is the `search` extra: pip install -e '.[search]'")


@needs_evosax
@pytest.mark.parametrize("algorithm", ["CMA_ES", "SNES"])
def test_evosax_spends_the_budget_exactly_and_repeats_bit_for_bit(problem, algorithm):
    strategy = Strategy("evosax", algorithm=algorithm, population=8, sigma=0.3, seed=3)
    hist = run_search(problem, strategy, 24)
    assert hist.evaluations == 24 and len(hist.batches) == 3  # three generations of 8
    assert 0 < hist.evaluate_seconds
    df = hist.frame()
    feas = df[df["feasible"]]
    assert (feas["gains.c1"] < 1.8).all()  # resampled to c1 < c2, never simulated otherwise
    assert feas["gains.k_2j"].between(0.1, 10.0).all()
    assert np.isfinite(feas["objective"]).all()
    assert df.groupby("round")["gains.c1"].std().min() > 0  # a spread population each round
    again = run_search(problem, strategy, 24).frame()
    cols = ["round", "evaluation", "gains.k_2j", "gains.c1", "objective", "feasible"]
    assert np.array_equal(df[cols].to_numpy(float), again[cols].to_numpy(float))
    other = run_search(problem, Strategy("evosax", algorithm=algorithm, population=8,
                                         sigma=0.3, seed=4), 24).frame()
    assert not np.array_equal(df["gains.c1"].to_numpy(), other["gains.c1"].to_numpy())
    with pytest.raises(SearchError, match="budget=24 is below the minimum of strategy 'evosax'"):
        run_search(problem, Strategy("evosax", algorithm=algorithm, population=16), 24)


def test_evosax_refusals_in_one_line(problem, monkeypatch):
    """Before any compute, with or without evosax installed."""
    with pytest.raises(SearchError) as e:
        run_search(problem, Strategy("evosax", algorithm="CMAES"), 64)
    assert str(e.value) == ("search.algorithm must be one of ['CMA_ES', 'Sep_CMA_ES', 'SNES', "
                            "'xNES', 'MA_ES', 'CR_FM_NES', 'SimpleES'], got 'CMAES'")
    from swarm_jax.search import strategies as St

    monkeypatch.setattr(St.importlib.util, "find_spec", lambda name: None)  # evosax missing
    with pytest.raises(SearchError) as e:
        run_search(problem, Strategy("evosax"), 64)
    assert str(e.value) == EVOSAX_MISSING and "\n" not in EVOSAX_MISSING
    assert "pip install -e '.[search]'" in EVOSAX_MISSING


def _compose(name, overrides):
    GlobalHydra.instance().clear()
    return C.compose(name, *overrides)


TINY = ["sim.n_steps=100", "'train=[{name: tr, family: u_trap, count: 2, seed: 11}]'",
        "'heldout=[{name: ho, family: u_trap, count: 2, seed: 12}]'"]


def test_heldout_must_differ_from_train():
    from swarm_jax.search.config import build

    cfg = _compose("swarm_search", [o.strip("'") for o in TINY[:2]]
                   + ["heldout=[{name: ho, family: u_trap, count: 2, seed: 11}]"])
    with pytest.raises(SearchError, match="also in train"):
        build(cfg)
    for name in ("swarm_search", "search_trial"):  # every strategy file and the trial compose
        cfg = _compose(name, [])
        assert cfg.space.axes[0].name == "gains.c1"
    for s in ("grid", "random", "sobol", "es", "evosax", "optax", "es_grad"):
        assert _compose("swarm_search", [f"search={s}"]).search.name == s


def test_swarm_search_end_to_end_and_best_gains_load(tmp_path):
    from swarm_jax.cli.search import run

    cfg = _compose("swarm_search", [o.strip("'") for o in TINY]
                   + ["budget=8", "search.population=4", "front_top=2"])
    summary = run(cfg, tmp_path)
    for f in ("pareto.csv", "pareto.parquet", "pareto.png", "convergence.png", "heldout.csv",
              "evaluations.parquet", "summary.json", "gains/best.yaml"):
        assert (tmp_path / f).stat().st_size > 0, f
    assert summary["evaluations"] == 8
    assert {r["set"] for r in summary["heldout"]} == {"heldout", "paper_u_trap", "train"}
    sim_cfg = _compose("sim", [f"hydra.searchpath=[file://{tmp_path}]", "gains=best"])
    assert sim_cfg.gains.c1 == pytest.approx(summary["best"]["gains.c1"])
    assert sim_cfg.gains.name == "best"
    GlobalHydra.instance().clear()
    sweep_cfg = C.compose("swarm_sweep", f"hydra.searchpath=[file://{tmp_path}]", "gains=best",
                          "sweep=ci_smoke")
    assert sweep_cfg.gains.c2 == pytest.approx(summary["best"]["gains.c2"])


def test_swarm_search_cli_refuses_with_one_line(tmp_path):
    cmd = [sys.executable, "-m", "swarm_jax.cli.search", f"hydra.run.dir={tmp_path}",
           "search=grid", "budget=3"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("error: budget=3 is below the minimum")
    assert not (tmp_path / "summary.json").exists()


def test_trial_mode_scores_like_the_search(problem):
    """``swarm-sim --config-name=search_trial`` returns the same objective as the search's
    evaluator for the same point, and a fixed penalty for an infeasible one."""
    from swarm_jax.search.config import _TRIAL_CACHE, evaluate_trial

    over = [o.strip("'") for o in TINY[:2]]
    cfg = _compose("search_trial", over + ["gains.c1=0.4", "gains.c2=2.2"])
    got = evaluate_trial(cfg)
    (trial_problem, _), = _TRIAL_CACHE.values()
    p = replace_flat(trial_problem.base, **{"gains.c1": 0.4, "gains.c2": 2.2})
    m, _ = simulate(p, trial_problem.scenarios, trial_problem.model, trial_problem.sim)
    want = point_objectives({k: np.asarray(getattr(m, k))[None] for k in
                             ("reached", "collisions", "nonfinite", "formation_error",
                              "time_to_target")})
    assert got["objective"] == pytest.approx(float(want["objective"][0]), rel=1e-5)
    bad = evaluate_trial(_compose("search_trial", over + ["gains.c1=3.0", "gains.c2=2.0"]))
    assert bad == {"feasible": False, "objective": 10.0}


def test_diverged_points_rank_last_and_never_stop_a_search(problem):
    """A stand-in evaluator where half of the box diverges (objective inf, diverged > 0)."""
    from swarm_jax.search import strategies as St

    def fake(x):
        u = problem.to_unit(x)
        bad = u[:, 0] > 0.5
        j = np.where(bad, np.inf, (u[:, 0] - 0.3) ** 2 + (u[:, 1] - 0.2) ** 2)
        nan = np.full(len(x), np.nan)
        return {"escape_rate": np.where(bad, 0.0, 1.0), "formation_error": nan,
                "time_to_target": nan, "collision_rate": np.zeros(len(x)),
                "diverged": bad.astype(float), "objective": j,
                "feasible": problem.feasible(x)}

    for name, run in [("es", St._es), ("grid", St._grid), ("es_grad", St._es_grad)]:
        strategy = Strategy(name, population=8, grid_num=3, directions=2, sigma=0.2)
        hist = St.History(name, problem.names)
        run(problem, strategy, 64, fake, hist)
        df = hist.frame()
        assert (df["diverged"] > 0).any(), name  # diverged points were met and counted
        best = hist.best()
        assert np.isfinite(best["objective"]) and best["diverged"] == 0, name
        order = rank(df["objective"].to_numpy())
        assert not np.isfinite(df["objective"].to_numpy()[order[-1]])


@needs_evosax
def test_evosax_meets_diverged_points_and_still_finds_a_finite_best(problem):
    """The stand-in evaluator of the test above (half of the box diverges): evosax's
    rank-based shaping ranks ``inf`` last, so the search goes on and its best is finite."""
    from swarm_jax.search import strategies as St

    def fake(x):
        u = problem.to_unit(x)
        bad = u[:, 0] > 0.5
        return {"objective": np.where(bad, np.inf, (u[:, 0] - 0.3) ** 2 + (u[:, 1] - 0.2) ** 2),
                "escape_rate": np.ones(len(x)), "formation_error": np.full(len(x), np.nan),
                "time_to_target": np.full(len(x), np.nan), "collision_rate": np.zeros(len(x)),
                "diverged": bad.astype(float), "feasible": problem.feasible(x)}

    hist = St.History("evosax", problem.names)
    St._evosax(problem, Strategy("evosax", population=8, sigma=0.2), 64, fake, hist)
    df = hist.frame()
    assert hist.evaluations == 64 and (df["diverged"] > 0).any()
    assert np.isfinite(hist.best()["objective"])
    conv = hist.convergence()["best_objective"].to_numpy()
    assert conv[-1] < conv[0]  # it improved after meeting diverged points


def test_seed_summary_reads_the_curves_at_quarter_half_and_full_budget():
    import pandas as pd

    from swarm_jax.search.compare import best_after, seed_summary

    curves = pd.DataFrame({"strategy": ["a"] * 4 + ["a"] * 3 + ["b"] * 4,
                           "seed": [0] * 4 + [1] * 3 + [0] * 4,
                           "evaluations": [2, 4, 6, 8, 2, 4, 7, 2, 4, 6, 8],
                           "best_objective": [5.0, 4.0, 3.0, 1.0, 6.0, 2.0, 2.0,
                                              np.inf, 3.0, 3.0, 3.0]})
    runs = pd.DataFrame({"strategy": ["a", "a", "b"], "seed": [0, 1, 0],
                         "evaluations": [8, 7, 8], "rejected": [0, 1, 0],
                         "best_objective": [1.0, 2.0, 3.0], "wall_seconds": [1.0, 3.0, 2.0],
                         "strategy_seconds": [0.1, 0.5, 0.2]})
    b = best_after(curves, 3)
    assert b[("a", 0)] == 5.0 and b[("a", 1)] == 6.0 and np.isinf(b[("b", 0)])
    got = seed_summary(runs, curves, 8).set_index("strategy")
    assert got.loc["a", "J@2 median"] == 5.5 and got.loc["a", "J@4 median"] == 3.0
    assert got.loc["a", "J@8 min"] == 1.0 and got.loc["a", "J@8 max"] == 2.0
    assert got.loc["a", "evaluations (min)"] == 7 and got.loc["a", "rejected (total)"] == 1
    assert np.isinf(got.loc["b", "J@2 median"]) and got.loc["b", "wall s median"] == 2.0
    assert got.loc["a", "best of all (seeds)"] == 2 and got.loc["b", "best of all (seeds)"] == 0
    assert got.loc["a", "strategy s median"] == pytest.approx(0.3)
    assert got.loc["a", "strategy s max"] == 0.5
