"""The certificate's guarantee and derived premises in the certificate (issue 22, items 2 and 3).

The guarantee is checked against a second route: runs of the linear loop (exact matrix exponentials
between sign switches of an admissible delta) and of the nonlinear closed loop.
"""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design.design.certificate import certify
from exo_design.design.gains import design_gains
from exo_design.design.lmi import B_DELTA, closed_loop, command_row, solve_lmi
from exo_design.design.lmi.bounds import ultimate_set
from exo_design.design.spec import load_design
from exo_design.formats import certificate_schema

DERIVED = ['premises.kind="derived"', 'premises.conditions="clinical"']
#: The clinical conditions with the plant set shrunk to the nominal constants: a premise the shipped design's LMI
#: carries on its path, so that the guarantee's mechanics (bound, invariance, evidence) are exercised.
NOMINAL = [*DERIVED, "premises.tolerance=0.0"]



@pytest.fixture(scope="module")
def derived_cert():
    return certify(load_design("clinical-tuned", NOMINAL))


def test_over_the_whole_table_box_the_shipped_design_is_not_certified():
    """The clinical plant set is the whole Table 1-2 box: gamma grows to some 0.33 (sup ||M^-1 Mh - I|| over the box,
    times rho_max), and whatever the LMI of clinical-tuned gives on its path (issue 41's tune verifies it there),
    the guaranteed set does not stay in the region: not certified, and it says why."""
    d = certify(load_design("clinical-tuned", DERIVED)).to_dict()
    p = d["premises"]
    assert p["plant_set"]["tolerance"] == 1.0 and 0.2 < p["gamma"] < 1.0
    g = d["guarantee"]
    assert g["invariant"] is False and d["verdict"] == "not certified"
    x1_max = p["region"]["x1_max"]
    assert g["x1_bound"] is None or g["x1_bound"] > x1_max  # no bound, or one far outside the region's 0.05 rad
    assert any("not verified" in r or "outside the region" in r for r in g["reasons"])


def test_a_derived_certificate_says_what_it_rests_on(derived_cert, tmp_path):
    d = derived_cert.to_dict()
    p = d["premises"]
    assert p["kind"] == "derived" and p["checked_against_plant"] is True and p["gamma"] > 0
    assert p["region"]["x2_max"] == 0.5 and p["plant_set"]["plant"] == "full"
    assert d["verdicts"]["lemma1"] == "not certified"  # its proof has no gamma ||u|| term
    assert any("gamma" in r for r in d["reasons"] if r.startswith("Lemma 1"))
    g = d["guarantee"]
    des = load_design("clinical-tuned")
    assert g["path"] == pytest.approx([des.eps0, des.eps_min]) and g["premises"] == "derived"
    # the LMI with the gamma term verifies on the path, but its set leaves the region (the tune of issue 41 keeps the
    # states inside it; its command may saturate and its torque be clipped, which the LMI's loop does not model):
    # not certified, and why
    assert g["x1_bound"] > 0 and g["invariant"] is False and d["verdict"] == "not certified"
    assert any("outside the region" in r or "may be clipped" in r for r in g["reasons"])
    assert any("saturates its estimates" in r for r in g["reasons"])  # an unchecked premise withholds the claim
    # its shape (the region's torque envelope, the tight chain) is the published schema's, which the reader checks
    jsonschema.validate(d, certificate_schema(), cls=jsonschema.Draft202012Validator)
    out = tmp_path / "c.json"
    out.write_text(derived_cert.to_json())
    v = _cli("verify", str(out))
    assert v.returncode == 0, v.stdout + v.stderr
    # a tampered guarantee entry does not verify
    doc = json.loads(out.read_text())
    doc["guarantee"]["entries"][0]["evidence"]["P"][0][0] *= -1.0
    out.write_text(json.dumps(doc))
    v = _cli("verify", str(out))
    assert v.returncode == 1 and "guarantee" in v.stdout


