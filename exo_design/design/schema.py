"""JSON Schemas (draft 2020-12) of the design file, generated from the tables the loader checks against.

:func:`design_schema` reads the loader's own tables, :data:`~exo_design.design.spec.SECTIONS` (which keys each
section requires and allows), :data:`~exo_design.design.sections.LIMITS` (the ranges of the design's numbers) and
:data:`~exo_design.design.premises.REGION_LIMITS` (those of ``[premises]``), and adds the type of each field from
:data:`FIELD_TYPES`. A test holds :data:`FIELD_TYPES` to exactly the keys of the sections, so that a field the
loader learns cannot be missing from the schema. Editors validate and complete TOML with it (Taplo, "Even Better
TOML": ``#:schema ./design.schema.json`` on a file's first line, or a ``[[rule]]`` in ``.taplo.toml``); the
loader stays the authority on what the schema cannot say (a conjugate pair of poles, rho_max >= rho_min).
"""

from __future__ import annotations

from typing import Any

__all__ = ["design_schema", "FIELD_TYPES", "DIALECT"]

DIALECT = "https://json-schema.org/draft/2020-12/schema"

_NUMBER = {"type": "number"}
_POLE = {"anyOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}]}


def _range(name: str, table: dict[str, tuple[float, float]], *, exclusive_low: bool = False,
           unit: str = "") -> dict[str, Any]:  # fmt: skip
    lo, hi = table[name]
    out: dict[str, Any] = {"type": "number", "maximum": hi}
    out["exclusiveMinimum" if exclusive_low else "minimum"] = lo
    if unit:
        out["description"] = unit
    return out


def _numbers(item: dict[str, Any], *, min_items: int = 1) -> dict[str, Any]:
    return {"type": "array", "items": item, "minItems": min_items}


def _interval(lo: float, hi: float, unit: str) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number", "minimum": lo, "maximum": hi}, "minItems": 2, "maxItems": 2,
            "description": f"[low, high], {unit}"}


def _types() -> dict[str, dict[str, Any]]:
    from ..config import per_joint_schema
    from ..patient.anthropometry import BODY_MASS, SEXES, STATURE, shipped_tables
    from ..patient.ranges import shipped_ranges as _shipped_ranges
    from .premises import PLANT_FORMS, PREMISE_KINDS, REGION_LIMITS
    from .sections import LIMITS, MAX_JOINTS, OBSERVERS
    from .spec import PROOFS

    pole = {"type": "array", "items": _POLE, "minItems": 2, "maxItems": 2,
            "description": "two poles, 1/s at eps = 1: a number or [re, im] (a conjugate pair)"}  # fmt: skip
    gain = {"type": "number", "description": f"|value| in [{LIMITS['gain'][0]:g}, {LIMITS['gain'][1]:g}]"}
    R = REGION_LIMITS
    level = {"type": "number", "exclusiveMinimum": 0, "description": "rad/s^2"}
    return {
        "about.name": {"type": "string"},
        "about.rationale": {"type": "string"},
        "gains.controller_poles": pole,
        "gains.observer_poles": pole,
        **{f"gains.{k}": gain for k in ("k1", "k2", "l1", "l2")},
        "uncertainty.c": _range("uncertainty.c", LIMITS, unit="Assumption 1: ||delta|| <= c (||x1|| + ||x2||) + v"),
        "uncertainty.v": _range("uncertainty.v", LIMITS),
        "uncertainty.rho_min": _range("uncertainty.rho_min", LIMITS, unit="Assumption 2: rho(t) >= rho_min > 0"),
        "uncertainty.rho_max": _range("uncertainty.rho_max", LIMITS),
        "lyapunov.d": {"anyOf": [_range("lyapunov.d", LIMITS), {"const": "optimize"}]},
        "lyapunov.d_bounds": {"type": "array", "items": _range("lyapunov.d", LIMITS), "minItems": 2, "maxItems": 2},
        "switching.eps0": _range("switching.eps0", LIMITS),
        "switching.a": _range("switching.a", LIMITS),
        "switching.mu": _range("switching.mu", LIMITS),
        "check.eps": _range("check.eps", LIMITS),
        "check.by": {"enum": list(PROOFS)},
        "implementation.sample_rate": _range("implementation.sample_rate", LIMITS, unit="Hz"),
        "implementation.delay": {"type": "integer", "minimum": LIMITS["implementation.delay"][0],
                                 "maximum": LIMITS["implementation.delay"][1], "description": "whole samples"},
        "implementation.observer": {"enum": list(OBSERVERS)},
        "controller.dead_zone": _range("controller.dead_zone", LIMITS, unit="rad"),
        "controller.eps_min": _range("controller.eps_min", LIMITS),
        "controller.saturation": {"anyOf": [
            {"const": "auto"}, level, _numbers(level),
            {"type": "object", "additionalProperties": False,
             "properties": {"u": per_joint_schema(level), "estimates": {"enum": ["auto", "none"]}}}]},
        "controller.observer_start": {"enum": ["zero", "measured"]},
        "controller.track_bound": _range("controller.track_bound", LIMITS, exclusive_low=True, unit="rad"),
        "controller.mu_track": _range("controller.mu_track", LIMITS, exclusive_low=True),
        "arm.links": {"type": "string", "description": "a shipped arm's name, a URDF or a link table"},
        "arm.tip": {"type": "string"},
        "arm.locked": {"type": "array", "items": {"type": "string"}},
        "arm.joints": {"type": "integer", "minimum": 1, "maximum": MAX_JOINTS},
        "premises.kind": {"enum": list(PREMISE_KINDS)},
        "premises.conditions": {"type": "string"},
        "premises.plant": {"enum": list(PLANT_FORMS)},
        "premises.controller": {"enum": list(PLANT_FORMS)},
        "premises.q_min": per_joint_schema(_range("q", R, unit="rad")),
        "premises.q_max": per_joint_schema(_range("q", R, unit="rad")),
        **{f"premises.{k}": _range(k, R) for k in ("qd_max", "qdd_max", "x1_max", "x2_max", "e2_max", "tolerance",
                                                   "friction", "initial_x1", "initial_x2", "initial_e2")},
        "premises.range_of_motion": {"enum": list(_shipped_ranges()), "description": "the wearer's ranges of motion: "
                                     "the q box lies inside them, the safe set holds the joints to them"},
        "premises.interaction": _range("interaction", R, unit="N m per joint: the wearer's torques (exo_design.patient."
                                                             "torques), |tau_h,i| <= interaction"),
        "premises.torque_max": per_joint_schema(_range("torque_max", R, exclusive_low=True, unit="N m")),
        "premises.qd_joint_max": per_joint_schema(_range("qd_joint_max", R, unit="rad/s")),
        "premises.qdd_joint_max": per_joint_schema(_range("qdd_joint_max", R, unit="rad/s^2")),
        "premises.qddd_max": _range("qddd_max", R, unit="rad/s^3"),
        "premises.initial_x1_joint": per_joint_schema(_range("initial_x1_joint", R, unit="rad per joint, |x1_j(0)|: "
                                                             "the initial set's bound beside the norm's")),
        "premises.measurement_max": _range("measurement_max", R,
                                           unit="rad, ||y - x1||: the position measurement's error (the encoder's "
                                                "quantum and the noise's bound)"),
        "premises.step_after": _range("step_after", R, unit="s: rho's step comes at or after this time (the fault "
                                                           "model of the peak route)"),
        "premises.rho_steps": {"type": "integer", "minimum": R["rho_steps"][0], "maximum": R["rho_steps"][1],
                               "description": "how many times rho(t) may step (piecewise constant between)"},
        "premises.feasibility_wearers": {
            "type": "object", "additionalProperties": False, "required": ["body_mass"],
            "description": "the wearers the feasibility check covers (the [vary] patient keys; "
                           "exo_design.design.premises.wearers)",
            "properties": {"body_mass": _interval(*BODY_MASS, "kg"), "stature": _interval(*STATURE, "m"),
                           "sex": {"anyOf": [{"enum": list(SEXES)}, {"type": "array", "items": {"enum": list(SEXES)},
                                                                     "minItems": 1, "uniqueItems": True}]},
                           "table": {"enum": list(shipped_tables())},
                           "spread": {"type": "number", "minimum": 0, "maximum": 1}}},
        "patient.body_mass": {"type": "number", "minimum": BODY_MASS[0], "maximum": BODY_MASS[1],
                              "description": "kg: the wearer the controller's model is fitted to (de Leva's means)"},
        "patient.stature": {"type": "number", "minimum": STATURE[0], "maximum": STATURE[1], "description": "m"},
        "patient.sex": {"enum": list(SEXES)},
        "patient.table": {"enum": list(shipped_tables())},
    }


