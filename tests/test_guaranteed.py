"""The requirement 'guaranteed', the operating envelope's warning and the guarantee's torque check (issue 23)."""

import dataclasses
import json
import math

import pytest
from conftest import cli_here as _cli

from exo_design.check import envelope_note, guaranteed_value, with_premises
from exo_design.config import ConfigError
from exo_design.design.certificate import certify
from exo_design.design.spec import load_design
from exo_design.requirements import load_requirements
from exo_design.sim import load_scenario
from exo_design.sim.envelope import envelope_breaches, envelope_warning

DERIVED = ['premises.kind="derived"', 'premises.conditions="clinical"']



def _requirements(tmp_path, table):
    from importlib import resources

    text = resources.files("exo_design.data").joinpath("requirements/clinical.toml").read_text()
    f = tmp_path / "req.toml"
    f.write_text(text + "\n" + table)
    return f


def test_the_requirement_imposes_the_conditions_premises(tmp_path):
    req = load_requirements(_requirements(tmp_path, "[requirements.guaranteed]\nbound = 0.01\n"))
    g = req.requirement("guaranteed")
    assert g.bound == (0.01,) and g.premises == "clinical"  # the conditions' scenario names the conditions
    d = with_premises(req, load_design("clinical-tuned"))
    # the initial set is the measurement's error (the reference starts at the measured pose; issue 41): half the
    # 16-bit encoder's quantum and the noise at 4 sigma, per joint
    error = 5**0.5 * (math.pi / 65536 + 4 * 5e-5)
    assert d.premises_kind == "derived" and d.plant_set.tolerance == 1.0 and d.region.initial_x1 == pytest.approx(
        error, rel=2e-4)
    assert d.region.torque_max == (15.0, 140.0, 35.0, 5.0, 5.0)
    # neither shipped design meets it, and each says why
    for name in ("paper", "clinical-tuned"):
        v = guaranteed_value(g, with_premises(req, load_design(name)))
        assert v["margin"] < 0 and v["certified_for_plant_set"] is False and v["reason"], v


@pytest.mark.parametrize(("table", "field"), [
    ("[requirements.guaranteed]\nbound = 0.0\n", "requirements.guaranteed.bound"),
    ("[requirements.guaranteed]\nbound = 1e308\n", "requirements.guaranteed.bound"),
    ("[requirements.guaranteed]\nbound = 0.01\npremises = \"moon\"\n", "requirements.guaranteed.premises"),
    ("[requirements.guaranteed]\n", "requirements.guaranteed.bound"),
])  # fmt: skip
def test_bad_guaranteed_requirements_name_the_field(tmp_path, table, field):
    with pytest.raises(ConfigError) as exc:
        load_requirements(_requirements(tmp_path, table))
    assert exc.value.key == field


def test_the_envelope_of_a_derived_design_warns_in_one_line():
    des = load_design("clinical-tuned", DERIVED)
    clinical = load_scenario("clinical")
    assert envelope_breaches(dataclasses.replace(clinical, patient=None), des) == []  # its own conditions
    assert [b for b in envelope_breaches(clinical, des) if "a wearer on the links" not in b] == []  # and a wearer
    paper = load_scenario("paper")
    found = envelope_breaches(paper, des)
    assert any("initial offset" in f for f in found) and any("reference rate" in f for f in found)
    line = envelope_warning(paper, des)
    assert line.startswith("warning:") and "\n" not in line
    assert envelope_warning(paper, load_design("clinical-tuned")) is None  # assumed premises hold by assumption
    r = _cli("simulate", "paper", "--design", "clinical-tuned", "--set", "horizon=0.5", "--quiet")
    assert "warning" not in r.stderr  # the shipped clinical-tuned assumes its premises: nothing to leave


def test_check_warns_when_the_conditions_leave_the_envelope():
    req = load_requirements("clinical")
    des = load_design("clinical-tuned", [*DERIVED, "premises.initial_x1=0.0"])
    note = envelope_note(req, des)
    assert note is not None and "initial offset" in note and "\n" not in note  # the measurement's error > 0
    own = envelope_note(req, load_design("clinical-tuned", DERIVED))  # the drawn wearers alone leave its plant set
    assert own is not None and "wearer" in own and "initial offset" not in own