def test_the_guarantee_bounds_the_linear_loop_under_admissible_deltas():
    """|x1| of the per-joint linear loop under switching rho and sign-switching admissible deltas (worst case
    by construction: delta = +-(c (|x1| + |x2|) + gamma |u| + v), the sign pushing x1 outward, and random ones)
    stays below the ultimate bound after the settle time."""
    des = load_design("clinical-tuned")
    g = design_gains(des)
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    c, v, gamma, rho = 3.0, 2.0, 0.05, (0.6, 1.2)
    rng = np.random.default_rng(23)
    for eps in (0.045, 0.02):
        ev = solve_lmi(k, l, c, *rho, eps, gamma).evidence
        assert ev is not None and ev.s
        x1_bound = ultimate_set(ev, k=k, l=l, c=c, rho_min=rho[0], rho_max=rho[1], v=v, gamma=gamma)[0]
        kap = command_row(k, eps)
        dt = eps * 1e-3
        worst = 0.0
        for trial in range(6):
            xi = np.zeros(4)
            r_now = rho[trial % 2]
            steps = int(60 * eps / dt)
            for i in range(steps):
                if rng.uniform() < 0.002:
                    r_now = rng.uniform(*rho)
                A = closed_loop(k, l, r_now, eps)
                size = c * (abs(xi[0]) + abs(xi[1])) + gamma * abs(kap @ xi) + v
                sign = np.sign(xi[0]) if xi[0] != 0 else 1.0
                delta = size * (sign if trial < 3 else rng.uniform(-1, 1))
                # RK2 over dt with delta held (dt is 1e-3 of the loop's time scale)
                f1 = A @ xi + B_DELTA * delta
                f2 = A @ (xi + dt * f1) + B_DELTA * delta
                xi = xi + 0.5 * dt * (f1 + f2)
                if i * dt > 30 * eps:  # after the settle time (the loop's time constant is a few eps)
                    worst = max(worst, abs(xi[0]))
        assert 0 < worst <= x1_bound, (eps, worst, x1_bound)


def test_the_nonlinear_clinical_run_stays_within_its_derived_premise():
    from exo_design.sim import load_scenario, simulate

    des = load_design("clinical-tuned", NOMINAL)
    r = simulate(scenario=_no_wearer(load_scenario("clinical")), design=des)
    p = r.metrics["premises"]
    bound = certify(des)["guarantee"]["x1_bound"]
    assert (np.linalg.norm(r.x1, axis=1)[r.t >= 1.0] <= bound).all()  # after the settle time
    assert p["kind"] == "derived" and p["holds"] is True and p["outside_fraction"] == 0.0
    nd = np.linalg.norm(r.delta, axis=1)
    assert (nd <= r.delta_bound).all()
    assert p["max_delta"]["after_fault"] > 1.0  # the 25 % actuator loss: the gravity compensation term


def test_a_plant_outside_the_plant_set_gets_no_bound():
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("clinical", ["horizon=5.2", "plant.parameters=\"sampled\"", "plant.seed=3"])
    r = simulate(scenario=sc, design=load_design("clinical-tuned", NOMINAL))
    assert np.isnan(r.delta_bound).all() and r.metrics["premises"]["holds"] is False
    assert r.metrics["premises"]["outside_fraction"] == 1.0


