"""The paper's names on the analysis' axes: the symbol, equation and unit of each gain
(:func:`axis_label`), a label for each metric, and the Table I values (the paper's point on
any pair of swept axes).

``L`` in :data:`UNITS` is the paper's length unit; the forces are accelerations, in L/s^2.
"""

from __future__ import annotations

from swarm_jax import plots as P
from swarm_jax.params import Params, flat_params

#: Table I values of every parameter (the paper's point in any pair of swept axes).
TABLE_I: dict[str, float] = flat_params(Params())

SYMBOLS: dict[str, str] = {
    "gains.k_tp": "$k_{ip}^t$", "gains.k_tv": "$k_{iv}^t$", "gains.r_tau": "$r^\\tau$",
    "gains.k_op": "$k_{kp}^{op}$", "gains.k_od": "$k_{kp}^{o\\delta}$",
    "gains.r_beta": "$r^\\beta$", "gains.k_ov": "$k_{kv}^o$", "gains.c1": "$c_1$",
    "gains.c2": "$c_2$", "gains.k_1j": "$k_{ip}^{1j}$", "gains.k_2j": "$k_{ip}^{2j}$",
    "gains.k_jv": "$k_{iv}^j$", "gains.r0": "$r_0^\\alpha$", "gains.r1": "$r_1^\\alpha$",
    "gains.r_alpha": "$r^\\alpha$",
}

METRIC_LABELS: dict[str, str] = {
    "success": "success rate (reached, no collision)",
    "escape_rate": "escape rate (fraction of scenarios reached, no collision)",
    "formation_error": "formation error, RMS of $d_{ij} - r_0$ (length unit)",
    "formation_error_mean": "mean formation error, RMS of $d_{ij} - r_0$ (length unit)",
    "final_distance": "final distance to target (length unit)",
    "shape_distortion": "shape distortion (length unit)",
    "min_pair_distance": "min robot-robot distance (length unit)",
    "min_obstacle_clearance": "min obstacle clearance (length unit)",
    "path_length": "path length (length unit)",
    "soft_target_distance": "soft distance to goal (length unit)",
    "soft_collision": "soft collision (length unit)",
}


#: Units of the gains implied by the force laws (L: length unit; the forces are L/s^2).
UNITS: dict[str, str] = {
    "gains.k_tp": "L/s$^2$", "gains.k_tv": "1/s", "gains.r_tau": "L", "gains.k_op": "L$^4$/s$^2$",
    "gains.k_od": "1/s$^2$", "gains.r_beta": "L", "gains.k_ov": "1/s", "gains.c1": "dimensionless",
    "gains.c2": "dimensionless", "gains.k_1j": "L$^2$/s", "gains.k_2j": "1/s$^2$",
    "gains.k_jv": "1/s", "gains.r0": "L", "gains.r1": "L", "gains.r_alpha": "L",
}
EQUATIONS: dict[str, str] = {
    "gains.k_tp": "10", "gains.k_tv": "9", "gains.r_tau": "10", "gains.k_op": "14",
    "gains.k_od": "14", "gains.r_beta": "12", "gains.k_ov": "11", "gains.c1": "20",
    "gains.c2": "20", "gains.k_1j": "24", "gains.k_2j": "24", "gains.k_jv": "21",
    "gains.r0": "24", "gains.r1": "25", "gains.r_alpha": "2",
}


def axis_label(name: str) -> str:
    """Axis label of a parameter: symbol, equation and unit (L = the paper's length unit)."""
    if name in SYMBOLS:
        return f"{SYMBOLS[name]} (eq. {EQUATIONS[name]}; {UNITS[name]})"
    return P._axis_label(name)
