"""The safe set (Remark 5, issue 32 item 4): joint range, rates and torque, each its own claim with its margin.

The claims are read from the guarantee's envelope; the tests recompute each margin from the envelope, the region
and the links table's ranges (read from the TOML file and converted by hand), and check that `verify` refuses a
tampered claim.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from importlib import resources

import pytest
from conftest import cli_here as _cli

from exo_design.design.certificate import certify_cached
from exo_design.design.certificate.safe_set import CLAIMS, arm_limits, safe_set_section
from exo_design.design.premises import parse_premises
from exo_design.design.spec import load_design

RHO = (0.6, 1.2)
DERIVED = ['premises.kind="derived"', 'premises.conditions="clinical"']



def _region(**changes):
    _, region, _ = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    return dataclasses.replace(region, **changes)


def test_the_arm_limits_are_the_links_tables_ranges():
    doc = tomllib.loads(resources.files("exo_design.data").joinpath("links_akb.toml").read_text())
    by_hand = [(lo * math.pi / 180, hi * math.pi / 180) for lo, hi in (ln["range_deg"] for ln in doc["link"][:5])]
    limits, source = arm_limits("full", 5)
    assert [x for pair in limits for x in pair] == pytest.approx([x for pair in by_hand for x in pair], rel=1e-15)
    assert "PUMA 560" in source and "AAOS" in source


def _guarantee(x1=0.01, x2=0.1, e2=0.05, tau=(1.0, 50.0, 10.0, 0.5, 0.5), invariant=True):
    return {"envelope": {"x1": x1, "x2": x2, "e2": e2, "u": 1.0}, "torque_envelope": list(tau), "invariant": invariant}


def test_each_claims_margin_is_its_closed_form():
    region = _region()
    s = safe_set_section(_guarantee(), region, "full")
    limits, _ = arm_limits("full", 5)
    jr = s["claims"]["joint_range"]
    for i, e in enumerate(jr["joints"]):
        lo, hi = region.q_min[i] + region.x1_max - 0.01, region.q_max[i] - region.x1_max + 0.01
        assert e["range"] == pytest.approx([lo, hi], rel=1e-15)
        assert e["margin"] == pytest.approx(min(lo - limits[i][0], limits[i][1] - hi), rel=1e-15)
    # the clinical reach is inside the exoskeleton's stops (issue 41): the nearest is the elbow's full extension
    # (q3 = 90 degrees), the reach's 1.40 rad plus the region's x1_max and the guarantee's X1 short of it
    assert jr["holds"] is True and min(jr["joints"], key=lambda e: e["margin"])["joint"] == 3
    assert jr["margin"] == pytest.approx(math.pi / 2 - (region.q_max[2] - region.x1_max + 0.01), rel=1e-12)
    assert "holds with a margin of" in jr["reasons"][0] and "AAOS" in jr["limits_from"]
    r = s["claims"]["rates"]
    assert r["holds"] is True and r["margin"] == pytest.approx(min(0.5 - 0.1, 0.5 - 0.05), rel=1e-15)
    assert [e["rate_max"] for e in r["joints"]] == pytest.approx([b + 0.1 for b in region.qd_joint_max], rel=1e-15)
    t = s["claims"]["torque"]
    assert t["holds"] is True
    assert t["margin"] == pytest.approx(min(lim - x for lim, x in zip(region.torque_max, _guarantee()["torque_envelope"],
                                                                     strict=True)), rel=1e-15)  # fmt: skip
    assert s["holds"] is True and set(s["claims"]) == set(CLAIMS)


def test_a_claim_holds_only_inside_the_region_and_its_limits():
    inside = _region(q_min=(-0.05, 0.25, -0.5, -0.05, -0.3), q_max=(0.4, 0.7, 0.6, 0.35, 0.05))
    ok = safe_set_section(_guarantee(), inside, "full")
    assert ok["holds"] is True and all(ok["claims"][c]["holds"] for c in CLAIMS)
    out = safe_set_section(_guarantee(invariant=False), inside, "full")  # the premises are not proven to hold
    assert not any(out["claims"][c]["holds"] for c in CLAIMS)
    assert all(out["claims"][c]["reasons"][0].startswith("not proven") for c in CLAIMS)
    hot = safe_set_section(_guarantee(tau=(1.0, 141.0, 10.0, 0.5, 0.5)), inside, "full")["claims"]["torque"]
    assert hot["holds"] is False and hot["margin"] == pytest.approx(-1.0, rel=1e-12) and "joint 2" in hot["reasons"][0]
    fast = safe_set_section(_guarantee(x2=0.6), inside, "full")["claims"]["rates"]
    assert fast["holds"] is False and fast["margin"] == pytest.approx(-0.1, rel=1e-12)
    assert safe_set_section(None, inside, "full") is None
    bare = safe_set_section({"invariant": False, "reasons": ["no guarantee"]}, inside, "full")  # no envelope
    assert bare["holds"] is False and all(bare["claims"][c]["margin"] is None for c in CLAIMS)
    assert safe_set_section(_guarantee(), None, "full") is None  # assumed premises: no region, no claims


@pytest.fixture(scope="module")
def cert_file(tmp_path_factory):
    """clinical-tuned on the clinical premises with the plant set shrunk to the nominal constants: its LMI verifies
    on the path, so the guarantee has an envelope (which leaves the region: nothing is proven)."""
    out = tmp_path_factory.mktemp("safe") / "c.json"
    r = _cli("certify", "clinical-tuned", *[x for s in [*DERIVED, "premises.tolerance=0.0"] for x in ("--set", s)],
             "--json", str(out))  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    return out, r.stdout


def test_certify_states_the_claims_and_verify_refuses_a_tampered_one(cert_file, tmp_path):
    path, stdout = cert_file
    doc = json.loads(path.read_text())
    s, g = doc["safe_set"], doc["guarantee"]
    assert set(s["claims"]) == set(CLAIMS) and s["holds"] is False and g["invariant"] is False
    assert all(s["claims"][c]["reasons"][0].startswith("not proven") for c in CLAIMS)
    env = g["envelope"]
    assert s["claims"]["joint_range"]["x1"] == pytest.approx(env["x1"], rel=1e-15)
    tq = s["claims"]["torque"]["joints"]
    assert [e["envelope"] for e in tq] == pytest.approx(g["torque_envelope"], rel=1e-15)
    assert sum(r.startswith("safe set: ") for r in doc["reasons"]) == 3
    line = next(x for x in stdout.splitlines() if x.startswith("safe set"))
    assert "joint range" in line and "torque" in line and "rates" in line
    d2 = copy.deepcopy(doc)
    d2["safe_set"]["claims"]["torque"]["margin"] = 1.0
    p = tmp_path / "t.json"
    p.write_text(json.dumps(d2))
    r = _cli("verify", str(p))
    assert r.returncode == 1 and "safe_set.claims.torque.margin" in r.stdout, r.stdout + r.stderr
    paper = certify_cached(load_design("paper")).to_dict()
    assert paper["safe_set"] is None and paper["premises"]["kind"] == "assumed"  # no claims about a plant


def test_without_a_guarantee_the_claim_still_reports_the_references_margin_inside_the_stops():
    """Issue 41: the joint-range claim is computed against the device's stops, and says which (limits_from); with
    no guaranteed set it proves nothing, but the clinical reach (the region's box less x1_max) is reported inside
    the stops with its margin: the elbow's 1.40 rad against its full extension at pi/2."""
    region = _region()
    bare = safe_set_section({"invariant": False, "reasons": ["no guarantee"]}, region, "full")
    jr = bare["claims"]["joint_range"]
    assert jr["holds"] is False and jr["margin"] is None and "AAOS" in jr["limits_from"]
    assert jr["reference_margin"] == pytest.approx(math.pi / 2 - (region.q_max[2] - region.x1_max), rel=1e-12)
    assert jr["reference_margin"] > 0.15 and "0.1708" in jr["reasons"][1]
    with_env = safe_set_section(_guarantee(), region, "full")["claims"]["joint_range"]
    assert with_env["reference_margin"] == pytest.approx(jr["reference_margin"], rel=1e-15)
    assert with_env["margin"] == pytest.approx(jr["reference_margin"] - 0.01, rel=1e-12)  # less the guarantee's X1
