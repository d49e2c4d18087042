"""The JSON Schemas (draft 2020-12) of every file kind the package reads or writes, built from the loaders' tables.

``exo-design schema KIND`` prints them; the documentation's file-format pages are generated from them. Each
schema is assembled from what its loader checks against, never typed a second time:

* ``design``: :func:`exo_design.design.schema.design_schema` (the design loader's sections and limits);
* ``scenario``: :data:`exo_design.sim.scenario_format.SECTIONS` (the keys of every table, and of each reference and
  fault kind) and :data:`~exo_design.sim.scenario_format.LIMITS`;
* ``campaign``: :data:`exo_design.campaign.SECTIONS` and :data:`~exo_design.campaign.LIMITS`;
* ``requirements``: :data:`exo_design.requirements.SECTIONS`, :data:`~exo_design.requirements.LIMITS`, the
  requirement kinds and the search's variables (its ``[conditions]`` is a campaign);
* ``certificate``: :data:`exo_design.design.certificate.FIELDS`, the table its reader checks.

The tables here add what the loaders' tables do not hold, the JSON type of each field; a test holds each of
them to exactly the loader's keys, so that a field the loader learns cannot be missing from its schema. What a
schema cannot say (a list of n numbers for an n-joint arm, increasing waypoint times, a fault before the
horizon) the loader still checks, naming the file and the field.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from .config import per_joint_schema
from .design.schema import DIALECT, design_schema

__all__ = ["KINDS", "schema", "scenario_schema", "campaign_schema", "requirements_schema", "certificate_schema",
           "law_certificate_schema",
           "field_types"]  # fmt: skip

Json = dict[str, Any]
Sections = Mapping[str, tuple[frozenset[str], frozenset[str]]]


def _num(lo: float | None = None, hi: float | None = None, *, open_low: bool = False, unit: str = "",
         integer: bool = False) -> Json:  # fmt: skip
    out: Json = {"type": "integer" if integer else "number"}
    if lo is not None:
        out["exclusiveMinimum" if open_low else "minimum"] = int(lo) if integer else lo
    if hi is not None:
        out["maximum"] = int(hi) if integer else hi
    if unit:
        out["description"] = unit
    return out


def _lim(table: Mapping[str, tuple[float, float]], name: str, *, open_low: bool = False, unit: str = "",
         integer: bool = False) -> Json:  # fmt: skip
    lo, hi = table[name]
    return _num(lo, hi, open_low=open_low, unit=unit, integer=integer)


def _magnitude(table: Mapping[str, tuple[float, float]], name: str, unit: str = "") -> Json:
    """A number whose magnitude lies within the limit: [-high, high]."""
    return _num(-table[name][1], table[name][1], unit=unit)


def _strings(description: str = "") -> Json:
    out: Json = {"type": "array", "items": {"type": "string"}}
    if description:
        out["description"] = description
    return out


_STRING: Json = {"type": "string"}


def _interval(lo: float, hi: float, unit: str = "") -> Json:
    out = {"type": "array", "items": _num(lo, hi), "minItems": 2, "maxItems": 2}
    if unit:
        out["description"] = f"[low, high], {unit}"
    return out


def _body(schema: Json) -> Json:
    """A schema to embed under ``$defs`` (without its own dialect and id)."""
    return {k: v for k, v in schema.items() if k not in ("$schema", "$id")}


def _object(section: str, sections: Sections, types: Mapping[str, Json], *,
            const: Mapping[str, str] | None = None) -> Json:  # fmt: skip
    """The object schema of one table: its keys' types, no others, the required ones (``const``: fixed values)."""
    const = const or {}
    required, optional = sections[section]
    props = {}
    for k in sorted(required | optional):
        props[k] = {"const": const[k]} if k in const else types[f"{section}.{k}" if section else k]
    out: Json = {"type": "object", "additionalProperties": False, "properties": props}
    if required:
        out["required"] = sorted(required)
    return out


