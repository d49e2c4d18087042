"""Published schemas (issue 25): `exo-design schema KIND` prints a JSON Schema (draft 2020-12) generated from the
loader's own tables; every shipped file of each kind and fresh certificates validate, and hostile files are refused
by both the schema and the loader."""

from __future__ import annotations

import json
import tomllib
from importlib import resources

import jsonschema
import pytest
from conftest import cli_here as _cli

from exo_design import ConfigError, campaign, requirements
from exo_design import formats as fm
from exo_design.cli import SCHEMA_KINDS
from exo_design.design.certificate import FIELDS, Certificate, certify, certify_cached
from exo_design.design.schema import FIELD_TYPES, design_schema
from exo_design.design.spec import SECTIONS, load_design, parse_design_text, shipped_designs
from exo_design.sim import scenario, scenario_format


def test_the_schema_is_a_valid_draft_2020_12_schema_and_the_command_prints_it():
    schema = design_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    r = _cli("schema", "design")
    assert r.returncode == 0 and json.loads(r.stdout) == schema


def test_the_field_table_holds_exactly_the_loaders_keys():
    keys = {f"{s}.{k}" for s, (req, opt) in SECTIONS.items() for k in req | opt}
    design_schema()
    assert set(FIELD_TYPES) == keys


@pytest.mark.parametrize("name", shipped_designs())
def test_every_shipped_design_validates(name):
    text = resources.files("exo_design.data").joinpath(f"designs/{name}.toml").read_text()
    jsonschema.validate(tomllib.loads(text), design_schema(), cls=jsonschema.Draft202012Validator)


PAPER = resources.files("exo_design.data").joinpath("designs/paper.toml").read_text()

HOSTILE = {  # a change to the paper's design -> what the loader names
    "unknown section": (lambda d: d.update(gain={"k1": 1.0}), "gain"),
    "missing section": (lambda d: d.pop("switching"), "switching"),
    "a below 1.01": (lambda d: d["switching"].update(a=1.0), "switching.a"),
    "fractional delay": (lambda d: d.setdefault("implementation", {}).update(delay=1.5), "implementation.delay"),
    "unknown proof": (lambda d: d.setdefault("check", {}).update(by="magic"), "check.by"),
    "rho_min zero": (lambda d: d["uncertainty"].update(rho_min=0.0), "uncertainty.rho_min"),
    "three poles": (lambda d: d["gains"].update(controller_poles=[-1.0, -2.0, -3.0]), "gains.controller_poles"),
    "observer start": (lambda d: d.setdefault("controller", {}).update(observer_start="later"),
                       "controller.observer_start"),
    "c = 1e308": (lambda d: d["uncertainty"].update(c=1e308), "uncertainty.c"),
    "negative torque limit": (lambda d: d.update(premises={"kind": "derived", "conditions": "clinical",
                                                           "torque_max": [-1.0, 80.0, 20.0, 2.0, 2.0]}),
                              "premises.torque_max"),
    "initial box beyond 10 rad": (lambda d: d.update(premises={"kind": "derived", "conditions": "clinical",
                                                                "initial_x1_joint": [1e-4, 1e-4, 1e-4, 1e-4, 11.0]}),
                                  "premises.initial_x1_joint"),
    "unknown key": (lambda d: d["switching"].update(speed=2.0), "switching"),
}  # fmt: skip


def _toml(doc) -> str:
    """A small TOML writer for these documents (tables of numbers, strings and lists)."""
    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    out = []
    for section, table in doc.items():
        out.append(f"[{section}]")
        out += [f"{k} = {val(v)}" for k, v in table.items()]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_designs_are_refused_by_the_schema_and_the_loader(case):
    change, field = HOSTILE[case]
    doc = tomllib.loads(PAPER)
    change(doc)
    errors = list(jsonschema.Draft202012Validator(design_schema()).iter_errors(doc))
    assert errors, case
    with pytest.raises(ConfigError) as exc:
        parse_design_text(_toml(doc), source="hostile.toml")
    assert field in str(exc.value), (case, str(exc.value))


# --- every kind ----------------------------------------------------------------------------------------------------
FOLDERS = {"design": "designs", "scenario": "scenarios", "campaign": "campaigns", "requirements": "requirements"}
LOADER_SECTIONS = {"scenario": scenario_format.SECTIONS, "campaign": campaign.SECTIONS, "requirements": requirements.SECTIONS}


def _validator(kind):
    return jsonschema.Draft202012Validator(fm.schema(kind))


def _errors(kind, doc):
    return list(_validator(kind).iter_errors(doc))


def test_the_command_offers_every_kind_and_prints_each_valid_schema():
    assert SCHEMA_KINDS == tuple(fm.KINDS)
    for kind in fm.KINDS:
        schema = fm.schema(kind)
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["$id"] == f"urn:exo-design:schema:{kind}"
    r = _cli("schema", "certificate")
    assert r.returncode == 0 and json.loads(r.stdout) == fm.schema("certificate")


