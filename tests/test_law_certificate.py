"""What theory gives a baseline law (issue 43, item 2): computed torque's ultimate bound by the LMI against the
linear loop's closed form, its soundness on held-out runs, the float64 check and verify; the claims theory does
not cover say so."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import cli_here, once

from exo_design.design.law_certificate import SCHEMA, certify_law, run_within_premises, verify_law_certificate
from exo_design.design.law_routes import _checked, _search, _sigma
from exo_design.design.spec import load_design

#: A computed torque built to be certified: stiff and well damped (kp 2500 1/s^2, kv 150 1/s), on the clinical
#: premises with the filter's error held to 0.03 rad/s and ||x2|| to 1 rad/s (derived for that region).
CERTIFIABLE = ('premises.kind="derived"', 'premises.conditions="clinical"', "premises.e2_max=0.03",
               "premises.x2_max=1.0", "law.kp=2500.0", "law.kv=150.0")  # fmt: skip


@pytest.fixture(scope="session")
def certificate(run_dir):
    """The certifiable design's certificate, computed once in this run (the premises' derivation is the cost)."""

    def build(folder):
        (folder / "cert.json").write_text(certify_law(load_design("ct-base", CERTIFIABLE)).to_json())

    return json.loads((once(run_dir, "law-certificate-ct", build) / "cert.json").read_text())


def held_out_runs_within(design, cert, runs=4):
    """The first ``runs`` held-out runs of the clinical conditions (seed 99: plants over the Table 1-2 box, the
    fault's time and size, wearers of 45-120 kg; the continuous loop the claims are about) whose premises hold at
    every sample (:func:`run_within_premises`)."""
    from exo_design.campaign import _variant, draw
    from exo_design.requirements import load_requirements
    from exo_design.sim import simulate

    camp = dataclasses.replace(load_requirements("clinical").conditions, seed=99, scenario_set=())
    out = [simulate(scenario=_variant(camp, draw(camp, i)), design=design, parametric_plant=True, compile_c=False)
           for i in range(runs)]  # fmt: skip
    return [r for r in out if run_within_premises(cert, r).all()]


@pytest.mark.parametrize("kp,kv", [(400.0, 50.0), (400.0, 80.0), (2500.0, 150.0)])
def test_the_bound_against_the_linear_loops_worst_case(kp, kv):
    """With c = gamma = 0 and rho = 1, x1'' + kv x1' + kp x1 = w, |w| <= b0: the loop is overdamped, its impulse
    response h >= 0, so the worst sup |x1| is b0 int h = b0 / kp exactly. The certified ultimate bound is at least
    that (sound) and within 30 % of it (the invariant ellipse's price)."""
    best = _search(np.array([kp]), np.array([kv]), 0.0, 0.0, 1.0, (1.0, 1.0), 0.0)
    ratio = best["bounds"]["x1_ultimate"] * kp
    assert 1.0 <= ratio <= 1.3, ratio


def test_the_float64_check_refuses_what_is_not_a_solution(certificate):
    ev, best = certificate["evidence"], certificate["evidence"]["lmi"]
    rho = tuple(ev["rho"])
    for j, P in enumerate(best["P"]):
        sig = _sigma(ev["c"], ev["gamma"], ev["kp"][j], ev["kv"][j], best["r"], best["s"], best["t"])
        P = np.asarray(P)
        assert _checked(P, ev["kp"][j], ev["kv"][j], best["alpha"], sig, rho) > 0
        assert _checked(100.0 * P, ev["kp"][j], ev["kv"][j], best["alpha"], sig, rho) <= 0  # P b b^T P grows
        assert _checked(P, ev["kp"][j], ev["kv"][j], 10.0 * best["alpha"], sig, rho) <= 0  # a decay it lacks
        assert _checked(-P, ev["kp"][j], ev["kv"][j], best["alpha"], sig, rho) == -np.inf


def test_a_certified_claim_holds_on_held_out_runs(certificate):
    """Held-out runs of the clinical conditions (seed 99: plants over the Table 1-2 box, the fault's time and size,
    wearers of 45-120 kg; the continuous loop the claim is about): on every run whose premises hold at every
    sample, ||x1|| stays within the certified bound, and the claim is about most of them (not vacuous)."""
    claim = certificate["claims"]["tracking"]
    assert claim["verdict"] == "certified" and 0 < claim["bound"] < 0.05
    runs = held_out_runs_within(load_design("ct-base", CERTIFIABLE), certificate)
    assert len(runs) >= 3
    for r in runs:
        assert np.linalg.norm(r.x1, axis=1).max() <= claim["bound"]


def test_certify_writes_it_and_verify_recomputes_it(tmp_path, certificate):
    path = tmp_path / "ct.toml"
    path.write_text(load_design("ct-base").input_text)
    out = tmp_path / "cert.json"
    r = cli_here("certify", str(path), *[a for s in CERTIFIABLE for a in ("--set", s)], "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "tracking: certified" in r.stdout and "torque_limits: not covered" in r.stdout
    doc = json.loads(out.read_text())
    assert doc["schema"] == SCHEMA and doc["claims"]["tracking"]["bound"] == pytest.approx(
        certificate["claims"]["tracking"]["bound"], rel=1e-9)
    assert cli_here("verify", str(out)).returncode == 0
    assert verify_law_certificate(doc) == []
    bad = json.loads(out.read_text())
    bad["evidence"]["lmi"]["P"][1][0][0] *= 50.0
    assert any("evidence.lmi.P[1]" in x for x in verify_law_certificate(bad))
    bad = json.loads(out.read_text())
    bad["claims"]["tracking"]["bound"] /= 2
    assert any("claims.tracking.bound" in x for x in verify_law_certificate(bad))
    bad = json.loads(out.read_text())
    bad["evidence"]["c"] *= 0.5
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    r = cli_here("verify", str(tmp_path / "bad.json"))
    assert r.returncode == 1 and "evidence.c" in r.stdout


def test_what_theory_does_not_give_is_not_covered():
    """Every claim of a law without a route says "not covered"; computed torque, Slotine-Li and PD's equilibrium on
    assumed premises are not certified (they bound no velocity error, and name no plant); the torque limits and the
    sampled loop are never claims."""
    c = certify_law(load_design("smc-base"))
    assert not c.certified and {x["verdict"] for x in c.claims.values()} == {"not covered"}
    c = certify_law(load_design("pd-base"))  # its equilibrium's bound needs the plant set's gravity error
    assert c.claims["equilibrium"]["verdict"] == "not certified" and c.claims["tracking"]["verdict"] == "not covered"
    c = certify_law(load_design("sl-base"))  # assumed premises name no plant: its structure cannot be checked
    assert c.claims["tracking"]["verdict"] == "not certified" and "name no plant" in c.claims["tracking"]["reason"]
    c = certify_law(load_design("ct-base"))
    assert c.claims["tracking"]["verdict"] == "not certified" and "assumed premises" in c.claims["tracking"]["reason"]
    assert c.claims["torque_limits"]["verdict"] == c.claims["sampled"]["verdict"] == "not covered"
    r = cli_here("certify", "smc-base")
    assert r.returncode == 1 and "tracking: not covered" in r.stdout


def test_slotine_lis_claim_needs_the_exact_structure_and_says_which_part_fails():
    """Checked on the controller's model: the regressor's identity holds on both explicit forms, but the paper
    form's C is not its M's Christoffel matrix (M' - 2C not skew, relative 2), so the clinical Slotine-Li is not
    certified, naming it, the plant's other form and the filtered rate; with the full form as both plant and
    controller and the measured rate (the API's source) the asymptotic claim is certified."""
    from exo_design.control import Velocity
    from exo_design.report.premises import DERIVED_CLINICAL

    d = load_design("sl-base", DERIVED_CLINICAL)
    c = certify_law(d)
    assert c.evidence["identity"] < 1e-12 and c.evidence["skew"] > 1.0
    reason = c.claims["tracking"]["reason"]
    assert c.claims["tracking"]["verdict"] == "not certified"
    assert "not skew-symmetric" in reason and "'full' is not the regressor's" in reason and "'filter'" in reason
    exact = dataclasses.replace(load_design("sl-base", (*DERIVED_CLINICAL, 'premises.controller="full"')))
    exact = dataclasses.replace(exact, law=dataclasses.replace(exact.law, velocity=Velocity("measured")))
    c = certify_law(exact)
    assert c.claims["tracking"]["verdict"] == "certified" and c.evidence["skew"] < 1e-12
    assert c.claims["disturbed"]["verdict"] == "not covered"


def test_every_law_certificate_validates_against_its_schema_and_a_wrong_verdict_does_not(certificate):
    import jsonschema

    from exo_design.formats import schema
    from exo_design.report.premises import DERIVED_CLINICAL

    v = jsonschema.Draft202012Validator(schema("law-certificate"))
    docs = [certificate] + [json.loads(certify_law(load_design(n, s)).to_json())
                            for n in ("pd-base", "smc-base", "sl-base", "ct-base") for s in ((), DERIVED_CLINICAL)]
    for doc in docs:
        assert not list(v.iter_errors(doc)), doc["law"]
    bad = json.loads(json.dumps(certificate))
    bad["claims"]["tracking"]["verdict"] = "probably"
    assert list(v.iter_errors(bad))


@pytest.mark.parametrize("change,field", [
    (lambda d: d.pop("claims"), "claims"),
    (lambda d: d.update(schema="exo_design.law_certificate/0"), "certificate"),
    (lambda d: d["design"].pop("uncertainty"), "uncertainty"),
    (lambda d: d["evidence"]["lmi"].update(P="not matrices"), "evidence"),
    (lambda d: d["evidence"].pop("kp"), "evidence"),
])  # fmt: skip
def test_a_malformed_law_certificate_exits_2_in_one_line(tmp_path, certificate, change, field):
    doc = json.loads(json.dumps(certificate))
    change(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    r = cli_here("verify", str(path))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and field in r.stderr, r.stderr


def test_pds_equilibrium_bound_holds_on_held_out_holds_and_its_gain_condition_decides_the_set_point():
    """clinical-pd on the clinical premises: every equilibrium of a hold within sup ||G~|| / (rho_min min kp).
    Held-out plants (constants drawn in the Table 1-2 box, seeds 0-3), the actuator losing 40 % at 1 s, at rest
    after 4 s: the offset is there (above 1e-3 rad) and within the bound. The gain condition decides the set-point
    claim: it fails for gains of 10 N m/rad; with the measured rate (the API's source) and the shipped gains it is
    certified; with the filter it is not covered."""
    from exo_design.control import Velocity
    from exo_design.report.premises import DERIVED_CLINICAL
    from exo_design.sim import load_scenario, simulate

    design = load_design("clinical-pd", DERIVED_CLINICAL)
    c = certify_law(design)
    eq = c.claims["equilibrium"]
    assert eq["verdict"] == "certified" and c.claims["set_point"]["verdict"] == "not covered"
    hold = [0.2, 0.6, 1.0, 0.15, -0.1]
    for seed in range(4):
        sc = load_scenario("paper", ["horizon=4.0", f"reference={{kind=\"hold\", q={hold}}}",
                                     "initial.q=[0.21, 0.59, 1.0, 0.15, -0.1]", 'plant.parameters="sampled"',
                                     f"plant.seed={seed}", 'fault=[{time=1.0, kind="effectiveness", rho=0.6}]'])
        r = simulate(scenario=sc, design=design, compile_c=False)
        assert np.abs(r.qd[-1]).max() < 1e-6  # at rest
        e = float(np.linalg.norm(r.x1[-1]))
        assert 1e-3 < e <= eq["bound"], (seed, e, eq["bound"])
    weak = certify_law(load_design("clinical-pd", (*DERIVED_CLINICAL, "law.kp=10.0")))
    assert weak.claims["set_point"]["verdict"] == "not certified" and "gain condition fails" in \
        weak.claims["set_point"]["reason"]
    exact = dataclasses.replace(design, law=dataclasses.replace(design.law, velocity=Velocity("measured")))
    assert certify_law(exact).claims["set_point"]["verdict"] == "certified"


def test_sliding_modes_reaching_margin_and_where_the_model_error_takes_it():
    """On the clinical premises the switching term's margin rho_min (K_j - D_joint_j ||K||) is a worst case over
    every D whose row norms are within the premises' bounds: random such D (and signs of the switching) never give
    less. With the joints' gains far apart, joint 3's margin is negative, and the claim is not certified naming the
    coupling; with equal gains of 20 rad/s^2 the margin is there but below F_j, and the reason names that joint."""
    from exo_design.report.premises import DERIVED_CLINICAL

    c = certify_law(load_design("smc-base", DERIVED_CLINICAL))
    reason = c.claims["tracking"]["reason"]
    assert c.claims["tracking"]["verdict"] == "not certified" and "reaching condition fails on joint" in reason
    K, d, a, F = (np.array(c.evidence[k]) for k in ("k", "D_joint", "margin", "F"))
    assert (a > 0).all() and (a < F).any()
    rng = np.random.default_rng(5)
    for _ in range(2000):
        D = rng.normal(size=(5, 5))
        D *= (d * rng.uniform(0.0, 1.0, 5) / np.linalg.norm(D, axis=1))[:, None]
        rho = rng.uniform(0.6, 1.2)
        sat = rng.choice([-1.0, 1.0], 5)
        reach = rho * ((np.eye(5) + D) @ (K * sat)) * sat  # each joint's switching term along its own sign
        assert (reach >= a - 1e-12).all()
    weak = certify_law(load_design("smc-base", (*DERIVED_CLINICAL, "law.k=[5.0, 40.0, 5.0, 5.0, 5.0]")))
    assert weak.claims["tracking"]["verdict"] == "not certified" and "joint 3" in weak.claims["tracking"]["reason"]
    assert "coupling" in weak.claims["tracking"]["reason"]


#: A sliding mode built to be certified: the gain 60 rad/s^2 on every joint and a thin layer (0.05 rad/s) on the
#: computed torque's probe region (the filter's error held to 0.03 rad/s, ||x2|| to 1 rad/s).
SMC_CERTIFIABLE = (*CERTIFIABLE[:4], "law.k=60.0", "law.phi=0.05")


@pytest.fixture(scope="session")
def smc_certificate(run_dir):
    def build(folder):
        (folder / "cert.json").write_text(certify_law(load_design("smc-base", SMC_CERTIFIABLE)).to_json())

    return json.loads((once(run_dir, "law-certificate-smc", build) / "cert.json").read_text())


def test_the_coriolis_terms_bilinear_bound_covers_sampled_states():
    """sup ||M^-1 Ch(q, a) b|| / (||a|| ||b||) row by row, for the controller's own C (the paper form's
    factorisation, and the full form's Christoffel matrix, whose bilinear form is the symmetrised one): never
    exceeded at random q in the box, unit a, b and plants at the corners of the constants' box, and within a
    factor 4 of what the samples reach on the rows that carry it."""
    from exo_design.design.premises.derive import bilinear_cached
    from exo_design.model import build_model
    from exo_design.parameters import load_parameters
    from exo_design.report.premises import DERIVED_CLINICAL

    table = load_parameters(which="corrected")
    rng = np.random.default_rng(3)
    plant = build_model("full")
    for form in ("paper", "full"):
        d = load_design("smc-base", (*DERIVED_CLINICAL, f'premises.controller="{form}"'))
        rows = np.array(bilinear_cached(d.region, d.plant_set)["rows"])
        ctrl = build_model(form)
        lo, hi = np.array(d.region.q_min), np.array(d.region.q_max)
        seen = np.zeros(5)
        for i in range(1500):
            signs = rng.choice([-1.0, 1.0], len(table.names))
            values = {k: v + s * t for k, v, t, s in zip(table.names, table.values, table.tolerances, signs,
                                                         strict=True)} if i % 3 else {}  # fmt: skip
            pl = plant.with_params(plant.params.replace(**{k: values[k] for k in plant.params.names if k in values}))
            q, a, b = rng.uniform(lo, hi), rng.normal(size=5), rng.normal(size=5)
            y = np.linalg.solve(pl.inertia(q), ctrl.coriolis(q, a / np.linalg.norm(a)) @ (b / np.linalg.norm(b)))
            seen = np.maximum(seen, np.abs(y))
        assert (seen <= rows).all(), (form, seen, rows)
        assert rows[0] <= 4.0 * seen[0], (form, rows[0], seen[0])


def test_a_certified_sliding_mode_holds_its_joints_bounds_on_held_out_runs(smc_certificate):
    """The probe's reaching condition holds on every joint; on held-out clinical runs (seed 99) whose premises hold
    at every sample (the region, the filter's error, no clipping, ||delta|| within the premise plus the law's own
    Coriolis term) every joint stays within its bound X1_j, and the claim is about most runs (not vacuous)."""
    claim, ev = smc_certificate["claims"]["tracking"], smc_certificate["evidence"]
    assert claim["verdict"] == "certified" and min(ev["eta"]) > 0 and 0 < claim["bound"] < 0.05
    X1 = np.array(claim["joint_bounds"])
    np.testing.assert_allclose(X1, (np.array(ev["phi"]) + 0.03) / np.array(ev["lam"]), rtol=1e-12)
    runs = held_out_runs_within(load_design("smc-base", SMC_CERTIFIABLE), smc_certificate)
    assert len(runs) >= 3
    for r in runs:
        assert (np.abs(r.x1) <= X1).all()


def test_sliding_modes_bounds_hold_with_the_uncertainty_at_the_premises_bound(smc_certificate):
    """The route's bounds (layer_bounds) against a loop whose uncertainty sits at the probe's F_j^max on every joint,
    pushing s outward, with the gain K_j = F_j^max + 2 (the reaching condition with margin 2 rad/s^2; the exact model
    and the measured rate, so that the switching term is K itself): |x1_j| never leaves X1_j, s enters the layer by
    the reaching time, and the layer's bound is nearly reached (s_j -> Phi_j F_j / K_j)."""
    import casadi as ca
    from test_control import _integrate

    import exo_design as ex
    from exo_design.control import SlidingMode, Velocity
    from exo_design.design.law_sliding import layer_bounds

    ev = smc_certificate["evidence"]
    lam, phi, F = (np.array(ev[k]) for k in ("lam", "phi", "F"))
    law = SlidingMode(Velocity("measured"), lam=tuple(lam), k=tuple(F + 2.0), phi=tuple(phi))

    def push(s, t):  # |delta_j| = F_j, always pushing s_j away from 0
        return -ca.DM(F) * ca.tanh(s / (1e-3 * ca.DM(phi)))

    model = ex.build_model("full")
    q0 = np.array([0.0, 0.8, -1.2, 0.5, 0.3]) + 0.3 * np.sin(np.linspace(0.2, 1.0, 5) * np.pi)  # on q_d(0)
    q0 = q0 - np.array([0.02, -0.015, 0.01, 0.02, -0.01])  # x1(0): s starts outside the layer
    t, _, e, e_dot = _integrate(law, model, horizon=3.0, disturbance=push, q0=q0)
    bd = layer_bounds(lam, phi, 0.0, np.abs(e[0]), float(np.linalg.norm(e_dot[0])))  # the arm starts at rest
    s = e_dot + lam * e
    assert (np.abs(e) <= bd["X1"] * (1 + 1e-6)).all() and (np.abs(s) <= bd["S"] * (1 + 1e-6)).all()
    t_reach = float(((bd["S"] - bd["L"]) / 2.0).max())
    after = t >= t_reach
    assert after.sum() > 500 and (np.abs(s[after]) <= bd["L"] * (1 + 1e-6)).all()
    assert (np.abs(s[-1]) >= 0.6 * bd["L"]).all(), np.abs(s[-1]) / bd["L"]
    assert (np.abs(e[-1]) >= 0.4 * bd["ultimate"]).all()


def test_a_sliding_mode_certificate_verifies_and_a_changed_number_does_not(tmp_path, smc_certificate):
    path = tmp_path / "smc.json"
    path.write_text(json.dumps(smc_certificate))
    assert verify_law_certificate(smc_certificate) == []
    assert cli_here("verify", str(path)).returncode == 0
    bad = json.loads(json.dumps(smc_certificate))
    bad["evidence"]["F"][2] *= 0.5
    assert any("evidence" in x for x in verify_law_certificate(bad))
    bad = json.loads(json.dumps(smc_certificate))
    bad["claims"]["tracking"]["bound"] *= 0.5
    assert any("claims.tracking" in x for x in verify_law_certificate(bad))
