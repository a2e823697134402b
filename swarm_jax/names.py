"""Dotted parameter names (``gains.c1``, ``sim.dt``, ``metric.goal_radius``): the one place that
builds and splits them, for the edges that meet them (overrides, axes, table columns). Inside,
parameters travel as :class:`swarm_jax.params.Params`; :func:`value` reads one leaf of it by
name, and :func:`swarm_jax.params.flat_params` and :func:`swarm_jax.params.replace_flat` cross
between the two."""

from __future__ import annotations

import dataclasses

from swarm_jax.params import Params

#: The groups of :class:`swarm_jax.params.Params`, the first part of every parameter's name.
GROUPS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Params))


def join(group: str, leaf: str) -> str:
    """``("gains", "c1")`` -> ``"gains.c1"``; ``("", name)`` -> ``name``: the inverse of
    :func:`split`. ``ValueError`` for a group holding a dot (it would not split back)."""
    if "." in group:
        raise ValueError(f"a parameter group holds no dot, got {group!r}")
    return f"{group}.{leaf}" if group else leaf


def split(name: str) -> tuple[str, str]:
    """``"gains.c1"`` -> ``("gains", "c1")``; a name with no dot -> ``("", name)``."""
    group, dot, leaf = name.partition(".")
    return (group, leaf) if dot else ("", name)


def group(name: str) -> str:
    """``"sim.dt"`` -> ``"sim"`` (``""`` for a name with no dot)."""
    return split(name)[0]


def leaf(name: str) -> str:
    """``"sim.dt"`` -> ``"dt"`` (the whole name when it has no dot)."""
    return split(name)[1]


def is_param(name: str) -> bool:
    """Whether ``name`` lies in a parameter group (``gains.``, ``sim.``, ``metric.``): a column
    of a study's table that holds a parameter."""
    return group(name) in GROUPS


def value(params: Params, name: str):
    """The leaf ``name`` of ``params``: ``value(p, "sim.dt") is p.sim.dt`` (any group, not only
    the gains). ``KeyError`` naming it for a name that is not a parameter."""
    group, leaf = split(name)
    sub = getattr(params, group, None) if group in GROUPS else None
    if sub is None or leaf not in {f.name for f in dataclasses.fields(sub)}:
        raise KeyError(f"unknown parameter {name!r}")
    return getattr(sub, leaf)