@pytest.mark.parametrize("sets, field", [
    (['premises.x2_max=-1.0'], "premises.x2_max"),
    (['premises.q_max=[0.0, 0.0, 0.0, 0.0, -9.0]'], "premises.q_max"),
    (['premises.qdd_max=1e308'], "premises.qdd_max"),
    (['premises.e2_max=nan'], "premises.e2_max"),
    (['premises.plant="links"'], "premises.plant"),
])  # fmt: skip
def test_bad_premises_exit_2_naming_the_field(sets, field):
    args = ["certify", "clinical-tuned"]
    for s in DERIVED + sets:
        args += ["--set", s]
    r = _cli(*args)
    assert r.returncode == 2 and field in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_region_the_derivation_cannot_bound_exits_3_naming_the_term():
    args = ["certify", "clinical-tuned"]
    for s in [*DERIVED, "premises.q_min=[-3.0, -3.0, -3.0, -3.0, -3.0]", "premises.q_max=[3.0, 3.0, 3.0, 3.0, 3.0]"]:
        args += ["--set", s]
    r = _cli(*args)
    assert r.returncode == 3 and "cannot bound" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_no_sample_of_100_clinical_campaign_runs_in_the_region_exceeds_the_derived_bound(tmp_path):
    """100 runs of the clinical scenario (fault time 4-6 s, rho 0.6-0.95, plants drawn over the Table 1-2 box: the plant set) under
    clinical-tuned with derived premises: ||delta|| never exceeds the derived bound where the state is in the region."""
    from importlib import resources

    data = resources.files("exo_design.data")
    design = data.joinpath("designs/clinical-tuned.toml").read_text()
    (tmp_path / "derived.toml").write_text(design + '\n[premises]\nkind = "derived"\nconditions = "clinical"\n')
    scen = data.joinpath("scenarios/clinical.toml").read_text().replace('design = "paper"', 'design = "derived.toml"')
    scen = scen[: scen.index("\n[patient]")]  # the arm alone: the premises' plant set holds no wearer
    assert 'design = "derived.toml"' in scen
    (tmp_path / "clinical.toml").write_text(scen)
    (tmp_path / "campaign.toml").write_text('scenario = "clinical.toml"\nruns = 100\nseed = 22\n\n[vary]\n'
                                            'plant = "tolerances"\nfault_time = [4.0, 6.0]\nrho = [0.6, 0.95]\n')  # fmt: skip
    # in this process (--workers 0): the suite's workers already hold the cores, and a local cluster's processes
    # would only add their start-up (test_campaign holds that a cluster gives the same rows)
    r = _cli("campaign", str(tmp_path / "campaign.toml"), "--out", str(tmp_path / "out"), "--workers", "0", "--quiet")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = [json.loads(p.read_text()) for p in sorted((tmp_path / "out" / "runs").glob("*.json"))]
    assert len(rows) == 100 and all(row["status"] == "ok" for row in rows)
    prem = [row["metrics"]["premises"] for row in rows]
    assert all(p["kind"] == "derived" for p in prem)
    assert all(p["violated_fraction"] == 0.0 for p in prem), max(p["violated_fraction"] for p in prem)
    inside = [1.0 - p["outside_fraction"] for p in prem]
    # the runs stay in the region almost everywhere (the check is not vacuous); the samples outside it are those of
    # the deepest losses (rho near 0.6, beyond the requirements' 0.75): joint 2 runs into its torque limit and ||x1||
    # leaves the region's 0.05 rad (rho = 0.6 at 4 s: 10 % of the samples, from t = 7.2 s)
    assert sum(inside) / len(inside) > 0.97 and min(inside) > 0.8, (sum(inside) / len(inside), min(inside))


def test_the_supervisors_path_in_closed_form():
    from exo_design.design.guarantee import MAX_PATH, supervisor_path

    seq = [0.5 / 2**i for i in range(6)]
    path, basis = supervisor_path(0.5, 2.0, None, seq)
    assert path == pytest.approx(seq, rel=1e-15) and "no floor" in basis
    path, basis = supervisor_path(0.07747, 1.736, 0.04498, [])
    assert path == pytest.approx([0.07747, 0.04498], rel=1e-15) and "floor" in basis  # 0.07747 / 1.736 < 0.04498
    assert supervisor_path(0.5, 1e6, 1e-9, [])[0] == pytest.approx([0.5, 5e-7, 1e-9], rel=1e-15)  # a^i never formed
    assert supervisor_path(0.5, 1e6, None, [0.5])[0] == [0.5]
    assert len(supervisor_path(1.0, 1.01, 1e-300, [])[0]) == MAX_PATH  # cut, never endless


def test_the_premises_change_what_is_proven_never_what_runs():
    """The anti-peaking levels are the controller's: a run under derived premises (whose LMI over the whole box has no
    evidence) applies the same torques as under the design's assumed ones, sample for sample."""
    from exo_design.sim import load_scenario, simulate

    sc = _no_wearer(load_scenario("clinical", ["horizon=6.0", 'plant.parameters="sampled"', "plant.seed=1"]))
    a = simulate(scenario=sc, design=load_design("clinical-tuned"))
    d = simulate(scenario=sc, design=load_design("clinical-tuned", DERIVED))
    assert np.allclose(a.tau, d.tau, rtol=1e-12, atol=1e-12) and np.allclose(a.q, d.q, rtol=1e-12, atol=1e-14)
    assert a.metrics["premises"]["kind"] == "assumed" and d.metrics["premises"]["kind"] == "derived"
    assert d.metrics["premises"]["holds"] is True  # the sampled plant lies in the box, and the run in the region


def _no_wearer(sc):
    """The scenario without its wearer: the derived premises' plant set holds the arm's constants, no wearer."""
    import dataclasses

    return dataclasses.replace(sc, patient=None)