@pytest.mark.parametrize("kind", sorted(LOADER_SECTIONS))
def test_each_field_type_table_holds_exactly_the_loaders_keys(kind):
    """The schema's types cover every key the loader accepts and nothing else (the sub-tables are keys of their
    parents, so they appear both as a key and as a section)."""
    sections = LOADER_SECTIONS[kind]
    keys = {f"{s}.{k}" if s else k for s, (req, opt) in sections.items() for k in req | opt}
    keys -= {f"{s}.kind" for s in sections if s.startswith(("reference.", "fault.", "interaction."))}  # a const
    assert set(fm.field_types(kind)) == keys


def _shipped(kind):
    folder = resources.files("exo_design.data").joinpath(FOLDERS[kind])
    return sorted(f.name for f in folder.iterdir() if f.name.endswith(".toml"))


@pytest.mark.parametrize("kind,name", [(k, n) for k in FOLDERS for n in _shipped(k)])
def test_every_shipped_file_of_each_kind_validates(kind, name):
    text = resources.files("exo_design.data").joinpath(f"{FOLDERS[kind]}/{name}").read_text()
    assert not [e.message for e in _errors(kind, tomllib.loads(text))]


def test_the_shipped_files_are_all_counted():
    """Every kind has shipped files, and the scenarios are those the package lists (none escapes the test above)."""
    assert all(_shipped(k) for k in FOLDERS)
    assert {n.removesuffix(".toml") for n in _shipped("scenario")} == set(scenario.shipped_scenarios())


