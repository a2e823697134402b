"""The benchmark baselines compute the simulator's equations (tiny; timing is never asserted)."""

import numpy as np
import pytest

from benchmarks import baselines as BL
from benchmarks.common import inputs
from benchmarks.roofline import peak_flops


@pytest.fixture(scope="module")
def case():
    params, scn = inputs(n_robots=4, n_obstacles=6, batch=4)
    ref, _ = BL.run_jax(params, scn, 30)
    return params, scn, ref()


def test_numpy_loop_and_batched_match_the_simulator(case):
    params, scn, (rx, ry) = case
    lx, ly = BL.run_numpy_loop(params, scn, 30, count=2)
    bx, by = BL.run_numpy_batched(params, scn, 30)
    np.testing.assert_allclose(lx, rx[:2], atol=1e-3)
    np.testing.assert_allclose(ly, ry[:2], atol=1e-3)
    np.testing.assert_allclose(bx, rx, atol=1e-3)
    np.testing.assert_allclose(by, ry, atol=1e-3)


def test_torch_batched_matches_the_simulator(case):
    pytest.importorskip("torch")
    params, scn, (rx, ry) = case
    tx, ty = BL.run_torch_batched(params, scn, 30)
    np.testing.assert_allclose(tx, rx, atol=1e-3)
    np.testing.assert_allclose(ty, ry, atol=1e-3)


def test_peak_flops_formula():
    info = {"Flags": "fma avx2 avx512f amx_tile", "CPU(s)": "2", "Thread(s) per core": "1",
            "BogoMIPS": "5200.00"}
    p = peak_flops(info)
    # 2 cores x 16 float32 lanes x 2 (FMA) x 2 units x 2.6 GHz
    assert p["peak_gflops_float32"] == pytest.approx(2 * 16 * 2 * 2 * 2.6)
    assert p["peak_gflops_float64"] == pytest.approx(p["peak_gflops_float32"] / 2)
