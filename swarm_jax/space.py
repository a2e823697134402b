"""Parameter spaces: axes over any numeric parameter, samplers, constraints.

A point is a dict ``{"gains.c1": value, ...}`` over the swept names; everything not swept keeps
the base value. Samplers: ``grid`` (the product of every axis' values), ``uniform``, ``sobol``
and ``lhs`` (Latin hypercube), each on linear or log axes. Infeasible points (breaking the
parameter rules of :func:`swarm_jax.params.param_violations`, e.g. ``-1 < c1 < c2``, or a
user constraint such as ``"gains.r_alpha > gains.r0"``, an expression of the small language of
:mod:`swarm_jax.expressions`, never run as Python) are counted, reported and left out.

The designs of global sensitivity analysis (:data:`DESIGNS`, analysed by
:mod:`swarm_jax.global_sensitivity`) are SALib's: ``saltelli`` (Saltelli's cross-sampled
Sobol' sequence, ``n (D + 2)`` points for ``n`` base samples and ``D`` axes, first and total
order) and ``morris`` (``n`` one-at-a-time trajectories of ``D + 1`` points on a ``levels``
grid). Their estimators read the outputs in the design's order and need every point, so the
points keep SALib's order and an infeasible point is refused, not left out. A rule between two
axes such as ``c1 < c2`` is kept by a reparametrisation instead: an axis with
``offset_of: gains.c1`` samples the offset ``delta`` over ``[low, high]`` and runs
``gains.c2 = gains.c1 + delta``; its indices are those of ``delta``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from swarm_jax.errors import SwarmJaxError, check_seed
from swarm_jax.expressions import Expression, ExpressionError, parse
from swarm_jax.params import PARAM_NAMES, UNBOUNDED, Params, flat_params, param_violations

SAMPLERS = ("grid", "uniform", "sobol", "lhs", "saltelli", "morris")
#: The samplers whose points form a design of SALib, in its order, none left out.
DESIGNS = ("saltelli", "morris")


class SpaceError(SwarmJaxError):
    """An invalid parameter space; the message names the key."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: explicit ``values``, or ``[low, high]`` with ``num`` grid points
    (grid sampler) on a linear or ``log`` scale. With ``offset_of`` (another axis' name) the
    axis samples an offset: the parameter runs at that axis' value plus this one's."""

    name: str
    low: float | None = None
    high: float | None = None
    num: int | None = None
    log: bool = False
    values: tuple[float, ...] | None = None
    offset_of: str | None = None

    @property
    def factor(self) -> str:
        """What the axis samples: its parameter, or ``"gains.c2 - gains.c1"`` for an offset."""
        return f"{self.name} - {self.offset_of}" if self.offset_of else self.name

    def check(self, sampler: str, where: str) -> None:
        if self.name not in PARAM_NAMES:
            raise SpaceError(f"{where}.name: unknown parameter {self.name!r}; "
                             f"known: {', '.join(PARAM_NAMES)}")
        if self.values is not None:
            if len(self.values) == 0:
                raise SpaceError(f"{where}.values is empty for {self.name}")
            if not all(math.isfinite(v) or (v == math.inf and self.name in UNBOUNDED)
                       for v in self.values):
                raise SpaceError(f"{where}.values must be finite for {self.name}"
                                 + (" (or inf, no limit)" if self.name in UNBOUNDED else ""))
            if len(set(self.values)) != len(self.values):  # a point would run twice
                raise SpaceError(f"{where}.values must be distinct for {self.name}, got "
                                 f"{list(self.values)}")
            if sampler != "grid":
                raise SpaceError(f"{where}: explicit values need sampler=grid, not {sampler}")
            return
        if self.low is None or self.high is None:
            raise SpaceError(f"{where}: {self.name} needs values or both low and high")
        if not (math.isfinite(self.low) and math.isfinite(self.high)):
            raise SpaceError(f"{where}: {self.name} range must be finite")
        if self.high < self.low:
            raise SpaceError(f"{where}: {self.name} range is inverted (low={self.low} > "
                             f"high={self.high})")
        if self.log and self.low <= 0:
            raise SpaceError(f"{where}: {self.name} log axis needs low > 0, got {self.low}")
        if sampler == "grid":
            if self.num is None or self.num < 1:
                raise SpaceError(f"{where}.num must be >= 1 for a grid axis ({self.name})")
            if self.num > 1 and self.high == self.low:
                raise SpaceError(f"{where}: {self.name} range is empty (low == high) with "
                                 f"num={self.num}")

    def grid_values(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, float)
        # rounded so that a grid through 0 holds 0.0, not -1.1e-16, in tables and plots
        if self.log:
            return np.round(np.geomspace(self.low, self.high, self.num), 12) + 0.0
        return np.round(np.linspace(self.low, self.high, self.num), 12) + 0.0  # -0.0 -> 0.0

    def scale(self, u: np.ndarray) -> np.ndarray:
        """Map unit-interval samples to the axis."""
        if self.log:
            return np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class Space:
    """A sampler over axes, with constraints; ``n`` is the sample count of random samplers,
    the base sample count of ``saltelli`` and the trajectory count of ``morris``; ``levels``
    the grid levels of ``morris``."""

    axes: tuple[Axis, ...]
    sampler: str = "grid"
    n: int = 0
    seed: int = 0
    constraints: tuple[str, ...] = field(default_factory=tuple)
    levels: int = 4

    def __post_init__(self):
        where = "sweep.space"
        check_seed(f"{where}.seed", self.seed)
        if self.sampler not in SAMPLERS:
            raise SpaceError(f"{where}.sampler must be one of {list(SAMPLERS)}, "
                             f"got {self.sampler!r}")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise SpaceError(f"{where}.axes: a parameter appears twice: {names}")
        for i, a in enumerate(self.axes):
            a.check(self.sampler, f"{where}.axes[{i}]")
            if a.offset_of is None:
                continue
            of = next((b for b in self.axes if b.name == a.offset_of and b is not a), None)
            if of is None:
                raise SpaceError(f"{where}.axes[{i}].offset_of: {a.offset_of!r} is not another "
                                 f"axis of the space (axes: {names})")
            if of.offset_of is not None:
                raise SpaceError(f"{where}.axes[{i}].offset_of: {a.offset_of!r} is itself an "
                                 f"offset (of {of.offset_of}); offsets do not chain")
        if self.sampler != "grid" and self.n < 1:
            raise SpaceError(f"{where}.n (sample count) must be >= 1 for sampler "
                             f"{self.sampler}, got {self.n}")
        if self.sampler in DESIGNS and not self.axes:
            raise SpaceError(f"{where}.axes is empty: sampler {self.sampler} needs at least one "
                             f"axis")
        if self.sampler == "saltelli" and self.n & (self.n - 1):
            # the Sobol' sequence under Saltelli's scheme is balanced for 2^m base points only
            raise SpaceError(f"{where}.n must be a power of 2 for sampler saltelli (the balance "
                             f"of the Sobol' sequence), got {self.n}")
        if self.sampler == "morris" and (isinstance(self.levels, bool)
                                         or not isinstance(self.levels, int) or self.levels < 2):
            raise SpaceError(f"{where}.levels must be an integer >= 2 for sampler morris, "
                             f"got {self.levels!r}")
        if isinstance(self.constraints, str):
            raise SpaceError(f"{where}.constraints must be a list of expressions, got the "
                             f"text {self.constraints!r}")
        for c in self.constraints:
            parse_constraint(c)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    def salib_problem(self) -> dict:
        """The SALib problem of a design: one factor per axis (:attr:`Axis.factor`) on the
        unit interval, which :meth:`Axis.scale` maps to the axis (log axes: in log)."""
        return {"num_vars": len(self.axes), "names": [a.factor for a in self.axes],
                "bounds": [[0.0, 1.0]] * len(self.axes)}

    def unit_design(self) -> np.ndarray:
        """The samples of a random sampler or design in the unit cube, ``(P, D)``, in the
        sampler's order: ``saltelli`` ``P = n (D + 2)`` (SALib.sample.sobol, first and total
        order), ``morris`` ``P = n (D + 1)`` (SALib.sample.morris on ``levels`` levels)."""
        d = len(self.axes)
        if self.sampler == "grid":
            raise SpaceError("sweep.space.sampler: a grid has no unit design")
        if self.sampler == "uniform":
            return np.random.default_rng(self.seed).random((self.n, d))
        if self.sampler == "saltelli":
            from SALib.sample import sobol

            return sobol.sample(self.salib_problem(), self.n, calc_second_order=False,
                                scramble=True, seed=self.seed)
        if self.sampler == "morris":
            from SALib.sample import morris

            return morris.sample(self.salib_problem(), self.n, num_levels=self.levels,
                                 seed=self.seed)
        from scipy.stats import qmc

        engine = (qmc.Sobol(d, scramble=True, seed=self.seed) if self.sampler == "sobol"
                  else qmc.LatinHypercube(d, seed=self.seed))
        return engine.random(self.n)

    def raw_points(self) -> dict[str, np.ndarray]:
        """All sampled points before the constraints: ``{name: (P,)}``."""
        if not self.axes:
            return {}
        if self.sampler == "grid":
            grids = np.meshgrid(*(a.grid_values() for a in self.axes), indexing="ij")
            out = {a.name: g.ravel() for a, g in zip(self.axes, grids, strict=True)}
        else:
            u = self.unit_design()
            out = {a.name: a.scale(u[:, i]) for i, a in enumerate(self.axes)}
        # offsets last, from the sampled values of the axes they are offsets of (no chains)
        return {k: v + out[a.offset_of] if (a := self._axis(k)).offset_of else v
                for k, v in out.items()}

    def _axis(self, name: str) -> Axis:
        return next(a for a in self.axes if a.name == name)

    def points(self, base: Params) -> tuple[dict[str, np.ndarray], dict]:
        """Feasible points and a report ``{"sampled", "feasible", "infeasible", "reasons"}``.

        Raises :class:`SpaceError` if no point is feasible.
        """
        raw = self.raw_points()
        n = len(next(iter(raw.values()))) if raw else 1
        flat = {k: np.broadcast_to(np.asarray(v, float), (n,)) for k, v in
                flat_params(base).items()}
        flat.update(raw)
        bad = np.zeros(n, bool)
        reasons: dict[str, int] = {}
        for message, mask in param_violations(flat):
            reasons[message] = int(mask.sum())
            bad |= mask
        for c in self.constraints:
            ok = constraint_holds(c, flat, n)
            reasons[f"constraint {c!r}"] = int((~ok).sum())
            bad |= ~ok
        keep = ~bad
        report = {"sampled": int(n), "feasible": int(keep.sum()), "infeasible": int(bad.sum()),
                  "reasons": {k: v for k, v in reasons.items() if v}}
        if self.sampler in DESIGNS and bad.any():
            raise SpaceError(
                f"sweep.space.sampler={self.sampler}: {report['infeasible']} of {n} design "
                f"points are infeasible ({report['reasons']}); its estimators need every point "
                f"in order: narrow the axes, or sample a parameter as another's offset "
                f"(offset_of)")
        if not keep.any():
            raise SpaceError(f"sweep.space: no feasible point among {n} sampled; "
                             f"reasons: {report['reasons']}")
        return {k: np.asarray(v)[keep] for k, v in raw.items()}, report


CONSTRAINTS = "sweep.space.constraints"


def parse_constraint(expr: str, where: str = CONSTRAINTS) -> Expression:
    """A constraint checked against the expression language of :mod:`swarm_jax.expressions`
    over the parameter names (``gains.r_alpha > gains.r0``), and found to be a condition (it
    gives booleans at a probe point). Nothing of it is run as Python; a constraint outside the
    language is a :class:`SpaceError` naming ``where``, the expression and the construct."""
    if not isinstance(expr, str):
        raise SpaceError(f"{where}: a constraint must be text, got {type(expr).__name__} "
                         f"{expr!r}")
    return _parse_constraint(expr, where)


@functools.lru_cache(maxsize=256)
def _parse_constraint(expr: str, where: str) -> Expression:
    try:
        parsed = parse(expr, PARAM_NAMES, where)
        parsed.holds({k: np.ones(1) for k in PARAM_NAMES}, 1)
    except ExpressionError as e:
        raise SpaceError(str(e)) from None
    return parsed


def constraint_holds(expr: str, flat: dict[str, np.ndarray], size: int,
                     where: str = CONSTRAINTS) -> np.ndarray:
    """``(size,)`` bool: where the constraint ``expr`` holds over the flat parameters
    ``flat`` (``name -> (size,)`` or scalar)."""
    try:
        return parse_constraint(expr, where).holds(flat, size)
    except ExpressionError as e:
        raise SpaceError(str(e)) from None
