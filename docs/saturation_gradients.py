"""Gradients of the final distance through the actuator limits, hard clamp against smooth
saturation (``SimOptions.saturation``), with central finite differences of each rollout.

    python docs/saturation_gradients.py            # float64, 200 steps, about 2 min on 2 cores
    python docs/saturation_gradients.py --map      # the autodiff sensitivity map, hard vs smooth

Prints, for two scenes (the paper's U trap and a tiny three-robot scene whose obstacles are
sensed from the start) and two gains (``c1``, ``k_tp``), d final_distance / d gain by forward
mode and by central differences (step 1e-5), under ``saturation="hard"`` and ``"smooth"``.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)  # the differences need more than float32's digits

import jax.numpy as jnp  # noqa: E402

import swarm_jax as sj  # noqa: E402
from swarm_jax import scenarios as S  # noqa: E402
from swarm_jax.params import flat_params, replace_flat  # noqa: E402

STEPS = 200
GAINS = ("gains.c1", "gains.k_tp")
H = 1e-5


def scenes() -> dict[str, sj.Scenario]:
    f64 = jnp.float64
    return {
        "paper_u_trap": S.from_points(S.PAPER_ROBOTS_U, S.PAPER_U_OBSTACLES_CORRECTED,
                                      S.PAPER_U_TARGET, rotation=1.0, dtype=f64),
        "tiny": S.from_points([(0, 0), (5, 0), (0, 5)], [(20, 2), (20, 8)], (60, 10),
                              dtype=f64),
    }


def gradients(scn: sj.Scenario, saturation: str, steps: int = STEPS) -> dict[str, tuple]:
    """``{gain: (final distance, forward-mode derivative, central difference)}``."""
    sim = sj.SimOptions(n_steps=steps, metric_every=10, saturation=saturation)
    base = sj.Params()
    x0 = jnp.array([float(flat_params(base)[g]) for g in GAINS], jnp.float64)

    @jax.jit
    def final_distance(x):
        p = replace_flat(base, **dict(zip(GAINS, x, strict=True)))
        return sj.simulate(p, scn, sim=sim)[0].final_distance

    d0 = float(final_distance(x0))
    grad = jax.jacfwd(final_distance)(x0)
    out = {}
    for i, g in enumerate(GAINS):
        e = jnp.zeros_like(x0).at[i].set(H)
        fd = (float(final_distance(x0 + e)) - float(final_distance(x0 - e))) / (2 * H)
        out[g] = (d0, float(grad[i]), fd)
    return out


def sensitivity_map(steps: int = 2000, count: int = 8) -> None:
    """:func:`swarm_jax.sensitivity.sensitivities` on ``count`` random U-traps (seed 0) for
    ``steps`` steps, under each saturation (float64, as above)."""
    import pandas as pd

    from swarm_jax.sensitivity import sensitivities

    scn = S.make_batch(S.ScenarioSpec(), seed=0, count=count)
    scn = jax.tree_util.tree_map(
        lambda a: a.astype(jnp.float64) if jnp.issubdtype(a.dtype, jnp.floating) else a, scn)
    wrt = ("gains.c1", "gains.c2", "gains.k_tp", "gains.k_op", "gains.k_2j")
    metrics = ("final_distance", "soft_target_distance", "formation_error")
    pd.set_option("display.width", 200)
    for sat in ("hard", "smooth"):
        sim = sj.SimOptions(n_steps=steps, metric_every=10, saturation=sat)
        df = sensitivities(sj.Params(), scn, sim=sim, metrics=metrics, wrt=wrt)
        print(f"\nsaturation={sat}: {count} random U-traps, {steps} steps")
        print(df.drop(columns="differentiable").to_string(float_format=lambda v: f"{v:.4g}"))


def main() -> None:
    import sys

    if "--map" in sys.argv[1:]:
        sensitivity_map()
        return
    print(f"{STEPS} steps of 0.05 s, float64, default params and limits (v_max=2, u_max=0.25)")
    print(f"{'scene':14} {'saturation':10} {'gain':11} {'final dist':>11} {'d/dgain':>12} "
          f"{'central diff':>12}")
    for name, scn in scenes().items():
        for sat in ("hard", "smooth"):
            for g, (d0, gr, fd) in gradients(scn, sat).items():
                print(f"{name:14} {sat:10} {g:11} {d0:11.4f} {gr:12.4g} {fd:12.4g}")


if __name__ == "__main__":
    main()
