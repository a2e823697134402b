"""``swarm-sim`` end to end, as a user runs it."""

import json
import subprocess
import sys

import pytest


def _run(tmp_path, *overrides):
    cmd = [sys.executable, "-m", "swarm_jax.cli.sim", f"hydra.run.dir={tmp_path}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_swarm_sim_writes_metrics_and_figures(tmp_path):
    r = _run(tmp_path, "scenario=paper_wall", "sim.n_steps=400", "sim.record_every=20",
             "gains.c1=0.5", "model=paper_literal", "animate=true")
    assert r.returncode == 0, r.stderr
    record = json.loads((tmp_path / "metrics.json").read_text())
    from swarm_jax.metrics import METRIC_NAMES

    assert set(record["metrics"]) == set(METRIC_NAMES)
    assert record["params"]["gains.c1"] == 0.5
    assert "link_kd=eq25_printed" in record["reading"]
    for name in ("trajectory.png", "distances.png", "animation.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert "min_pair_distance" in r.stdout


@pytest.mark.parametrize("override, message", [
    ("gains.c1=3.0", "gains.c1 must be < gains.c2"),
    ("sim.dt=-1", "sim.dt must be > 0"),
])
def test_swarm_sim_refuses_bad_input_before_compute(tmp_path, override, message):
    r = _run(tmp_path, override)
    assert r.returncode == 2
    assert message in r.stderr
    assert not (tmp_path / "metrics.json").exists()