def _document(kind: str, title: str, description: str, sections: Sections, types: Mapping[str, Json],
              defs: Json) -> Json:  # fmt: skip
    top = _object("", sections, types)
    return {"$schema": DIALECT, "$id": f"urn:exo-design:schema:{kind}", "title": title, "description": description,
            **top, "$defs": defs}  # fmt: skip


# --- scenario ------------------------------------------------------------------------------------------------------
def _patient_types() -> dict[str, Json]:
    """The ``[patient]`` table's fields (:func:`exo_design.patient.parse_patient`)."""
    from .patient.anthropometry import BODY_MASS, SEGMENTS, SEXES, STATURE, shipped_tables

    segment = {"type": "object", "additionalProperties": False, "properties": {
        "mass": _num(1e-6, 50.0, unit="kg"), "length": _num(1e-6, 1.0, unit="m"),
        "com": _num(0.0, 1.0, unit="m from the proximal joint centre"),
        "inertia": {"type": "array", "items": _num(0.0, 10.0, open_low=True), "minItems": 3, "maxItems": 3,
                    "description": "kg m^2 about the centre of mass: sagittal, transverse, longitudinal"}}}  # fmt: skip
    from .patient.torques import INTERACTION_KINDS
    from .patient.torques import INTERACTION_LIMITS as IL

    def lim(key: str, unit: str, *, signed: bool = False, per_joint: bool = False) -> Json:
        lo, hi = IL[key]
        x = _num(-hi if signed else lo, hi, unit=unit)
        return per_joint_schema(x, unit) if per_joint else x

    per_kind = {
        "voluntary": {"torque": lim("torque", "N m per joint", signed=True, per_joint=True),
                      "rise": lim("rise", "s, on and off"), "duration": lim("duration", "s")},
        "spasticity": {"gain": lim("gain", "N m s/rad per joint", per_joint=True),
                       "threshold": lim("threshold", "rad/s per joint", per_joint=True),
                       "catch_angle": lim("catch_angle", "rad per joint", signed=True, per_joint=True),
                       "catch_width": lim("catch_width", "rad"), "catch_gain": lim("catch_gain", "times"),
                       "v_s": lim("v_s", "rad/s, smoothing")},
        "tremor": {"amplitude": lim("torque", "N m per joint", signed=True, per_joint=True),
                   "frequency": lim("frequency", "Hz, inside the band and below the device's Nyquist rate"),
                   "phase": lim("phase", "rad per joint", signed=True, per_joint=True),
                   "band": {"type": "array", "items": _num(0.0, IL["frequency"][1], open_low=True), "minItems": 2,
                            "maxItems": 2, "description": "Hz, [low, high] (default 4 to 12)"},
                   "rise": lim("rise", "s, onset")},
    }  # fmt: skip
    rows = {f"interaction.{k}": {"$ref": f"#/$defs/interaction.{k}"} for k in INTERACTION_KINDS}
    return {
        "interaction": {"type": "array", "items": {"oneOf": list(rows.values())},
                        "description": "the wearer's torques on the joints (exo_design.patient.torques)"},
        **{f"interaction.{k}.time": _num(0.0, unit="s, the onset (before the horizon)") for k in INTERACTION_KINDS},
        **{f"interaction.{k}.{f}": v for k, fields in per_kind.items() for f, v in fields.items()},
        "patient.body_mass": _num(*BODY_MASS, unit="kg"),
        "patient.stature": _num(*STATURE, unit="m (default: the table's reference subject of that sex)"),
        "patient.sex": {"enum": list(SEXES), "description": "default male"},
        "patient.table": {"enum": list(shipped_tables()), "description": "the anthropometric table"},
        "patient.segments": {"type": "object", "propertyNames": {"enum": list(SEGMENTS)},
                             "additionalProperties": segment,
                             "description": "explicit values that replace the table's for a segment"},
    }  # fmt: skip


