"""Published schemas (issue 25): `exo-design schema design` prints a JSON Schema (draft 2020-12) generated from
the loader's own tables; every shipped design validates, and hostile designs are refused by both."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from importlib import resources

import jsonschema
import pytest

from exo_design import ConfigError
from exo_design.design.schema import FIELD_TYPES, design_schema
from exo_design.design.spec import SECTIONS, parse_design_text, shipped_designs


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "exo_design.cli", *args], capture_output=True, text=True)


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