def test_the_guarantee_checks_the_torque_against_the_regions_limits():
    cert = certify(load_design("clinical-tuned", [*DERIVED, "premises.tolerance=0.0"])).to_dict()
    g = cert["guarantee"]
    tau = g["torque_envelope"]
    assert len(tau) == 5 and all(t > 0 for t in tau)
    assert any("computed torque" in r for r in g["reasons"]) and g["invariant"] is False
    terms = cert["premises"]["evidence"]["terms"]
    # the envelope's formula, by hand, on joint 2
    reg = cert["premises"]["region"]
    rate = reg["qd_max"] + g["envelope"]["x2"] + g["envelope"]["e2"]
    by_hand = terms["Mh_row_2"] * (reg["qdd_max"] + g["envelope"]["u"]) + terms["Hh_2"] * rate**2 + terms["Gh_2"]
    # the path verifies here, so the moving equilibrium's route is carried too: each joint's bound is the smaller
    assert "shifted" in g and g["torque_envelope_norm"][1] == pytest.approx(by_hand, rel=1e-12)
    assert tau[1] == pytest.approx(min(by_hand, g["shifted"]["torque"][1]), rel=1e-12)
    # gravity alone: Gh_2 bounds the nominal gravity torque of joint 2 over the box (44 N m at the reach pose)
    assert 30.0 < terms["Gh_2"] < 80.0


@pytest.mark.parametrize("key, value", [("torque_max", "[5.0, 80.0]"), ("torque_max", "[5.0, 80.0, 20.0, 2.0, -2.0]"),
                                        ("torque_max", "[5.0, 80.0, 20.0, 2.0, nan]"),
                                        ("initial_x1_joint", "[1e-4, 1e-4]")])  # fmt: skip
def test_bad_torque_limits_name_the_field(key, value):
    r = _cli("certify", "clinical-tuned", *(x for s in DERIVED for x in ("--set", s)), "--set",
             f"premises.{key}={value}")
    assert r.returncode == 2 and f"premises.{key}" in r.stderr and len(r.stderr.strip().splitlines()) == 1



@pytest.mark.parametrize("design", ["paper", "clinical-tuned"])
def test_check_with_the_guarantee_fails_the_shipped_designs_saying_why(tmp_path, design):
    f = _requirements(tmp_path, "[requirements.guaranteed]\nbound = 0.01\n")
    r = _cli("check", str(f), design, "--runs", "1", "--workers", "0", "--quiet", "--json", str(tmp_path / "c.json"))
    assert r.returncode == 1, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("guaranteed:"))
    assert "'clinical'" in line and ("not certified" in line or "not verified" in line), line
    doc = json.loads((tmp_path / "c.json").read_text())  # every margin a finite number (JSON has no infinity)
    assert all(all(abs(v["margin"]) < 1e3 for v in row["values"].values()) for row in doc["rows"])


def test_the_torque_floor_bounds_every_envelope_from_below():
    """The floor (the envelope at the equilibrium of a constant delta of norm v) is below the envelope of any verified
    set, joint by joint, and the set's command reaches at least v / rho_max (an independent closed form)."""
    cert = certify(load_design("clinical-tuned", [*DERIVED, "premises.tolerance=0.0"])).to_dict()
    g = cert["guarantee"]
    assert all(f <= t * (1 + 1e-12) for f, t in zip(g["torque_floor"], g["torque_envelope"], strict=True))
    assert g["envelope"]["u"] >= g["v"] / 1.2 * (1 - 1e-9)  # rho_max = 1.2
    terms, reg = cert["premises"]["evidence"]["terms"], cert["premises"]["region"]
    by_hand = terms["Mh_row_1"] * (reg["qdd_max"] + g["v"] / 1.2) + terms["Hh_1"] * reg["qd_max"] ** 2 + terms["Gh_1"]
    assert g["torque_floor"][0] == pytest.approx(by_hand, rel=1e-12)


def test_the_clinical_torque_limits_cannot_be_certified_on_norm_premises():
    """Why no design is certified for the clinical conditions on norm premises: joint 1's floor is twice its 15 N m
    (issue 42 takes the per-joint premises into the proof)."""
    g = certify(load_design("clinical-tuned", DERIVED)).to_dict()["guarantee"]
    assert g["torque_floor"][0] > 15.0 * 2  # ||Mh_1,:|| about 4.9 kg m^2 times the command's floor
    line = next(r for r in g["reasons"] if r.startswith("no design can keep"))
    assert "joint 1" in line and "of its 15" in line
