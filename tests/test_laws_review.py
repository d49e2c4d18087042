"""The review of the laws side by side (issue 43, items 3 and 4): the shipped baselines' requirements extend the
clinical ones with the same budget, the section's measures against closed forms, and the finding's sentence."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib
from types import SimpleNamespace

import jsonschema
import numpy as np
import pytest
from test_tune import SMALL

from exo_design import ConfigError
from exo_design.formats import requirements_schema
from exo_design.patient.population import patient_strata
from exo_design.report import laws
from exo_design.requirements import load_requirements

BASELINES = ("clinical-pd", "clinical-ct", "clinical-smc", "clinical-sl")


def _same_conditions(a, b):
    skip = {"sha256", "source", "name", "key"}  # the file's own labels; the runs draw by (seed, run) alone
    return all(getattr(a, f.name) == getattr(b, f.name) for f in dataclasses.fields(a) if f.name not in skip)


@pytest.mark.parametrize("name", BASELINES)
def test_each_baselines_requirements_are_clinicals_with_the_same_budget(name):
    """Everything but the base design and the variables is clinical's, and so is the budget: the population
    (popsize x variables), the generations and the search runs; the file validates against the schema."""
    clinical, req = load_requirements("clinical"), load_requirements(name)
    assert _same_conditions(req.conditions, clinical.conditions)
    assert req.requirements == clinical.requirements and req.objective == clinical.objective
    assert req.pass_fraction == clinical.pass_fraction
    assert req.search.popsize * len(req.variables) == clinical.search.popsize * len(clinical.variables) == 42
    for key in ("maxiter", "runs", "seed", "validation_runs", "validation_seed", "margin", "exclude"):
        assert getattr(req.search, key) == getattr(clinical.search, key), key
    assert req.base.law is not None and all(v.name.startswith("law_") for v in req.variables)
    assert "extends clinical:" in req.text and req.sha256 != clinical.sha256
    from importlib import resources

    doc = tomllib.loads(resources.files("exo_design.data").joinpath("requirements", f"{name}.toml").read_text())
    jsonschema.validate(doc, requirements_schema(), cls=jsonschema.Draft202012Validator)


def test_a_file_extends_another_and_its_hash_covers_both(tmp_path):
    parent = tmp_path / "parent.toml"
    parent.write_text(SMALL)
    child = tmp_path / "child.toml"
    child.write_text('extends = "parent.toml"\n[about]\nname = "child"\n[search]\nruns = 1\nseed = 3\npopsize = 3\n'
                     'maxiter = 1\nvalidation_runs = 2\nvalidation_seed = 11\n[variables]\neps0 = [0.05, 0.2]\n')
    p, c = load_requirements(parent), load_requirements(child)
    assert _same_conditions(c.conditions, p.conditions) and c.requirements == p.requirements
    assert c.name == "child" and c.search.runs == 1 and [v.name for v in c.variables] == ["eps0"]
    before = c.sha256
    parent.write_text(SMALL.replace("bound = 0.01", "bound = 0.02"))
    again = load_requirements(child)
    assert again.sha256 != before and again.requirement("tracking").bound == (0.02,)


@pytest.mark.parametrize("text,says", [
    ('extends = "nowhere.toml"\n[variables]\neps0 = [0.05, 0.2]\n', "cannot be read"),
    ('extends = 3\n[variables]\neps0 = [0.05, 0.2]\n', "expected a requirements file"),
    ('extends = "child.toml"\n[variables]\neps0 = [0.05, 0.2]\n', "one level only"),
])  # fmt: skip
def test_a_bad_extends_is_refused_naming_the_field(tmp_path, text, says):
    (tmp_path / "child.toml").write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_requirements(tmp_path / "child.toml")
    assert exc.value.key == "extends" and says in exc.value.detail


def test_the_schema_takes_an_extending_file_and_refuses_one_without_variables():
    v = jsonschema.Draft202012Validator(requirements_schema())
    assert v.is_valid({"extends": "clinical", "variables": {"eps0": [0.05, 0.2]}})
    assert not v.is_valid({"extends": "clinical"})
    assert not v.is_valid({"variables": {"eps0": [0.05, 0.2]}})  # a file of its own needs every table


def test_fault_measures_against_a_closed_form():
    """||x1|| = 1e-3 before the fault at 5 s, 0.05 e^{-(t - 5)} after: it is above 0.01 until ln 5 s after it."""
    t = np.linspace(0.0, 8.0, 80_001)
    e = np.where(t < 5.0, 1e-3, 0.05 * np.exp(-(t - 5.0)))
    x1 = np.zeros((t.size, 5))
    x1[:, 1] = e
    tau = np.zeros((t.size, 5))
    tau[:, 0] = np.where(t < 5.0, 1.0, 3.0 * np.exp(-(t - 5.0)))
    r = SimpleNamespace(t=t, x1=x1, tau=tau, fault_times=(5.0,))
    m = laws.fault_measures(r, 0.01, 1.0, [15.0, 140.0, 35.0, 5.0, 5.0])
    assert m["steady"] == pytest.approx(1e-3, rel=1e-12) and m["after"] == pytest.approx(0.05, rel=1e-12)
    assert m["recovery"] == pytest.approx(np.log(5.0), abs=2e-4)
    assert m["torque_after"] == pytest.approx(3.0 / 15.0, rel=1e-12)


def _row(mass, sex, margins, status="ok"):
    return {"inputs": {"patient": {"body_mass": mass, "sex": sex}}, "status": status,
            "values": {k: {"margin": m} for k, m in margins.items()},
            "meets": status == "ok" and all(m >= 0 for m in margins.values())}  # fmt: skip


def test_the_simulated_fraction_agrees_with_the_strata_count():
    """In one stratum, the fraction meeting every simulated requirement is patient_strata's own count."""
    rng = np.random.default_rng(3)
    rows = [_row(70.0, "male", {"torque": rng.normal(0.1), "tracking": rng.normal(0.1), "certified": -1.0},
                 "ok" if i % 7 else "failed") for i in range(40)]  # fmt: skip
    res = SimpleNamespace(rows=tuple(rows))
    (stratum,) = patient_strata(rows)
    assert laws.simulated_fraction(res) == pytest.approx(stratum["simulated"], abs=1e-12)
    assert 0.0 < laws.simulated_fraction(res) < 1.0