def _scenario_types() -> dict[str, Json]:
    from .parameters import MAX_CONSTANT, load_parameters
    from .sim import scenario_format as sc

    L = sc.LIMITS
    angle = per_joint_schema(_magnitude(L, "angle"), "rad: a number (every joint) or one per joint")
    rate = per_joint_schema(_magnitude(L, "rate"), "rad/s")
    arm = {"links": {"type": "string", "description": "a URDF, a link table or a shipped arm (form \"links\")"},
           "tip": {"type": "string", "description": "the link the chain ends at"},
           "locked": _strings("joints off the chain held at 0, or NAME=VALUE")}  # fmt: skip
    sat = design_schema()["anyOf"][0]["properties"]["controller"]["properties"]["saturation"]
    eps = _lim(L, "supervisor.eps")
    sup = _num(L["supervisor"][0], L["supervisor"][1], open_low=True)
    ref = {f"reference.{k}": {"$ref": f"#/$defs/reference.{k}"} for k in sc.REFERENCE_KINDS}
    fault = {f"fault.{k}": {"$ref": f"#/$defs/fault.{k}"} for k in sc.FAULT_KINDS}
    return {
        "about": {"$ref": "#/$defs/about"},
        "design": {"anyOf": [{"type": "string", "description": "a design file (relative to the scenario) or a "
                                                                "shipped design's name"},
                             {"$ref": "#/$defs/design-file"}]},
        "horizon": _lim(L, "horizon", open_low=True, unit="s"),
        "output_dt": _lim(L, "output_dt", unit=f"s; at most {sc.MAX_SAMPLES} stored samples (horizon / output_dt)"),
        **{k: {"$ref": f"#/$defs/{k}"} for k in ("plant", "controller", "initial", "supervisor", "limits", "solver",
                                                 "implementation", "patient")},
        **_patient_types(),
        "reference": {"oneOf": list(ref.values())},
        "fault": {"type": "array", "items": {"oneOf": list(fault.values())}},
        "about.name": _STRING, "about.description": _STRING,
        "plant.form": {"enum": list(sc.FORMS)},
        "plant.parameters": {"enum": list(sc.PLANT_PARAMETERS)},
        "plant.seed": _num(0, integer=True),
        "plant.file": {"type": "string", "description": "a constants file (relative to the scenario)"},
        "plant.overrides": {"type": "object", "propertyNames": {"enum": list(load_parameters().names)},
                            "additionalProperties": _num(-MAX_CONSTANT, MAX_CONSTANT)},
        **{f"plant.{k}": v for k, v in arm.items()},
        "controller.form": {"enum": list(sc.FORMS)},
        "controller.parameters": {"const": "nominal"},
        "controller.saturation": sat,
        "controller.fitted": {"type": "boolean",
                              "description": "the controller's model carries the entered wearer (default true)"},
        **{f"controller.{k}": v for k, v in arm.items()},
        "controller.perturb": {"$ref": "#/$defs/controller.perturb"},
        **{f"controller.perturb.{k}": _lim(L, "perturb", unit="factor") for k in sc.PERTURBABLE},
        "reference.sinusoid.amplitude": angle, "reference.sinusoid.frequency": rate,
        "reference.sinusoid.phase": angle, "reference.sinusoid.phase_over_pi": per_joint_schema(_magnitude(L, "angle")),
        "reference.sinusoid.offset": angle,
        "reference.hold.q": angle,
        "reference.minimum_jerk.times": {"type": "array", "items": _magnitude(L, "horizon"), "minItems": 2,
                                         "description": "s, increasing"},
        "reference.minimum_jerk.waypoints": {"type": "array", "items": angle, "minItems": 2,
                                             "description": "one per time (rad)"},
        "reference.minimum_jerk.start": {"enum": list(sc.REFERENCE_STARTS),
                                         "description": "fixed: the first waypoint; measured: the pose read at t = 0"},
        "initial.q": angle, "initial.qd": rate,
        "initial.x_hat": per_joint_schema(_magnitude(L, "x_hat"), "the observer's start, 2 n values"),
        "fault.effectiveness.time": _num(0, L["horizon"][1], unit="s, before the horizon"),
        "fault.effectiveness.rho": per_joint_schema(_lim(L, "rho", open_low=True), "Assumption 2: rho > 0"),
        "fault.friction.time": _num(0, L["horizon"][1], unit="s, before the horizon"),
        "fault.friction.f": per_joint_schema(_lim(L, "friction"), "N m: tau_f = f tanh(qd / v_s)"),
        "fault.friction.v_s": _lim(L, "v_s", unit="rad/s"),
        "supervisor.kind": {"enum": list(sc.SUPERVISOR_KINDS)},
        "supervisor.adaptation": {"type": "boolean"},
        "supervisor.eps": eps, "supervisor.eps_min": eps,
        "supervisor.dead_zone": {"anyOf": [{"const": "certificate"}, _lim(L, "supervisor", unit="rad")]},
        "supervisor.bound": sup, "supervisor.mu_track": sup,
        "limits.torque": per_joint_schema(_lim(L, "torque", open_low=True), "N m"),
        "limits.joint_ranges": {"enum": ["refuse", "stress"],
                                "description": "a reference leaving the joint ranges: refused, or run as stress"},
        "solver.reltol": _lim(L, "solver.reltol"), "solver.abstol": _lim(L, "solver.abstol"),
        "solver.window": _lim(L, "solver.window", unit="s"),
        "solver.max_switches": _lim(L, "solver.max_switches", integer=True),
        "implementation.sample_rate": _lim(L, "implementation.sample_rate", unit="Hz"),
        "implementation.delay": _lim(L, "implementation.delay", integer=True, unit="whole samples"),
        "implementation.encoder_counts": _lim(L, "implementation.encoder_counts", integer=True,
                                              unit="counts per revolution"),
        "implementation.resolution": _lim(L, "implementation.resolution", unit="rad"),
        "implementation.noise": _lim(L, "implementation.noise", unit="rad, standard deviation"),
        "implementation.seed": _num(0, integer=True),
        "implementation.observer": {"enum": list(sc.OBSERVERS)},
    }  # fmt: skip


