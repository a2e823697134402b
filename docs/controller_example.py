"""A control law of one's own in the paper's loop: two simple laws against the paper's.

Run from the repository root::

    python docs/controller_example.py            # prints the table (Markdown)

Every law runs under the same actuator limits (the calibrated ``LIMITS["paper"]``), the same
integrator, the same 600 s and the same metrics, on a few of the default study's U-traps (the
paper's U-trap and the first random U-traps of ``sweep=default``, seed 0). The laws:

* ``paper``: eq. (8) of *Path Planning for a Formation of Autonomous Robots in an Unknown
  Environment Using Artificial Force Fields*, with its rotational field (15)-(20) (the default);
* ``plain``: the same attraction, repulsion and links without the rotational field: plain
  potential fields, which hold the swarm in the trap's pocket where the forces balance;
* ``swirl``: plain potential fields plus another escape rule, a tangential push of a fixed
  magnitude (its own param ``swirl``: 0.05, 0.2, 1) around every sensed obstacle, in the
  obstacle's rotation direction (eq. 16's ``n_or``), instead of the paper's gain that grows
  with the pull towards the target (eq. 20).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import jax.numpy as jnp
import numpy as np
import pandas as pd
from jax import lax

import swarm_jax as sj
from swarm_jax import fields as F
from swarm_jax.controller import Controller, control_input
from swarm_jax.pairwise import fold

N_RANDOM = 7  # random U-traps of the default study, with the paper's U-trap: 8 scenes


def plain_law(k, w, params, own, model):
    """Attraction (9), repulsion (14) and links (21), no rotational field: ``(n, *B)``."""
    return control_input(k, w, params.gains, dataclasses.replace(model, rotation=False))


def swirl_law(k, w, params, own, model):
    """:func:`plain_law` plus ``own["swirl"] * n_or`` for every sensed obstacle: ``(n, *B)``."""
    g = params.gains

    def push(ox, oy, omask, c_or):
        d, _, nx, ny = F.unit(k.px - ox, k.py - oy)
        c = F.sensed(d, g) & omask  # eq. (13)
        tx, ty = F.rotation_direction(nx, ny, c_or)  # eq. (16)
        s = jnp.where(c, own["swirl"], 0.0)
        return lax.complex(s * tx, s * ty)

    u = plain_law(k, w, params, own, model) + fold(push, (w.ox, w.oy, w.omask, w.c_or))
    return jnp.where(w.rmask, u, 0.0)


SWIRL = Controller("swirl", swirl_law)
LAWS = {  # the swirls share one compiled program: ``own`` is an input, not a constant
    "paper": (sj.PAPER_CONTROLLER, None),
    "plain": (Controller("plain", plain_law), None),
    "swirl 0.05": (SWIRL, {"swirl": 0.05}),
    "swirl 0.2": (SWIRL, {"swirl": 0.2}),
    "swirl 1": (SWIRL, {"swirl": 1.0}),
}


def scenes() -> sj.Scenario:
    """The paper's U-trap and the default study's first random U-traps, in one batch."""
    rnd = sj.make_batch(sj.ScenarioSpec(family="u_trap", n_robots=4, n_obstacles=16), seed=0,
                        count=N_RANDOM)
    return sj.stack([sj.paper_u_trap(), rnd])  # padded to a common size (masked entries)


def table() -> pd.DataFrame:
    """One row per law: counts over the scenes, the mean time to target of those reached,
    the wall time of its ``simulate`` (compile included, once per law)."""
    scn = scenes()
    rows = []
    for name, (ctrl, own) in LAWS.items():
        t0 = time.perf_counter()
        m, _ = sj.simulate(sj.Params(), scn, controller=ctrl, own=own)
        m = {k: np.asarray(v) for k, v in vars(m).items()}
        v = len(m["reached"])
        reached = m["reached"]
        rows.append({
            "law": name,
            "escaped": f"{int(m['escaped'].sum())}/{v}",
            "reached": f"{int(reached.sum())}/{v}",
            "mean time to target (s)": (float(np.mean(m["time_to_target"][reached]))
                                        if reached.any() else float("nan")),
            "collisions": int(m["collisions"].sum()),
            "within limits": f"{int(m['within_limits'].sum())}/{v}",
            "stalled": f"{int(m['stalled'].sum())}/{v}",
            "wall time (s)": time.perf_counter() - t0,
        })
    return pd.DataFrame(rows)


if __name__ == "__main__":
    t0 = time.perf_counter()
    print(table().to_markdown(index=False, floatfmt=".0f"))
    print(f"\n(total {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