def _check(frac, tracking, certified=0.0):
    rows = tuple(_row(70.0, "male", {"tracking": 1.0 if i < round(10 * frac) else -1.0}) for i in range(10))
    table = ({"requirement": "tracking", "worst_value": tracking, "fraction": frac},
             {"requirement": "certified", "worst_value": None, "fraction": certified})  # fmt: skip
    return SimpleNamespace(rows=rows, table=table, fraction=0.0)


def _run(after):
    t = np.linspace(0.0, 8.0, 801)
    x1 = np.zeros((t.size, 5))
    x1[:, 0] = np.where(t < 5.0, 1e-4, after)
    return SimpleNamespace(t=t, x1=x1, tau=np.zeros((t.size, 5)), fault_times=(5.0,))


@pytest.mark.parametrize("fracs,tracks,says", [
    ((1.0, 0.9, 1.0), (3e-4, 1e-3, 6e-3), "earns its complexity on tracking"),
    ((1.0, 1.0), (3e-4, 4e-4), "buys little over it"),
    ((0.8, 1.0), (3e-4, 1e-3), "does not earn its complexity"),
])  # fmt: skip
def test_the_finding_follows_the_numbers(fracs, tracks, says):
    """The best baseline is the one meeting the most, then tracking best; the sentence quotes both."""
    labels = ["paper's law", *[f"law {i}" for i in range(1, len(fracs))]]
    results = {lb: _check(f, tr) for lb, f, tr in zip(labels, fracs, tracks, strict=True)}
    runs = {lb: _run(10 * tr) for lb, tr in zip(labels, tracks, strict=True)}
    s = laws.verdict_sentence(results, runs, 0.01, 1.0, [15.0] * 5)
    best = max(range(1, len(fracs)), key=lambda i: (fracs[i], -tracks[i]))
    assert says in s and f"({labels[best]})" in s and "no law, the paper's included" in s
    closest = min(range(1, len(fracs)), key=lambda i: tracks[i])
    assert (f"{labels[closest]} tracks closer" in s) == (closest != best)


@pytest.mark.parametrize("name", BASELINES)
def test_check_runs_each_shipped_baseline_and_prints_its_fractions(name, tmp_path):
    out = tmp_path / "check.json"
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "check", "clinical", name, "--runs", "2", "--workers",
                        "0", "--quiet", "--json", str(out)], capture_output=True, text=True)  # fmt: skip
    assert r.returncode in (0, 1), r.stderr[-2000:]
    assert "tracking" in r.stdout and "law without a run certificate" in r.stdout
    got = json.loads(out.read_text())
    assert got["design"] == name and got["runs"] == 2 and 0.0 <= got["fraction"] <= 1.0


def test_the_noise_study_at_the_clinical_level_is_the_nominal_run_and_more_noise_costs_tracking():
    """The noise study's row at the clinical level (5e-5 rad) is the section's nominal run (the same scenario, the
    same seeded noise); ten times the noise does not track better (steady ||x1|| before the fault)."""
    req = load_requirements("clinical")
    designs = {"paper's law": "clinical-tuned", "computed torque": "ct-base"}
    rows = laws.noise_rows(req, designs, levels=(5e-5, 5e-4), horizon=5.5)
    runs = laws.nominal_runs(req, designs, horizon=5.5)
    settle = laws.tracking_window(req)[1]
    for lb, r in runs.items():
        m = laws.fault_measures(r, float("inf"), settle, laws.torque_ratings(req))
        at = {row["noise"]: row for row in rows if row["law"] == lb}
        assert not at[5e-5]["failed"] and at[5e-5]["steady"] == pytest.approx(m["steady"], rel=1e-12)
        assert at[5e-4]["steady"] > at[5e-5]["steady"]
    table = laws.noise_table(rows)
    assert table.count("\n") == 2 + len(designs) and "noise 5e-4 rad" in table


def test_the_certificate_table_says_what_each_certificate_proves():
    """Each baseline's row holds its law certificate's verdicts (certify_law on the clinical premises): PD's
    equilibrium bound with its number, sliding mode's reason naming the joint, and the drives' limits and the
    sampled loop not covered; the paper's row its verdict and its sampled eps_min."""
    from exo_design.design.law_certificate import certify_law
    from exo_design.design.spec import load_design
    from exo_design.fmt import fmt
    from exo_design.report.premises import DERIVED_CLINICAL

    table = laws.certificate_table({"PD": "clinical-pd", "sliding mode": "clinical-smc"})
    rows = table.splitlines()
    assert len(rows) == 4 and rows[0].count("|") == 4
    pd = certify_law(load_design("clinical-pd", DERIVED_CLINICAL)).claims
    assert f"equilibrium: certified, ‖e‖ ≤ {fmt(pd['equilibrium']['bound'])} rad" in rows[2]
    assert "set point: not covered" in rows[2] and "torque limits: not covered; sampled loop: not covered" in rows[2]
    smc = certify_law(load_design("clinical-smc", DERIVED_CLINICAL)).claims["tracking"]
    assert smc["verdict"] == "not certified" and "on joint 1" in smc["reason"] and "on joint 1" in rows[3]