def test_a_fresh_certificate_from_the_command_validates(tmp_path):
    out = tmp_path / "paper.json"
    r = _cli("certify", "paper", "--json", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert not [(list(e.absolute_path), e.message) for e in _errors("certificate", doc)]
    jsonschema.validate(doc["design"], design_schema(), cls=jsonschema.Draft202012Validator)


@pytest.mark.parametrize("name,sets", [
    ("second-arm", []),
    ("paper", ["check.eps=0.02", 'check.by="lemma1"']),
    ("clinical-tuned", ['premises.kind="derived"', 'premises.conditions="clinical"']),
])  # fmt: skip
def test_certificates_of_other_shapes_validate(name, sets):
    """Six joints, an operating eps under Lemma 1, derived premises with their region, plant set and torque floor."""
    doc = certify(load_design(name, sets)).to_dict()
    assert not [(list(e.absolute_path), e.message) for e in _errors("certificate", doc)]


def test_the_certificate_table_names_every_field_certify_writes():
    doc = certify(load_design("clinical-tuned", ['premises.kind="derived"', 'premises.conditions="clinical"']))
    doc = doc.to_dict()
    for table, fields in FIELDS.items():
        where = doc if not table else doc[table]
        assert set(where) <= {k.rstrip("?") for k in fields}, table
        assert {k for k in fields if not k.endswith("?")} <= set(where), table


CERT_HOSTILE = {  # a change to a fresh certificate -> the field the reader names
    "missing verdicts": (lambda d: d.pop("verdicts"), "verdicts"),
    "verdict a number": (lambda d: d.update(verdict=1), "verdict"),
    "unknown top field": (lambda d: d.update(extra=1.0), "extra"),
    "sigma a string": (lambda d: d.update(sigma="153"), "sigma"),
    "lmi without evidence": (lambda d: d["lmi"].pop("evidence"), "lmi.evidence"),
    "sampled delay fractional": (lambda d: d["sampled"].update(delay=1.5), "sampled.delay"),
}


@pytest.mark.parametrize("case", sorted(CERT_HOSTILE))
def test_hostile_certificates_are_refused_by_the_schema_and_the_reader(case):
    change, field = CERT_HOSTILE[case]
    doc = certify_cached("paper").to_dict()  # a fresh document each time: mutated below
    change(doc)
    assert _errors("certificate", doc), case
    with pytest.raises(ConfigError) as exc:
        Certificate.from_json(json.dumps(doc), source="hostile.json")
    assert exc.value.key == field, (case, str(exc.value))


def _shipped_doc(kind, name):
    return tomllib.loads(resources.files("exo_design.data").joinpath(f"{FOLDERS[kind]}/{name}.toml").read_text())


SCENARIO_HOSTILE = {  # a change to the shipped "paper" scenario -> the field the loader names
    "unknown top key": (lambda d: d.update(horizn=10.0), "horizn"),
    "horizon 1e308": (lambda d: d.update(horizon=1e308), "horizon"),
    "unknown reference kind": (lambda d: d.update(reference={"kind": "spline"}), "reference.kind"),
    "hold without q": (lambda d: d.update(reference={"kind": "hold"}), "reference.q"),
    "sinusoid with q": (lambda d: d["reference"].update(q=[0.0] * 5), "reference"),
    "negative rho": (lambda d: d.update(fault=[{"time": 4.0, "kind": "effectiveness", "rho": -1.0}]),
                     "fault[1].rho: expected"),
    "friction without v_s": (lambda d: d.update(fault=[{"time": 1.0, "kind": "friction", "f": 0.5}]),
                             "fault[1].v_s: missing"),
    "supervisor kind": (lambda d: d["supervisor"].update(kind="oracle"), "supervisor.kind"),
    "adaptation a string": (lambda d: d["supervisor"].update(adaptation="yes"), "supervisor.adaptation"),
    "reltol 1": (lambda d: d.setdefault("solver", {}).update(reltol=1.0), "solver.reltol"),
    "delay fractional": (lambda d: d.update(implementation={"sample_rate": 1e3, "delay": 0.5}),
                         "implementation.delay"),
    "perturb 3": (lambda d: d.update(controller={"form": "links", "perturb": {"mass": 3.0}}),
                  "controller.perturb.mass"),
    "plant form": (lambda d: d.update(plant={"form": "rigid"}), "plant.form"),
    "unknown constant": (lambda d: d.update(plant={"overrides": {"I99": 1.0}}), "plant.overrides.I99"),
}  # fmt: skip


CAMPAIGN_HOSTILE = {
    "no runs": (lambda d: d.pop("runs"), "runs"),
    "runs 0": (lambda d: d.update(runs=0), "runs"),
    "seed negative": (lambda d: d.update(seed=-1), "seed"),
    "rho inverted past the limit": (lambda d: d["vary"].update(rho=[0.5, 2e3]), "vary.rho"),
    "three-point interval": (lambda d: d["vary"].update(fault_time=[1.0, 2.0, 3.0]), "vary.fault_time"),
    "vary plant": (lambda d: d["vary"].update(plant="worst"), "vary.plant"),
    "unknown vary key": (lambda d: d["vary"].update(mass=[1.0, 2.0]), "vary"),
    "initial_q 11": (lambda d: d["vary"].update(initial_q=11.0), "vary.initial_q"),
}


#: kind -> (the shipped file the cases change, its cases, the loader of a parsed document)
PARSED_HOSTILE = {
    "scenario": ("paper", SCENARIO_HOSTILE, lambda doc: scenario.parse_scenario(doc, source="hostile.toml")),
    "campaign": ("paper-tolerances", CAMPAIGN_HOSTILE,
                 lambda doc: campaign.parse_campaign(doc, source="hostile.toml", base=None)),
}  # fmt: skip


@pytest.mark.parametrize("kind,case", [(k, c) for k, (_, cases, _) in PARSED_HOSTILE.items() for c in sorted(cases)])
def test_hostile_scenarios_and_campaigns_are_refused_by_the_schema_and_the_loader(kind, case):
    name, cases, parse = PARSED_HOSTILE[kind]
    change, field = cases[case]
    doc = _shipped_doc(kind, name)
    change(doc)
    assert _errors(kind, doc), case
    with pytest.raises(ConfigError) as exc:
        parse(doc)
    assert field in str(exc.value), (case, str(exc.value))


def _inline(v):
    """A TOML value as written inline (tables as inline tables), for any nesting of these documents."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_inline(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_inline(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


REQUIREMENTS_HOSTILE = {
    "unknown requirement": (lambda d: d["requirements"].update(comfort={}), "requirements"),
    "objective certified": (lambda d: d.update(objective="certified"), "objective"),
    "four torque limits": (lambda d: d["requirements"]["torque"].update(max=[1.0, 2.0, 3.0, 4.0]),
                           "requirements.torque.max"),
    "tracking bound 0": (lambda d: d["requirements"]["tracking"].update(bound=0.0), "requirements.tracking.bound"),
    "certified with a bound": (lambda d: d["requirements"]["certified"].update(bound=1.0), "requirements.certified"),
    "unknown variable": (lambda d: d["variables"].update(gain_k9=[0.0, 1.0]), "variables.gain_k9"),
    "pass fraction 2": (lambda d: d.update(pass_fraction=2.0), "pass_fraction"),
    "popsize 0": (lambda d: d["search"].update(popsize=0), "search.popsize"),
    "conditions runs 0": (lambda d: d["conditions"].update(runs=0), "conditions.runs"),
    "guaranteed premises": (lambda d: d["requirements"].update(guaranteed={"bound": 0.01, "premises": "moon"}),
                            "requirements.guaranteed.premises"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(REQUIREMENTS_HOSTILE))
def test_hostile_requirements_are_refused_by_the_schema_and_the_loader(case, tmp_path):
    change, field = REQUIREMENTS_HOSTILE[case]
    doc = _shipped_doc("requirements", "clinical")
    change(doc)
    assert _errors("requirements", doc), case
    path = tmp_path / "hostile.toml"
    path.write_text("".join(f"{json.dumps(k)} = {_inline(v)}\n" for k, v in doc.items()))
    assert tomllib.loads(path.read_text()) == doc  # the writer round-trips
    with pytest.raises(ConfigError) as exc:
        requirements.load_requirements(path)
    assert field in str(exc.value), (case, str(exc.value))
