"""The force fields of Figs. 3-5 on a grid: the element-wise laws of :mod:`swarm_jax.fields`
at every point (:func:`attractive_field`, eq. 10; :func:`repulsive_field`, eq. 14;
:func:`rotational_field`, eqs. 15-20; :func:`link_field` and :func:`link_amplitude`, eq. 24),
where they cancel (:func:`balance_point`, :func:`link_equilibria`), and the figures
:func:`plot_fig3`, :func:`plot_fig4`, :func:`plot_fig5`.

A grid is a pair ``X, Y`` of one shape (:func:`square_grid`: ``(n, n)``); each field returns
``(Fx, Fy)`` of that shape, an acceleration (``u_i`` of eq. 1, force per unit mass) in length
unit / s^2.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from matplotlib import colors as mcolors

from swarm_jax import fields as F
from swarm_jax import plots as P
from swarm_jax.params import DEFAULT_MODEL, PAPER_LITERAL, Gains, ModelOptions

plt = P.plt

FORCE_UNIT = "length unit/s$^2$"


def square_grid(half_width: float, n: int = 81, centre=(0.0, 0.0)):
    """``X, Y`` of an ``n x n`` grid over the square of half-width ``half_width``."""
    x = np.linspace(centre[0] - half_width, centre[0] + half_width, n)
    y = np.linspace(centre[1] - half_width, centre[1] + half_width, n)
    return np.meshgrid(x, y)


def _np2(fx, fy):
    return np.asarray(fx, float), np.asarray(fy, float)


def attractive_field(X, Y, target=(0.0, 0.0), g: Gains | None = None):
    """``F_i^t`` of eq. (10) at every grid point: ``(Fx, Fy)``, shapes of ``X``."""
    g = Gains() if g is None else g
    return _np2(*F.target_attraction(jnp.asarray(X) - target[0], jnp.asarray(Y) - target[1], g))


def repulsive_field(X, Y, obstacle=(0.0, 0.0), g: Gains | None = None):
    """``F_k^op`` of eq. (14) of one obstacle at every grid point."""
    g = Gains() if g is None else g
    return _np2(*F.repulsive_force(jnp.asarray(X) - obstacle[0], jnp.asarray(Y) - obstacle[1],
                                   g))


def rotational_field(X, Y, obstacle=(0.0, 0.0), target=(100.0, 0.0), c_or: float = 1.0,
                     g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL):
    """``F_k^or`` of eqs. (15)-(20) of one obstacle, with ``F_top = F_t + F_op`` (19) from the
    target at ``target``; ``w`` under ``model.rotation_gain_norm`` (reading 5b).
    ``c_or = +1`` clockwise, ``-1`` counter-clockwise."""
    g = Gains() if g is None else g
    dx, dy = jnp.asarray(X) - obstacle[0], jnp.asarray(Y) - obstacle[1]
    ftx, fty = F.target_attraction(jnp.asarray(X) - target[0], jnp.asarray(Y) - target[1], g)
    fox, foy = F.repulsive_force(dx, dy, g)
    if model.rotation_gain_norm == "vector_sum":
        return _np2(*F.rotational_force(dx, dy, ftx + fox, fty + foy, c_or, g))
    d, _, nx, ny = F.unit(dx, dy)
    norx, nory = F.rotation_direction(nx, ny, c_or)
    dot = (ftx + fox) * norx + (fty + foy) * nory
    w = F.rotational_gain(dot, F.safe_norm(ftx, fty) + F.safe_norm(fox, foy), g)
    w = jnp.where(F.sensed(d, g) & (d > 0), w, 0.0)
    return _np2(w * norx, w * nory)


def link_field(X, Y, g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL):
    """``F_i^j`` of eq. (24) on robot i at each grid point from robot j at the origin."""
    g = Gains() if g is None else g
    return _np2(*F.link_force(jnp.asarray(X), jnp.asarray(Y), F.link_kd(g, model), g))


def link_amplitude(d, g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL) -> np.ndarray:
    """Signed amplitude of eq. (24) along ``n_i^j`` (positive: repulsive), ``c_i^j``
    applied (0 beyond ``r_alpha``)."""
    g = Gains() if g is None else g
    d = jnp.asarray(d, float)
    _, inv, _, _ = F.unit(d, jnp.zeros_like(d))
    mag = F.link_magnitude(d, inv, F.link_kd(g, model), g)
    return np.asarray(jnp.where(F.linked(d, g), mag, 0.0), float)


def link_equilibria(g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL,
                    n: int = 20001) -> np.ndarray:
    """Distances in ``(0, r_alpha]`` where the link amplitude changes sign (interpolated)."""
    g = Gains() if g is None else g
    d = np.linspace(1e-3, float(g.r_alpha), n)
    a = link_amplitude(d, g, model)
    i = np.nonzero(np.sign(a[:-1]) * np.sign(a[1:]) < 0)[0]
    return d[i] - a[i] * (d[i + 1] - d[i]) / (a[i + 1] - a[i])


def plot_field(ax, X, Y, Fx, Fy, log: bool = False, cmap: str = "viridis",
               label: str = "|F|", density: float = 1.1, vmax: float | None = None):
    """The magnitude of ``(Fx, Fy)`` as a colour map (with its colour bar; white where the
    field is 0) under black streamlines that show its direction."""
    mag = np.hypot(Fx, Fy)
    top = vmax or (mag.max() if mag.max() > 0 else 1.0)
    if log:
        norm = mcolors.LogNorm(vmin=top * 1e-3, vmax=top, clip=True)
    else:
        norm = mcolors.Normalize(vmin=0, vmax=top)
    im = ax.pcolormesh(X, Y, np.ma.masked_equal(mag, 0), norm=norm, cmap=cmap, shading="auto")
    ax.streamplot(X, Y, Fx, Fy, color="k", density=density, linewidth=0.8, arrowsize=1.1)
    ax.figure.colorbar(im, ax=ax, label=f"{label} ({FORCE_UNIT})", fraction=0.046, pad=0.03)
    ax.set_aspect("equal")
    ax.set_xlabel("x (length unit)")
    ax.set_ylabel("y (length unit)")
    ax.set_xlim(X.min(), X.max())
    ax.set_ylim(Y.min(), Y.max())
    return im


def _circle(ax, centre, r, label, c="0.3", ls="--"):
    ax.add_patch(plt.Circle(centre, r, fill=False, ec=c, ls=ls, lw=1.2))
    ax.plot([], [], c=c, ls=ls, label=label)


def plot_fig3(g: Gains | None = None, n: int = 81):
    """Fig. 3: the attractive field of the target (a) and the repulsive field of one
    obstacle (b)."""
    g = Gains() if g is None else g
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 5.6), dpi=100)
    X, Y = square_grid(2.2 * float(g.r_tau), n)
    plot_field(a, X, Y, *attractive_field(X, Y, (0, 0), g), cmap="viridis",
               label="$|F_i^t|$, eq. (10)")
    a.scatter([0], [0], marker="*", s=300, c=P.TARGET_COLOUR, edgecolors="k", zorder=5,
              label="target $p_t$")
    _circle(a, (0, 0), float(g.r_tau), f"$r^\\tau$ = {float(g.r_tau):g}: linear inside, "
            "constant outside")
    a.set_title(f"(a) attractive field of the target, $k_{{ip}}^t$ = {float(g.k_tp):g}",
                fontsize=10)
    a.legend(fontsize=8, loc="upper left", framealpha=0.9)
    X, Y = square_grid(1.3 * float(g.r_beta), n)
    plot_field(b, X, Y, *repulsive_field(X, Y, (0, 0), g), log=True, cmap="magma",
               label="$|F_k^{op}|$, eq. (14), log scale")
    b.scatter([0], [0], marker="s", s=80, c="k", zorder=5, label="obstacle $p_o$")
    _circle(b, (0, 0), float(g.r_beta), f"sensing range $r^\\beta$ = {float(g.r_beta):g} "
            "(no force outside)")
    b.set_title(f"(b) repulsive field of an obstacle, $k^{{op}}$ = {float(g.k_op):g}, "
                f"$k^{{o\\delta}}$ = {float(g.k_od):g}", fontsize=10)
    b.legend(fontsize=8, loc="upper left", framealpha=0.9)
    fig.suptitle("Fig. 3: attractive and repulsive fields (streamlines show the direction, "
                 "colour the magnitude)", fontsize=11)
    fig.tight_layout()
    return fig


def plot_fig4(g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL,
              target=(100.0, 0.0), n: int = 81):
    """Fig. 4: the clockwise (a) and counter-clockwise (b) rotational fields of one obstacle,
    with the target due east (it enters through ``F_top``, eq. 19)."""
    g = Gains() if g is None else g
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.2), dpi=100)
    X, Y = square_grid(1.3 * float(g.r_beta), n)
    fields_ = {c: rotational_field(X, Y, (0, 0), target, c, g, model) for c in (1.0, -1.0)}
    top = max(np.hypot(*f).max() for f in fields_.values())
    for ax, (c_or, (fx, fy)), tag in zip(axes, fields_.items(), "ab", strict=True):
        plot_field(ax, X, Y, fx, fy, log=True, cmap="viridis", vmax=top,
                   label="$|F_k^{or}|$, eq. (15), log scale")
        ax.scatter([0], [0], marker="s", s=80, c="k", zorder=5, label="obstacle $p_o$")
        _circle(ax, (0, 0), float(g.r_beta), f"sensing range $r^\\beta$ = {float(g.r_beta):g}")
        bx, by = balance_point(g, (0, 0), target)
        ax.scatter([bx], [by], marker="X", s=120, c="tab:red", edgecolors="w", zorder=6,
                   label="balance point $F_t + F_{op} = 0$"
                         + (": w = 0 here" if model.rotation_gain_norm == "vector_sum" else ""))
        ax.annotate("", xy=(X.max() * 0.98, 0), xytext=(X.max() * 0.7, 0),
                    arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2})
        ax.plot([], [], c="tab:red", lw=2, label=f"towards the target at {tuple(target)}")
        sense = "clockwise, $c^{or}$ = +1" if c_or > 0 else "counter-clockwise, $c^{or}$ = -1"
        ax.set_title(f"({tag}) {sense}", fontsize=10)
        ax.legend(fontsize=8, loc="upper left", framealpha=0.9)
    fig.suptitle(f"Fig. 4: rotational fields, $w = (1+c)\\,$norm of $F_t + F_{{op}}$ read as "
                 f"{model.rotation_gain_norm} (reading 5b); $c_1$ = {float(g.c1):g}, "
                 f"$c_2$ = {float(g.c2):g}\nthe seam on the line through the obstacle: $c$ "
                 "switches between $c_1$ and $c_2$ where $F_{top} \\cdot n_{or}$ changes sign",
                 fontsize=11)
    fig.tight_layout()
    return fig


def balance_point(g: Gains | None = None, obstacle=(0.0, 0.0), target=(100.0, 0.0),
                  n: int = 20001) -> tuple[float, float]:
    """Where one obstacle's repulsion cancels the target's attraction: on the far side of
    the obstacle from the target, at the distance where ``|F_op| = |F_t|`` (the local minimum
    the rotational field is for)."""
    g = Gains() if g is None else g
    o, t = np.asarray(obstacle, float), np.asarray(target, float)
    away = (o - t) / np.linalg.norm(o - t)
    d = np.linspace(1e-3, float(g.r_beta), n)
    pts = o[None] + d[:, None] * away[None]
    ftx, fty = attractive_field(pts[:, 0], pts[:, 1], target, g)
    fox, foy = repulsive_field(pts[:, 0], pts[:, 1], obstacle, g)
    k = int(np.argmin(np.hypot(ftx + fox, fty + foy)))
    return float(pts[k, 0]), float(pts[k, 1])


LINK_KD_READINGS: tuple[str, ...] = ("eq25_printed", "eq24_zero_at_r1", "zero_at_r0")


def plot_fig5(g: Gains | None = None, model: ModelOptions = DEFAULT_MODEL, n: int = 33):
    """Fig. 5: the link field around a neighbour (a, under ``model``) and its amplitude
    against distance under every ``link_kd`` reading and sign (b, reading 7)."""
    g = Gains() if g is None else g
    fig, (a, b) = plt.subplots(1, 2, figsize=(14, 7.2), dpi=100,
                               gridspec_kw={"width_ratios": [1, 1.25]})
    r_alpha, r0, r1 = float(g.r_alpha), float(g.r0), float(g.r1)
    X, Y = square_grid(1.15 * r_alpha, n)
    fx, fy = link_field(X, Y, g, model)
    d = np.hypot(X, Y)
    signed = np.where(d > 0, (fx * X + fy * Y) / np.where(d > 0, d, 1), 0.0)
    top = np.abs(signed[d > 0.5 * r1]).max()
    norm = mcolors.TwoSlopeNorm(vmin=-top, vcenter=0, vmax=top)
    keep = (d > 0.5 * r1) & (d <= r_alpha)
    u = np.where(keep, fx / np.maximum(np.hypot(fx, fy), 1e-12), np.nan)
    v = np.where(keep, fy / np.maximum(np.hypot(fx, fy), 1e-12), np.nan)
    q = a.quiver(X, Y, u, v, np.clip(signed, -top, top), cmap="coolwarm", norm=norm,
                 scale=30, width=0.004)
    fig.colorbar(q, ax=a, label=f"radial component of $F_i^j$ ({FORCE_UNIT});\n"
                 "red: repulsive, blue: attractive (clipped)", fraction=0.046, pad=0.03)
    a.scatter([0], [0], marker="o", s=120, c="k", zorder=5, label="neighbour robot j")
    _circle(a, (0, 0), r0, f"$r_0^\\alpha$ = {r0:g} (desired distance)", c="k")
    _circle(a, (0, 0), r_alpha, f"$r^\\alpha$ = {r_alpha:g} (links end)", c="0.5", ls=":")
    for deq in link_equilibria(g, model):
        _circle(a, (0, 0), deq, f"zero of the force, d = {deq:.1f}", c="tab:green", ls="-")
    a.set_aspect("equal")
    a.set_xlim(X.min(), X.max())
    a.set_ylim(Y.min(), Y.max())
    a.set_xlabel("x of robot i relative to j (length unit)")
    a.set_ylabel("y of robot i relative to j (length unit)")
    a.set_title(f"(a) link field on robot i, reading link_kd = {model.link_kd}, "
                f"sign = {model.link_kd_sign}", fontsize=10)
    a.legend(fontsize=7, loc="upper left", framealpha=0.9)

    dd = np.linspace(0.5, 1.25 * r_alpha, 600)
    for k, reading in enumerate(LINK_KD_READINGS):
        for sign, ls in (("force", "-"), ("potential", "--")):
            m = dataclasses.replace(model, link_kd=reading, link_kd_sign=sign)
            kd = float(F.link_kd(g, m))
            tag = " (this model)" if (reading, sign) == (model.link_kd, model.link_kd_sign) else ""
            lit = (" (paper literal)" if (reading, sign) == (PAPER_LITERAL.link_kd,
                                                            PAPER_LITERAL.link_kd_sign) else "")
            b.plot(dd, link_amplitude(dd, g, m), c=f"C{k}", ls=ls, lw=2 if tag else 1.3,
                   label=f"{reading}, {sign} sign: $k_d$ = {kd:.3g}{tag}{lit}")
            for deq in link_equilibria(g, m):
                b.scatter([deq], [0], c=f"C{k}", s=40, zorder=5, edgecolors="k")
    b.axhline(0, c="k", lw=0.8)
    b.axvline(r1, c="0.4", ls="-.", lw=1, label=f"$r_1^\\alpha$ = {r1:g}")
    b.axvline(r0, c="k", ls="--", lw=1, label=f"$r_0^\\alpha$ = {r0:g} (desired)")
    b.axvline(r_alpha, c="0.5", ls=":", lw=1, label=f"$r^\\alpha$ = {r_alpha:g} (no link beyond)")
    b.set_ylim(-45, 45)  # linear, so that signs, zeros and slopes read at a glance
    b.text(0.99, 0.98, "clipped: every reading rises towards $\\pm 10^3$ as d $\\to$ 0",
           transform=b.transAxes, ha="right", va="top", fontsize=8, color="0.3")
    b.set_xlim(0, dd.max())
    b.set_xlabel("distance $d_i^j$ between robots i and j (length unit)")
    b.set_ylabel(f"amplitude of $F_i^j$ along $n_i^j$ ({FORCE_UNIT})\n"
                 "> 0 repulsive, < 0 attractive")
    b.set_title("(b) amplitude under each reading of $k_d$ (dots: zeros of the force)",
                fontsize=10)
    b.grid(alpha=0.3)
    b.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.45, -0.14), ncol=2)
    fig.suptitle("Fig. 5: the repulsive/attractive link force of eq. (24)", fontsize=11)
    fig.tight_layout()
    return fig