def scenario_schema() -> Json:
    """The scenario file's JSON Schema (draft 2020-12)."""
    from .sim import scenario_format as sc

    types = _scenario_types()
    defs: Json = {"design-file": _body(design_schema())}
    for section in sc.SECTIONS:
        if not section:
            continue
        kind = section.split(".", 1)[1] if section.startswith(("reference.", "fault.", "interaction.")) else None
        defs[section] = _object(section, sc.SECTIONS, types, const={"kind": kind} if kind else {})
    return _document("scenario", "exo_design scenario file",
                     "What is simulated: the design, the plant and the controller's model, the reference, the initial "
                     "state, faults, the supervisor, limits, the solver and the implementation "
                     "(exo_design.sim.scenario).", sc.SECTIONS, types, defs)  # fmt: skip


# --- campaign ------------------------------------------------------------------------------------------------------
def _campaign_types() -> dict[str, Json]:
    from . import campaign as cp

    L = cp.LIMITS
    return {
        "about": {"$ref": "#/$defs/about"}, "vary": {"$ref": "#/$defs/vary"},
        "scenario": {"type": "string", "description": "a scenario file (relative to the campaign) or a shipped "
                                                       "scenario's name"},
        "scenario_set": _strings("overrides of the scenario, section.key=value (the value in TOML)"),
        "runs": _lim(L, "runs", integer=True), "seed": _lim(L, "seed", integer=True),
        "about.name": _STRING, "about.description": _STRING,
        "vary.plant": {"enum": list(cp.VARY_PLANT)},
        "vary.fault_time": _interval(*L["fault_time"], unit="s, uniform"),
        "vary.rho": _interval(*L["rho"], unit="the effectiveness fault's level, uniform"),
        "vary.friction": _interval(*L["friction"], unit="N m, uniform"),
        "vary.initial_q": _lim(L, "initial_q", unit="rad, uniform spread around q0"),
        "vary.interaction": _interval(*L["interaction"], unit="a factor on the scenario's [[interaction]] torques"),
        **_vary_patient_types(),
    }  # fmt: skip


