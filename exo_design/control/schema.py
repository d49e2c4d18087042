"""A design's ``[law]``: which law runs and its parameters, read by each law's own schema.

    [law]
    name = "sliding-mode"            # "pd-gravity", "computed-torque", "sliding-mode", "slotine-li"
    lam = [8.0, 8.0, 10.0, 12.0, 12.0]
    k = 25.0                         # a number for every joint, or one per joint
    phi = 0.05
    [law.velocity]                   # optional: the filtered derivative at 150 rad/s by default
    source = "filter"                # "filter" or "observer" (the device has angles only)
    cutoff = 150.0                   # rad/s, the filter's
    poles = [-150.0, -200.0]         # rad/s, the observer's

Each law's parameters are its ``SCHEMA`` (name -> unit, lowest (exclusive), highest, per joint), all required.
Without ``[law]`` (or with ``name = "paper"``) the design is the paper's law, whose gains are its ``[gains]`` and
``[switching]``.
"""

from __future__ import annotations

from typing import Any

from ..config import check_keys, check_range, get_string, number_list
from ..errors import ConfigError
from .velocity import SOURCES, Velocity

__all__ = ["parse_law", "law_table", "law_json_schema"]

VELOCITY_KEYS = frozenset({"source", "cutoff", "poles"})


def _laws() -> dict[str, type]:
    from . import LAWS

    return {k: v for k, v in LAWS.items() if k != "paper"}


def parse_law(table: Any, *, file: str, n: int) -> Any:
    """The law of a design's ``[law]`` table for n joints, or None for the paper's; exit 2 naming the field."""
    if not isinstance(table, dict):
        raise ConfigError("expected a table", file=file, key="law")
    name = get_string(table, "name", file=file, where="law")
    if name == "paper":
        check_keys(table, file=file, where="law", required={"name"})
        return None
    laws = _laws()
    if name not in laws:
        raise ConfigError(f"expected one of {', '.join(repr(k) for k in ('paper', *laws))}, found {name!r}",
                          file=file, key="law.name")  # fmt: skip
    cls = laws[name]
    check_keys(table, file=file, where="law", required={"name", *cls.SCHEMA}, optional={"velocity"})
    values: dict[str, Any] = {}
    for key, (unit, low, high, per_joint) in cls.SCHEMA.items():
        where = f"law.{key}"
        if per_joint:
            vals = number_list(table[key], n, file=file, key=where)
            for v in vals:
                check_range(v, low, high, file=file, key=where, low_open=True, unit=unit)
            values[key] = vals[0] if len(set(vals)) == 1 else vals
        else:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"expected a number, found {v!r}", file=file, key=where)
            values[key] = check_range(float(v), low, high, file=file, key=where, low_open=True, unit=unit)
    return cls(velocity=_velocity(table.get("velocity", {}), file), **values)


def _velocity(table: Any, file: str) -> Velocity:
    check_keys(table, file=file, where="law.velocity", optional=VELOCITY_KEYS)
    source = get_string(table, "source", file=file, where="law.velocity", default="filter")
    if source not in SOURCES or source == "measured":
        raise ConfigError(f"expected 'filter' or 'observer' (the device has angles only), found {source!r}",
                          file=file, key="law.velocity.source")  # fmt: skip
    default = Velocity()
    cutoff = default.cutoff
    if "cutoff" in table:
        (cutoff,) = number_list(table["cutoff"], 1, file=file, key="law.velocity.cutoff")
        check_range(cutoff, 0.0, 1e6, file=file, key="law.velocity.cutoff", low_open=True, unit="rad/s")
    poles = default.poles
    if "poles" in table:
        raw = table["poles"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ConfigError(f"expected [p1, p2], two negative numbers (rad/s), found {raw!r}", file=file,
                              key="law.velocity.poles")  # fmt: skip
        p1, p2 = number_list(raw, 2, file=file, key="law.velocity.poles")
        for p in (p1, p2):
            check_range(-p, 0.0, 1e6, file=file, key="law.velocity.poles", low_open=True, unit="rad/s",
                        what="minus a pole")  # fmt: skip
        poles = (p1, p2)
    return Velocity(source=source, cutoff=cutoff, poles=poles)


def law_table(law: Any) -> dict[str, Any]:
    """The ``[law]`` table of a law (what :func:`parse_law` reads back to an equal law)."""
    out: dict[str, Any] = {"name": law.name}
    for key in law.SCHEMA:
        v = getattr(law, key)
        out[key] = list(v) if isinstance(v, tuple) else v
    vel = law.velocity
    out["velocity"] = {"source": vel.source, "cutoff": vel.cutoff, "poles": list(vel.poles)}
    return out


def law_json_schema(per_joint: Any) -> dict[str, Any]:
    """The JSON Schema of a baseline law's ``[law]`` (``per_joint``: :func:`exo_design.config.per_joint_schema`; the
    count of a per-joint list is the loader's, which knows the arm): one shape per law."""
    velocity = {"type": "object", "additionalProperties": False, "properties": {
        "source": {"enum": ["filter", "observer"]},
        "cutoff": {"type": "number", "exclusiveMinimum": 0.0, "maximum": 1e6},
        "poles": {"type": "array", "items": {"type": "number", "exclusiveMaximum": 0.0, "minimum": -1e6},
                  "minItems": 2, "maxItems": 2}}}  # fmt: skip
    shapes = []
    for name, cls in _laws().items():
        props: dict[str, Any] = {"name": {"const": name}, "velocity": velocity}
        for key, (unit, low, high, pj) in cls.SCHEMA.items():
            item = {"type": "number", "exclusiveMinimum": low, "maximum": high}
            props[key] = per_joint(item, unit) if pj else {**item, "description": unit}
        shapes.append({"type": "object", "additionalProperties": False, "required": ["name", *cls.SCHEMA],
                       "properties": props})  # fmt: skip
    return {"oneOf": shapes}
