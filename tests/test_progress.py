"""Progress of a long single run: ``simulate(progress=...)`` reports the steps done after every
block of ``sim.metric_every`` steps, with the same bits as the run without it."""

import jax
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import scenarios as S
from swarm_jax.cli.terminal import SimulatedTime
from swarm_jax.errors import SwarmJaxError
from swarm_jax.params import Params, SimOptions

SIM = SimOptions(n_steps=120, metric_every=20, record_every=40)


def test_progress_reports_every_block_and_changes_no_bit():
    """The paper's U-trap, 120 steps in blocks of 20: ticks at 20, 40, ..., 120, and the
    metrics and the trajectory equal to the run without progress bit for bit."""
    scn = S.paper_u_trap()
    plain = sj.simulate(Params(), scn, sim=SIM)
    ticks = []
    reported = sj.simulate(Params(), scn, sim=SIM, progress=ticks.append)
    assert ticks == list(range(20, 121, 20))
    for a, b in zip(jax.tree_util.tree_leaves(plain), jax.tree_util.tree_leaves(reported),
                    strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    # without progress nothing reports (the callback is not in that program)
    sj.simulate(Params(), scn, sim=SIM)
    assert len(ticks) == 6


def test_progress_is_refused_where_it_cannot_report():
    """``vmap`` batching: a one-line error before anything is compiled."""
    with pytest.raises(SwarmJaxError, match="minor_axis"):
        sj.simulate(Params(), S.paper_u_trap(), sim=SIM, batching="vmap",
                    progress=lambda steps: None)


def test_the_bar_runs_over_simulated_time():
    """``SimulatedTime(steps, dt)`` counts seconds simulated: 120 steps of 0.05 s = 6 s."""
    bar = SimulatedTime(120, 0.05)
    bar(40)
    assert bar.bar.n == pytest.approx(2.0) and bar.bar.total == pytest.approx(6.0)
    bar(120)
    assert bar.bar.n == pytest.approx(6.0)
    bar.close()
