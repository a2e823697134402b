"""Objectives of the search: per-point reductions of the metrics over the training scenarios.

Every function takes metric arrays shaped ``(P, S)`` (``P`` parameter points, ``S`` scenarios)
and returns ``(P,)``. They work on NumPy and JAX arrays alike (``xp`` is inferred).

* ``escape_rate``: fraction of the scenarios reached with no collision and no divergence (the
  criterion of :func:`swarm_jax.results.with_success`).
* ``formation_error``: mean of the per-scenario RMS formation error over the scenarios where it is
  finite (NaN if the formation never held anywhere).
* ``time_to_target``: mean over the reached scenarios (NaN if none).
* ``collision_rate``: fraction of the scenarios with at least one contact episode.
* ``diverged``: number of scenarios whose state stopped being finite.

The scalarised objective (minimised), with :class:`Weights`::

    J = w_escape * (1 - escape_rate)
      + w_formation * min(formation_error / formation_scale, 1)    (NaN -> 1)
      + w_time * min(time_to_target / time_scale, 1)                (NaN -> 1)
      + w_collision * collision_rate

Defaults ``w = (1, 0.5, 0.1, 0.5)``, ``formation_scale = 20`` (the paper's ``r0``: an error of a
whole neighbour distance counts 1), ``time_scale = 400 s`` (the paper's run length). A point
with any diverged scenario gets ``J = inf``: it ranks last, is counted, and is never on the
Pareto front. ``J`` lies in ``[0, 2.1]`` otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OBJECTIVE_NAMES: tuple[str, ...] = (
    "escape_rate", "formation_error", "time_to_target", "collision_rate", "diverged",
    "objective",
)


@dataclass(frozen=True)
class Weights:
    """Weights and scales of the scalarised objective (see the module docstring)."""

    escape: float = 1.0
    formation: float = 0.5
    time: float = 0.1
    collision: float = 0.5
    formation_scale: float = 20.0
    time_scale: float = 400.0

    def __post_init__(self):
        for k in ("escape", "formation", "time", "collision"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"objective.weights.{k} must be finite and >= 0, got {v}")
        for k in ("formation_scale", "time_scale"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"objective.weights.{k} must be finite and > 0, got {v}")


def _xp(x):
    """``jax.numpy`` for JAX arrays (inside a jitted search step), NumPy otherwise."""
    import jax

    return jax.numpy if isinstance(x, jax.Array) else np


def _masked_mean(xp, x, ok):
    good = ok & xp.isfinite(x)
    n = good.sum(-1)
    return xp.where(n > 0, xp.where(good, x, 0.0).sum(-1) / xp.maximum(n, 1), xp.nan)


def point_objectives(m: dict, weights: Weights = Weights()) -> dict:  # noqa: B008
    """``m``: metric name -> ``(P, S)``; returns :data:`OBJECTIVE_NAMES` -> ``(P,)``."""
    xp = _xp(m["reached"])
    nonfinite = m["nonfinite"].astype(bool)
    live = ~nonfinite
    success = m["reached"].astype(bool) & (m["collisions"] == 0) & live
    escape = success.mean(-1)
    fe = _masked_mean(xp, m["formation_error"].astype(float), live)
    ttt = _masked_mean(xp, m["time_to_target"].astype(float), live & m["reached"].astype(bool))
    col = ((m["collisions"] > 0) & live).mean(-1)
    diverged = nonfinite.sum(-1)
    return {"escape_rate": escape, "formation_error": fe, "time_to_target": ttt,
            "collision_rate": col, "diverged": diverged,
            "objective": scalarise(escape, fe, ttt, col, diverged, weights)}


def scalarise(escape, fe, ttt, col, diverged, weights: Weights = Weights()):  # noqa: B008
    """The scalarised objective ``J`` (module docstring); ``inf`` where ``diverged > 0``."""
    xp = _xp(escape)
    w = weights
    fe_n = xp.where(xp.isfinite(fe), xp.minimum(fe / w.formation_scale, 1.0), 1.0)
    t_n = xp.where(xp.isfinite(ttt), xp.minimum(ttt / w.time_scale, 1.0), 1.0)
    j = w.escape * (1 - escape) + w.formation * fe_n + w.time * t_n + w.collision * col
    return xp.where(diverged > 0, xp.inf, j)


def rank(objective) -> np.ndarray:
    """Indices best first; ``inf`` and NaN (diverged, infeasible) last, in input order."""
    o = np.asarray(objective, float)
    o = np.where(np.isnan(o), np.inf, o)
    return np.argsort(o, kind="stable")


def pareto_front(escape_rate, formation_error, valid=None) -> np.ndarray:
    """Boolean mask ``(P,)`` of the points no other point dominates on (max escape rate,
    min formation error): ``j`` dominates ``i`` if it is at least as good on both and strictly
    better on one, so points that tie on both are all kept. Points that are not ``valid``
    (diverged, infeasible) or have a non-finite value are never on the front, and dominate
    nothing. The project's one Pareto front (:func:`swarm_jax.analysis.sweeps.pareto_front` selects
    rows of a summary with it). O(P log P)."""
    e = np.asarray(escape_rate, float)
    f = np.asarray(formation_error, float)
    ok = np.isfinite(e) & np.isfinite(f)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    idx = np.flatnonzero(ok)
    front = np.zeros(len(e), bool)
    if not len(idx):
        return front
    # by formation error, then escape rate from the best: within a group of equal formation
    # error the first escape rate is the group's best; a point is on the front if it equals
    # its group's best and beats every group of smaller formation error
    order = idx[np.lexsort((-e[idx], f[idx]))]
    es, fs = e[order], f[order]
    starts = np.r_[True, fs[1:] != fs[:-1]]
    group = np.cumsum(starts) - 1
    group_best = es[starts]
    before = np.r_[-np.inf, np.maximum.accumulate(group_best)[:-1]]
    front[order] = (es == group_best[group]) & (es > before[group])
    return front
