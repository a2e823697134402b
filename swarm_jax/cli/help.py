"""The config part of the Hydra apps' ``--help`` (``swarm_jax/conf/hydra/help/swarm_jax.yaml``):
every value as a ``key=value`` override, a group to a paragraph, and the scenario's fields in a
section of their own, only those its family reads.

Hydra's ``$CONFIG`` prints the composed config as YAML, one line per value: every field of
every scenario family (the scenario schema is one for all of them), once more for each
scenario of a study. Here a list item (a study's scenario, axis or reading) shows only what
it sets (its fields that differ from the schema's defaults), and ``--cfg job`` still prints
everything::

    swarm-sim scenario=forest --help             # the forest family's fields
    swarm-sweep sweep=calibration --cfg job -p sweep   # the whole study, as YAML
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

#: Width of a help line.
WIDTH = 100

#: What every scenario family reads (``swarm_jax.config.scenarios``).
_COMMON = ("name", "family", "count", "seed", "index", "rotation", "start_jitter",
           "target_velocity")
#: The large-scene families' own fields (``swarm_jax.maps.make_map`` reads these).
_MAP_FIELDS = {
    "forest": ("size", "tree_spacing", "clearing"),
    "maze": ("point_spacing", "maze_cells", "maze_cell"),
    "corridor": ("point_spacing", "corridor_width", "corridor_turns", "corridor_length",
                 "max_turn_deg"),
    "occupancy": ("point_spacing", "image", "resolution", "origin", "negate",
                  "occupied_thresh", "start", "target"),
}


def family_fields(family: str) -> tuple[str, ...] | None:
    """The ``scenario.*`` keys a scenario family reads, in the schema's order; ``None`` for a
    family this package does not know (every field is shown then)."""
    from swarm_jax import scenarios as S
    from swarm_jax.config import ScenarioConfig
    from swarm_jax.maps import MAP_FAMILIES

    if family in S.PAPER_CASES:
        own: tuple[str, ...] = ()
    elif family == "custom":
        own = ("robots", "obstacles", "target", "obstacle_velocity")
    elif family in S.FAMILIES:
        own = tuple(f.name for f in dataclasses.fields(S.ScenarioSpec) if f.name != "family")
    elif family in MAP_FAMILIES:
        own = ("n_robots", "n_obstacles", "robot_spacing", *_MAP_FIELDS[family])
    else:
        return None
    keep = set(_COMMON) | set(own)
    return tuple(f.name for f in dataclasses.fields(ScenarioConfig) if f.name in keep)


def _value(v: Any) -> str:
    """``v`` as an override's value: ``true``, ``null``, ``inf``, ``[1, 2]``, ``'a b'``."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "null"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, str) and (not v or any(c in v for c in " ,:[]{}=")) and "${" not in v:
        return repr(v)
    return str(v)


def _defaults(node: DictConfig) -> dict[str, Any]:
    """The schema defaults of a typed node (``{}`` for an untyped one)."""
    schema = OmegaConf.get_type(node)
    if not dataclasses.is_dataclass(schema):
        return {}
    out = {}
    for f in dataclasses.fields(schema):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def _item(node: Any, plain: Any) -> Any:
    """A list item as it is written: a typed dict without the fields left at their
    defaults (nor empty ones); a family's scenario keeps ``name`` and ``family``."""
    if not isinstance(node, DictConfig):
        return plain
    defaults = _defaults(node)
    keep = {"name", "family"}
    return {k: _item(node._get_node(k), v) for k, v in plain.items()
            if k in keep or not (v == defaults.get(k, object()) or v in ({}, []))}


#: A list of more items than this shows the first names only (``--cfg job -p KEY``: in full).
MAX_ITEMS = 6


def _pairs(node: DictConfig, plain: dict, prefix: str = "", path: str = "") -> list[str]:
    """``key=value`` for every leaf of a dict node, nested dicts as dotted keys, lists of
    dicts as lists of what each item sets (of the first names, for a long list). ``path``: the
    node's own dotted key, for the hint of a long list."""
    out = []
    for k, v in plain.items():
        child = node._get_node(k)
        if isinstance(v, dict) and v and isinstance(child, DictConfig):
            out += _pairs(child, v, f"{prefix}{k}.", path)
        elif isinstance(v, list) and isinstance(child, ListConfig) and any(
                isinstance(x, dict) for x in v):
            if len(v) > MAX_ITEMS and all(isinstance(x, dict) and "name" in x for x in v):
                key = ".".join(p for p in (path, f"{prefix}{k}") if p)
                names = [str(x["name"]) for x in v[:MAX_ITEMS]]
                out += [f"{prefix}{k}=[" + ", ".join(names) + ", ...]",
                        f"({len(v)} items, in full: --cfg job -p {key})"]
                continue
            # one item a piece, so that each starts a line of its own when they wrap
            items = [_value(_item(child._get_node(i), x)) for i, x in enumerate(v)]
            items = [f"{x}," for x in items[:-1]] + [f"{items[-1]}]"]
            out += [f"{prefix}{k}=[{items[0]}", *items[1:]]
        else:
            out.append(f"{prefix}{k}={_value(v)}")
    return out


def _paragraph(label: str, pairs: list[str], indent: int) -> list[str]:
    """``pairs`` after ``label``, wrapped between pairs (a pair wider than a line wraps
    inside)."""
    lead = f"  {label:<{indent}}"
    room = WIDTH - len(lead)
    lines, line = [], ""
    for pair in pairs:
        if line and len(line) + 2 + len(pair) <= room:
            line += "  " + pair
            continue
        if line:
            lines.append(line)
        parts = textwrap.wrap(pair, width=room, break_on_hyphens=False) or [pair]
        lines += parts[:-1]
        line = parts[-1]
    lines.append(line)
    return [(lead if i == 0 else " " * len(lead)) + x for i, x in enumerate(lines)]


def _scenario_section(node: DictConfig, plain: dict) -> list[str]:
    family = str(plain.get("family"))
    fields = family_fields(family)
    shown = {k: v for k, v in plain.items() if fields is None or k in fields}
    head = f"== scenario: what the family {family} reads =="
    return ["", head, *_paragraph("scenario:", _pairs(node, shown, path="scenario"),
                                  len("scenario:") + 1)]


def config_help(_root_: DictConfig) -> str:
    """The ``== Config`` part of ``--help`` for the composed app config ``_root_`` (an
    OmegaConf resolver: ``${swarm_jax.config_help:}``). Values are shown as written
    (interpolations unresolved, as Hydra shows them); ``$`` is doubled for the help
    template's ``string.Template``."""
    keys = [k for k in _root_ if k != "hydra"]
    plain = OmegaConf.to_container(_root_, resolve=False)
    groups = [k for k in keys if isinstance(plain[k], dict) and k != "scenario"]
    indent = max((len(k) + 1 for k in groups), default=0)
    lines = []
    for k in groups:
        lines += _paragraph(f"{k}:", _pairs(_root_._get_node(k), plain[k], path=k), indent + 1)
    rest = {k: plain[k] for k in keys if k not in groups and k != "scenario"}
    if rest:
        lines += _paragraph("", _pairs(_root_, rest), 0)
    if isinstance(plain.get("scenario"), dict):
        lines += _scenario_section(_root_._get_node("scenario"), plain["scenario"])
    return "\n".join(lines).replace("$", "$$")


def register_help_resolver() -> None:
    """``swarm_jax.config_help`` (:func:`config_help`), which the help template uses."""
    if not OmegaConf.has_resolver("swarm_jax.config_help"):
        OmegaConf.register_new_resolver("swarm_jax.config_help", config_help)