#: The JSON Schema of each field, "section.key" (filled on first use: the tables live in the loader's modules).
FIELD_TYPES: dict[str, dict[str, Any]] = {}


def design_schema() -> dict[str, Any]:
    """The design file's JSON Schema (draft 2020-12)."""
    from .spec import OPTIONAL_SECTIONS, REQUIRED_SECTIONS, SECTIONS

    if not FIELD_TYPES:
        FIELD_TYPES.update(_types())
    props: dict[str, Any] = {}
    for section, (required, optional) in SECTIONS.items():
        keys = sorted(required | optional)
        props[section] = {"type": "object", "additionalProperties": False,
                          "properties": {k: FIELD_TYPES[f"{section}.{k}"] for k in keys}}  # fmt: skip
        if required:
            props[section]["required"] = sorted(required)
    from ..config import per_joint_schema
    from ..control.schema import law_json_schema

    paper_law = {"type": "object", "additionalProperties": False, "required": ["name"],
                 "properties": {"name": {"const": "paper"}}}  # fmt: skip
    paper = {"type": "object", "additionalProperties": False, "required": sorted(REQUIRED_SECTIONS),
             "properties": {**{k: props[k] for k in sorted(REQUIRED_SECTIONS | OPTIONAL_SECTIONS)}, "law": paper_law}}
    shared = ("about", "uncertainty", "implementation", "arm", "premises", "patient")
    baseline = {"type": "object", "additionalProperties": False, "required": ["law", "uncertainty"],
                "properties": {**{k: props[k] for k in shared}, "law": law_json_schema(per_joint_schema)}}
    return {"$schema": DIALECT, "$id": "urn:exo-design:schema:design", "title": "exo_design design file",
            "description": "A controller design: the paper's law (gains, Assumption 1-2's bounds, the Lyapunov weight, "
                           "the switching law, and optionally the operating eps, the implementation, the "
                           "controller's extras, the arm and the premises; exo_design.design.spec), or a baseline "
                           "law's ([law] with its parameters; exo_design.design.baseline_design).",
            "anyOf": [paper, baseline]}  # fmt: skip