def _vary_patient_types() -> dict[str, Json]:
    """``[vary] patient``: the wearers a campaign draws (exo_design.campaign)."""
    from .patient.anthropometry import BODY_MASS, SEXES, STATURE, shipped_tables

    return {
        "vary.patient": {"$ref": "#/$defs/vary.patient"},
        "vary.patient.body_mass": _interval(*BODY_MASS, unit="kg, uniform"),
        "vary.patient.stature": _interval(*STATURE, unit="m, uniform (default: the table's reference of each sex)"),
        "vary.patient.sex": {"anyOf": [{"enum": list(SEXES)}, {"type": "array", "items": {"enum": list(SEXES)},
                                                               "minItems": 1, "uniqueItems": True}],
                             "description": "drawn with equal chances (default male)"},
        "vary.patient.table": {"enum": list(shipped_tables())},
        "vary.patient.spread": {"type": "number", "minimum": 0, "maximum": 1,
                                "description": "fraction: the plant's segments differ from the entered wearer's"},
    }  # fmt: skip


def _campaign_body() -> tuple[Json, Json]:
    from . import campaign as cp

    types = _campaign_types()
    defs = {s: _object(s, cp.SECTIONS, types) for s in cp.SECTIONS if s}
    return _object("", cp.SECTIONS, types), defs


def campaign_schema() -> Json:
    """The campaign file's JSON Schema (draft 2020-12)."""
    from . import campaign as cp

    _, defs = _campaign_body()
    return _document("campaign", "exo_design campaign file",
                     "Many runs of a scenario with varied plants, faults and initial states (exo_design.campaign).",
                     cp.SECTIONS, _campaign_types(), defs)  # fmt: skip


# --- requirements --------------------------------------------------------------------------------------------------
def _requirements_types() -> dict[str, Json]:
    from . import requirements as rq
    from .config import shipped_names

    L = rq.LIMITS

    def lim(name: str, unit: str = "", integer: bool = False) -> Json:
        return _lim(L, name, open_low=name in rq.OPEN_LOW, unit=unit, integer=integer)

    bound = lim("requirements.bound")
    window = {k: lim(f"requirements.{k}", unit="s") for k in ("settle", "recovery")}
    torque = lim("requirements.torque.max", unit="N m")
    lo, hi = L["variables.pole"]
    out: dict[str, Json] = {
        "about": {"$ref": "#/$defs/about"}, "design": {"$ref": "#/$defs/design"}, "search": {"$ref": "#/$defs/search"},
        "conditions": {"$ref": "#/$defs/conditions"},
        "requirements": {"type": "object", "minProperties": 1, "additionalProperties": False,
                         "properties": {k: {"$ref": f"#/$defs/requirements.{k}"} for k in rq.KINDS}},
        "objective": {"enum": [k for k in rq.KINDS if k not in ("certified", "guaranteed")],
                      "description": "a requirement with a value to minimise, and one of the file's"},
        "variables": {"type": "object", "minProperties": 1, "propertyNames": {"enum": list(rq.VARIABLES)},
                      "additionalProperties": {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                               "maxItems": 2, "description": "[low, high], low < high"},
                      "properties": {k: {"description": what} for k, (_, _, what) in rq.VARIABLES.items()}},
        "pass_fraction": lim("pass_fraction"),
        "extends": {"type": "string", "minLength": 1,
                    "description": "a requirements file or a shipped name whose tables this file's replace, each "
                                   "whole (one level; its [about] is not inherited)"},
        "about.name": _STRING, "about.description": _STRING,
        "design.base": {"type": "string", "description": "a design file or a shipped design (default: the "
                                                          "conditions' scenario's)"},
        "design.set": _strings("overrides of the base design, section.key=value"),
        **{f"search.{k}": lim(f"search.{k}", integer=True) for k in ("runs", "seed", "popsize", "maxiter",
                                                                      "validation_runs", "validation_seed")},
        "search.margin": lim("search.margin"),
        "search.exclude": {"type": "array", "items": {"enum": list(rq.KINDS)}, "uniqueItems": True,
                           "description": "requirements the search does not hold candidates to (validated)"},
        "requirements.torque.max": {"anyOf": [torque, {"type": "array", "items": torque, "minItems": 5,
                                                       "maxItems": 5}], "description": "N m per joint"},
        **{f"requirements.{k}.bound": bound for k in ("tracking", "observer")},
        **{f"requirements.{k}.{w}": window[w] for k in ("tracking", "observer") for w in window},
        "requirements.guaranteed.bound": lim("requirements.guaranteed.bound", unit="rad"),
        "requirements.guaranteed.premises": {"enum": list(shipped_names("premises"))},
    }  # fmt: skip
    out["variables"]["description"] = (f"name = [low, high]; the poles' bounds in [{lo:g}, {hi:g}) (1/s), the "
                                       "others >= 0")  # fmt: skip
    return out


