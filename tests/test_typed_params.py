"""Parameters cross as typed objects: a reading's Params resolved once per study, any group's
leaf read by name (an axis on ``sim.dt`` as well as on a gain), a stored run's parameters
read back as a Params. Nothing here compiles a program."""

import json

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from hydra.core.global_hydra import GlobalHydra

from swarm_jax import config as C
from swarm_jax import names, store
from swarm_jax.compiling import CompileClock
from swarm_jax.params import Params, flat_params, param_violations, replace_flat
from swarm_jax.sweep import Reading


def _compose(name, *overrides):
    GlobalHydra.instance().clear()
    return C.compose(name, *overrides)


def test_value_reads_a_leaf_of_any_group_and_refuses_other_names():
    p = replace_flat(Params(), **{"gains.c1": 0.25, "sim.dt": 0.02, "metric.goal_radius": 7.0})
    assert [names.value(p, k) for k in ("gains.c1", "sim.dt", "metric.goal_radius")] == [
        0.25, 0.02, 7.0]
    assert {k: names.value(p, k) for k in flat_params(p)} == flat_params(p)
    for bad in ("gains.nope", "scenario.name", "variant", "sim.n_steps"):
        with pytest.raises(KeyError, match=f"unknown parameter '{bad}'"):
            names.value(p, bad)


def test_the_rules_read_a_params_as_they_read_its_flat_names():
    p = replace_flat(Params(), **{"gains.c1": np.array([0.5, 3.0]), "sim.dt": -1.0})
    got, want = param_violations(p), param_violations(flat_params(p))
    assert [m for m, _ in got] == [m for m, _ in want] and len(got) >= 2
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(got, want, strict=True))


def test_a_studys_readings_are_resolved_once(monkeypatch):
    """``C.study`` and the study's limits read each reading's Params from one resolution."""
    calls = []
    real = Reading.base
    monkeypatch.setattr(Reading, "base", lambda self, base: calls.append(self.name)
                        or real(self, base))
    study = C.study(_compose("swarm_sweep", "sweep=ci_smoke",
                             "+sweep.readings=[{name: a}, {name: b, limits: none}]"))
    assert [study.limits(r) for r in study.readings] == ["paper", "none"]
    assert calls == [r.name for r in study.readings]  # once each, at construction
    for rd, p in zip(study.readings, study.reading_params, strict=True):
        assert p == real(rd, study.base) and study.params_of(rd) is p
    assert study.reading_params[1].sim.v_max == float("inf")


def test_an_invalid_reading_is_still_refused_naming_it():
    with pytest.raises(C.ConfigError, match=r"sweep.readings\[0\] \(x\): gains.c1 must be < "):
        C.study(_compose("swarm_sweep", "sweep=ci_smoke",
                         "+sweep.readings=[{name: x, gains: {c1: 5.0}}]"))


DT_AXIS = "space.axes=[{name: sim.dt, low: 0.01, high: 0.1}]"
C1_AXIS = "space.axes=[{name: gains.c1, low: 0.0, high: 1.0}]"


@pytest.mark.parametrize("over, why", [
    ([DT_AXIS, "sim.dt=0.2"], "outside its axis"),  # the axis is sim.dt, not a gain
    ([DT_AXIS, "sim.dt=0.05", "gains.c1=3.0", "gains.c2=2.0"], "c1 >= c2"),
    ([C1_AXIS, "gains.c1=0.5", "sim.dt=-0.05"], "dt <= 0"),
])
def test_a_trial_reads_a_sim_axis_from_its_params(over, why):
    """An axis on ``sim.dt`` is read from the trial's Params like a gain, and the rules read
    every group: a point outside its axis or breaking a rule is scored infeasible, before
    anything is built or compiled."""
    from swarm_jax.search.config import _TRIAL_CACHE, evaluate_trial

    cfg = _compose("search_trial", "sim.n_steps=100", *over)
    before = dict(_TRIAL_CACHE)
    assert evaluate_trial(cfg) == {"feasible": False, "objective": 10.0}, why
    assert _TRIAL_CACHE == before  # nothing built


def test_the_calibrations_row_gives_its_params_in_every_group():
    from swarm_jax import calibration as K

    row = pd.Series({"reading": "x", "gains.c1": 0.5, "sim.dt": 0.02, "sim.v_max": np.inf,
                     "metric.goal_radius": 12.0, "score": 1.0})
    p = K.params_of(row)
    assert (p.gains.c1, p.sim.dt, p.sim.v_max, p.metric.goal_radius) == (0.5, 0.02, np.inf, 12.0)
    assert p.gains.c2 == Params().gains.c2


def test_a_stored_runs_params_read_back_typed():
    stored = {**{k: v for k, v in flat_params(Params()).items() if k != "gains.r1"},
              "gains.c1": 0.3, "sim.dt": 0.01, "gains.retired": 1.0}
    ds = xr.Dataset(attrs={"params": json.dumps({k: store.json_value(v)
                                                 for k, v in stored.items()})})
    p = store.run_params(ds)
    assert (p.gains.c1, p.sim.dt, p.gains.r1) == (0.3, 0.01, Params().gains.r1)
    assert store.run_params(xr.Dataset()) == Params()


def test_the_clock_words_swarm_sweeps_line_too():
    for n, c, verb, noun in [(2, 0, "compiling 1.5 s", "compile 1.5 s"),
                             (2, 2, "loading 1.5 s", "loading 1.5 s"),
                             (3, 1, "compiling or loading 1.5 s", "compile or load 1.5 s")]:
        clock = CompileClock(seconds=1.5, programs=n, cached=c)
        assert clock.building().startswith(verb + " (")
        assert clock.building(noun=True) == noun + clock.building()[len(verb):]


def test_a_search_names_a_non_gain_axis_it_refuses():
    """The search's own check reads the axis' group through ``names``: a ``sim.dt`` axis is
    refused with its key, a gain's passes that check."""
    from swarm_jax import scenarios as S
    from swarm_jax.params import ModelOptions, SimOptions
    from swarm_jax.search.problem import Problem, SearchError, check_problem
    from swarm_jax.space import Axis

    def problem(name, low, high):
        return Problem(axes=(Axis(name, low=low, high=high),), base=Params(),
                       scenarios=S.stack([S.PAPER_CASES["paper_u_trap"]()]),
                       model=ModelOptions(), sim=SimOptions(n_steps=10))

    with pytest.raises(SearchError, match=r"search.space.axes\[0\]: only gains are searched, "
                                          r"got 'sim.dt'"):
        check_problem(problem("sim.dt", 0.01, 0.1))
    assert 0 < check_problem(problem("gains.c1", 0.0, 1.0)) <= 1