def requirements_schema() -> Json:
    """The requirements file's JSON Schema (draft 2020-12)."""
    from . import requirements as rq

    types = _requirements_types()
    conditions, camp_defs = _campaign_body()
    defs: Json = {s: _object(s, rq.SECTIONS, types) for s in rq.SECTIONS if s}
    defs["conditions"] = conditions
    # the campaign's own tables under the conditions (its vary; its about is the same shape as ours)
    defs["vary"] = camp_defs["vary"]
    defs["vary.patient"] = camp_defs["vary.patient"]
    doc = _document("requirements", "exo_design requirements file",
                     "What a design must meet on the exoskeleton, under which conditions, and the search's settings "
                     "(exo_design.requirements).", rq.SECTIONS, types, defs)  # fmt: skip
    # a file that extends another needs only what it adds (the loader checks the merged document)
    doc["anyOf"] = [{"required": doc.pop("required")}, {"required": ["extends", "variables"]}]
    return doc


# --- certificate ---------------------------------------------------------------------------------------------------
def _certificate_field(table: str, key: str, types: str, what: str) -> Json:
    from .design.certificate import SCHEMA, VERDICTS
    from .design.premises import PREMISE_KINDS
    from .design.spec import PROOFS

    special: dict[str, Json] = {
        "schema": {"const": SCHEMA}, "design": {"$ref": "#/$defs/design-file"},
        "verdict": {"enum": list(VERDICTS)}, "verdicts.lemma1": {"enum": list(VERDICTS)},
        "verdicts.lmi": {"enum": list(VERDICTS)}, "lmi.verdict": {"enum": list(VERDICTS)},
        "certified_by": {"enum": list(PROOFS)}, "premises.kind": {"enum": list(PREMISE_KINDS)},
        "guarantee.premises": {"enum": list(PREMISE_KINDS)}, "sampled.window_proof": {"enum": list(PROOFS)},
        "reasons": _strings(), "lmi.reasons": _strings(), "guarantee.reasons": _strings(),
        "input.overrides": _strings(),
    }  # fmt: skip
    dotted = f"{table}.{key}" if table else key
    if dotted in special:
        return {**special[dotted], "description": what}
    if not table and key in _certificate_tables():
        ref: Json = {"$ref": f"#/$defs/{key}"}
        if "null" in types:
            return {"anyOf": [ref, {"type": "null"}], "description": what}
        return {**ref, "description": what}
    kinds = types.split("|")
    return {"type": kinds[0] if len(kinds) == 1 else kinds, "description": what}


def _certificate_tables() -> set[str]:
    from .design.certificate import FIELDS

    return {t for t in FIELDS if t}


def certificate_schema() -> Json:
    """The certificate's JSON Schema (draft 2020-12): what ``exo-design certify --json`` writes."""
    from .design.certificate import FIELDS

    defs: Json = {"design-file": _body(design_schema())}
    tables: dict[str, Json] = {}
    for table, fields in FIELDS.items():
        props = {k.rstrip("?"): _certificate_field(table, k.rstrip("?"), t, what) for k, (t, what) in fields.items()}
        tables[table] = {"type": "object", "additionalProperties": False, "properties": props,
                         "required": sorted(k for k in fields if not k.endswith("?"))}  # fmt: skip
    defs.update({t: v for t, v in tables.items() if t})
    return {"$schema": DIALECT, "$id": "urn:exo-design:schema:certificate", "title": "exo_design gain certificate",
            "description": "What exo-design certify --json writes: Lemma 1's eps*, the LMI's evidence, the sampled "
                           "check, the premises, the guarantee and the verdicts (exo_design.design.certificate).",
            **tables[""], "$defs": defs}  # fmt: skip


# --- law certificate -----------------------------------------------------------------------------------------------
def law_certificate_schema() -> Json:
    """The law certificate's JSON Schema (draft 2020-12): what ``exo-design certify --json`` writes for a baseline
    law's design (:mod:`exo_design.design.law_certificate`)."""
    from .control import LAWS
    from .design.law_certificate import SCHEMA, VERDICTS

    def text(what: str) -> Json:
        return {"type": "string", "description": what}

    claim: Json = {"type": "object", "additionalProperties": False,
                   "required": ["verdict", "bound", "unit", "reason", "rests_on"],
                   "properties": {
                       "verdict": {"enum": list(VERDICTS), "description": "what theory gives the claim"},
                       "bound": {"type": ["number", "null"], "description": "the certified bound (its unit), or null"},
                       "ultimate": {"type": "number", "description": "the bound as t grows (optional)"},
                       "unit": text("the bound's unit"), "reason": text("why the verdict, in one sentence"),
                       "rests_on": {"type": "array", "items": {"type": "string"},
                                    "description": "the premises the verdict rests on"}}}  # fmt: skip
    claims = {"tracking": "||x1(t)|| (rad): the law's tracking claim",
              "disturbed": "what a disturbance leaves (Slotine-Li)",
              "equilibrium": "the offset of every equilibrium on a hold (PD with gravity compensation)",
              "set_point": "the convergence to it (PD with gravity compensation: the gain condition)",
              "torque_limits": "the drives' limits (never covered: theory gives nothing once they clip)",
              "sampled": "the device's sampled loop (not covered: the bounds are the continuous-time loop's)"}
    return {"$schema": DIALECT, "$id": "urn:exo-design:schema:law-certificate",
            "title": "exo_design law certificate",
            "description": "What exo-design certify --json writes for a baseline law's design: each claim's verdict, "
                           "bound and premises, and the evidence verify recomputes "
                           "(exo_design.design.law_certificate).",
            "type": "object", "additionalProperties": False,
            "required": ["schema", "law", "design", "premises", "claims", "evidence"],
            "properties": {
                "schema": {"const": SCHEMA, "description": "the format's name and version"},
                "law": {"enum": [k for k in LAWS if k != "paper"], "description": "the design's law"},
                "design": {"type": "object", "description": "the design, as its file would hold it"},
                "premises": {"type": ["object", "null"],
                             "description": "the derived premises the claims rest on (the paper's certificate's "
                                            "section), or null"},
                "claims": {"type": "object", "additionalProperties": False,
                           "required": ["tracking", "torque_limits", "sampled"],
                           "properties": {k: {**claim, "description": v} for k, v in claims.items()}},
                "evidence": {"type": ["object", "null"], "description": "the route's numbers (computed torque: the "
                                                                         "gains, c, v, gamma, b0 and the LMI's P_j "
                                                                         "and multipliers), or null"}}}  # fmt: skip


# --- all -----------------------------------------------------------------------------------------------------------
#: The file kinds, in the order the documentation lists them, and their schemas.
KINDS: dict[str, Callable[[], Json]] = {"design": design_schema, "scenario": scenario_schema,
                                        "campaign": campaign_schema, "requirements": requirements_schema,
                                        "certificate": certificate_schema,
                                        "law-certificate": law_certificate_schema}  # fmt: skip


def schema(kind: str) -> Json:
    """The JSON Schema of a file kind (:data:`KINDS`)."""
    return KINDS[kind]()


def field_types(kind: str) -> dict[str, Json]:
    """The field-type table of a TOML kind ("section.key" -> JSON Schema), for the tests that hold it to the loader."""
    from .design.schema import FIELD_TYPES

    if kind == "design":
        design_schema()
        return dict(FIELD_TYPES)
    return {"scenario": _scenario_types, "campaign": _campaign_types, "requirements": _requirements_types}[kind]()
