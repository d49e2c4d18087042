"""The LMI certificate beside Lemma 1 (issue 11): eps*_LMI, checkable evidence, soundness."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import cli_here
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from exo_design.design.certificate import certify
from exo_design.design.gains import design_gains
from exo_design.design.lmi import B_DELTA, check_evidence, closed_loop, eps_star_lmi, solve_lmi
from exo_design.design.spec import load_design, parse_design

LINEAR_RTOL = 2e-3  # the linear limit is found on a grid to 0.1 %, eps*_LMI by bisection to 0.1 %


def _scan(des):
    g = design_gains(des)
    cert = certify(des)
    lin = cert["linear_check"]["eps_max_stable"]
    top = lin if lin is not None else cert["linear_check"]["eps_scan_max"]
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    return cert, lin, k, l, eps_star_lmi(k, l, des.c, des.rho_min, des.rho_max, top)


def _perturbed_is_refused(ev, k, l, des):
    ok, _, _ = check_evidence(ev.P, ev.t, ev.lam, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max,
                              eps=ev.eps)  # fmt: skip
    assert ok
    bad = ev.P.copy()
    bad[1, 1] = -bad[1, 1]  # no longer positive definite
    assert not check_evidence(bad, ev.t, ev.lam, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max,
                              eps=ev.eps)[0]  # fmt: skip
    # A P whose coupling of x2 and e2 is reversed: positive definite, but V no longer decreases.
    worse = ev.P.copy()
    worse[1, 3] = worse[3, 1] = -worse[1, 3] - np.sign(worse[1, 3] or 1.0) * 0.5 * np.sqrt(worse[1, 1] * worse[3, 3])
    if np.linalg.eigvalsh(worse)[0] > 0:
        assert not check_evidence(worse, ev.t, ev.lam, k=k, l=l, c=des.c, rho_min=des.rho_min,
                                  rho_max=des.rho_max, eps=ev.eps)[0]  # fmt: skip
    # Scaling the multipliers far up makes c^2 sum lambda_j diag(1 + t_j, 1 + 1/t_j) dominate (for c >= 1e-3,
    # where c^2 1e6 >= 1 is an order-one term; with c = 0, or c so small that c^2 1e6 vanishes, a larger lambda
    # only makes the corner more negative, and the LMI rightly still holds).
    assert des.c < 1e-3 or not check_evidence(ev.P, ev.t, [1e6 * x + 1e6 for x in ev.lam], k=k, l=l, c=des.c,
                              rho_min=des.rho_min, rho_max=des.rho_max, eps=ev.eps)[0]  # fmt: skip


def test_the_paper_design_is_certified_by_the_lmi_far_beyond_lemma_1():
    des = load_design("paper")
    cert, lin, k, l, scan = _scan(des)
    assert scan.eps_star >= 1.4
    assert scan.eps_star <= lin * (1 + LINEAR_RTOL)
    assert scan.eps_star > 40 * cert.eps_star  # Lemma 1: 0.0300
    assert scan.evidence is not None and scan.evidence.eps == scan.eps_star
    _perturbed_is_refused(scan.evidence, k, l, des)
    # Past eps*_LMI (by the resolution) the scan recorded a failure.
    assert any(st != "verified" and e > scan.eps_star for e, st in scan.scanned)
    assert all(f for _, f in scan.failures)  # every failure says what failed


@st.composite
def hurwitz_designs(draw):
    base = load_design("paper").to_dict()
    base["gains"]["controller_poles"] = sorted(draw(st.lists(st.floats(-6.0, -0.5), min_size=2, max_size=2)))
    base["gains"]["observer_poles"] = sorted(draw(st.lists(st.floats(-20.0, -3.0), min_size=2, max_size=2)))
    base["uncertainty"]["c"] = draw(st.floats(0.0, 1.5))
    lo = draw(st.floats(0.5, 1.0))
    base["uncertainty"]["rho_min"], base["uncertainty"]["rho_max"] = lo, lo + draw(st.floats(0.0, 0.5))
    return parse_design(base, source="hypothesis")


@settings(max_examples=8, deadline=None, derandomize=True)  # deterministic in CI; 40 random draws checked by hand
@given(hurwitz_designs())
def test_on_random_designs_the_lmi_lies_between_lemma_1_and_the_linear_limit(des):
    cert, lin, k, l, scan = _scan(des)
    # Lemma 1's own verdict (not the certificate's, which the LMI decides): Lemma 1 not contradicted by the
    # linear loop (its eps* below the linear limit), else no certificate can reach its eps*.
    assume(cert["verdicts"]["lemma1"] == "certified")
    assert scan.eps_star >= cert.eps_star
    if lin is not None:
        assert scan.eps_star <= lin * (1 + LINEAR_RTOL)
    if scan.evidence is not None:
        _perturbed_is_refused(scan.evidence, k, l, des)


def test_the_lmi_is_sound_under_switching_rho_and_random_admissible_delta():
    """The linear loop at 0.99 eps*_LMI, rho(t) switching between the vertices and a random
    admissible delta(t) = c s(t) (|x1| + |x2|), |s| <= 1: every run decays, and V = xi^T P xi of
    the evidence never increases."""
    des = load_design("paper")
    g = design_gains(des)
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    _, _, _, _, scan = _scan(des)
    eps = 0.99 * scan.eps_star
    att = solve_lmi(k, l, des.c, des.rho_min, des.rho_max, eps)
    assert att.evidence is not None
    P = att.evidence.P
    A = {r: closed_loop(k, l, r, eps) for r in (des.rho_min, des.rho_max)}
    rng = np.random.default_rng(11)
    for _ in range(12):
        xi = rng.normal(size=4)
        v0 = xi @ P @ xi
        t = 0.0
        vs = [v0]
        for _seg in range(60):
            rho = des.rho_min if rng.random() < 0.5 else des.rho_max
            s = rng.uniform(-1.0, 1.0)
            h = rng.uniform(0.05, 0.4)

            def f(_t, x, A_=A[rho], s_=s):
                return A_ @ x + B_DELTA * des.c * s_ * (abs(x[0]) + abs(x[1]))

            sol = solve_ivp(f, (t, t + h), xi, rtol=1e-10, atol=1e-13, dense_output=False)
            assert sol.success
            seg = sol.y.T
            v = np.einsum("ni,ij,nj->n", seg, P, seg)
            assert (np.diff(v) <= 1e-9 * v[:-1]).all()  # V decreases along the run (to the integrator's accuracy)
            vs.append(v[-1])
            xi, t = seg[-1], t + h
        assert vs[-1] < 1e-3 * v0  # and the run decays


def test_the_tracking_bound_holds_under_biased_admissible_delta():
    """From xi = 0 (inside the invariant set), under delta = c s1(t) (|x1| + |x2|) + v s2(t) with
    |s1|, |s2| <= 1 and rho(t) switching between the vertices, |x1| never leaves the bound."""
    from exo_design.design.lmi.bounds import tracking_bound

    des = load_design("paper")
    g = design_gains(des)
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    eps = 0.125  # where the shipped paper scenario ends its switching
    ev = solve_lmi(k, l, des.c, des.rho_min, des.rho_max, eps).evidence
    assert ev is not None
    bound = tracking_bound(ev, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max, v=des.v)
    assert 0 < bound < float("inf")
    half = tracking_bound(ev, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max, v=des.v / 2)
    assert half == pytest.approx(bound / 2, rel=1e-12)  # the bound is linear in v (the closed form above)
    A = {r: closed_loop(k, l, r, eps) for r in (des.rho_min, des.rho_max)}
    rng = np.random.default_rng(5)
    worst = worst2 = 0.0
    for run in range(8):
        xi, t = np.zeros(4), 0.0
        for _seg in range(40):
            rho = des.rho_min if rng.random() < 0.5 else des.rho_max
            s1, s2 = (1.0, 1.0) if run == 0 else (rng.uniform(-1, 1), rng.uniform(-1, 1))  # run 0: the largest push

            def f(_t, x, A_=A[rho], s1_=s1, s2_=s2):
                return A_ @ x + B_DELTA * (des.c * s1_ * (abs(x[0]) + abs(x[1])) + des.v * s2_)

            sol = solve_ivp(f, (t, t + 0.25), xi, rtol=1e-10, atol=1e-13)
            assert sol.success
            worst = max(worst, float(np.abs(sol.y[0]).max()))
            worst2 = max(worst2, float(np.abs(sol.y[1]).max()))
            xi, t = sol.y[:, -1], t + 0.25
    assert worst <= bound
    assert worst > 0
    # The same ellipsoid bounds |x2| (coordinate 1), which the anti-peaking saturation reads.
    assert 0 < worst2 <= tracking_bound(ev, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max, v=des.v,
                                        coordinate=1)  # fmt: skip


def test_the_certificate_carries_the_lmi_and_verify_rechecks_its_evidence(tmp_path, verify_json):
    """The `lmi` section: eps*_LMI within [1.4, the linear limit], evidence for every eps of the
    switching sequence down to Lemma 1's eps*, switches_to_certified for both proofs; `verify`
    re-checks the evidence by eigenvalues (no solver) and refuses a tampered P."""
    import json

    out = tmp_path / "c.json"
    r = cli_here("certify", "paper", "--json", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    lmi, lin = data["lmi"], data["linear_check"]["eps_max_stable"]
    assert 1.4 <= lmi["eps_star"] <= lin * (1 + LINEAR_RTOL)
    assert data["verdicts"] == {"lemma1": "certified", "lmi": "certified"} and data["certified_by"] == "lmi"
    assert data["switching"]["switches_to_certified"] == 5 and lmi["switches_to_certified"] == 0
    eps_seq = [0.5 / 2**i for i in range(6)]  # eps0 = 0.5, a = 2, down to the first below Lemma 1's 0.0300
    assert [x["eps"] for x in lmi["sequence"]] == pytest.approx(eps_seq, rel=1e-15)
    have = sorted(e["eps"] for e in lmi["evidence"])
    assert have == pytest.approx(sorted([*eps_seq, lmi["eps_star"]]), rel=1e-15)
    for e in lmi["evidence"]:
        assert np.asarray(e["P"]).shape == (4, 4) and e["margin"] > 1e-9 and e["multipliers"]
    # The operating eps of the shipped scenario (0.125) has evidence, and its bound is above the simulated worst case.
    from exo_design.design.lmi.bounds import worst_case_response

    g = data["gains"]
    e125 = next(e for e in lmi["evidence"] if e["eps"] == pytest.approx(0.125, rel=1e-15))
    worst = worst_case_response((g["k1"], g["k2"]), (g["l1"], g["l2"]), c=0.5, rho_min=0.8, rho_max=1.2, v=0.5,
                              eps=0.125)  # fmt: skip
    assert worst < e125["tracking_bound"] < 100 * worst

    verify = verify_json
    assert verify(data).returncode == 0
    tampered = json.loads(json.dumps(data))
    P = tampered["lmi"]["evidence"][2]["P"]
    P[1][3] = P[3][1] = -P[1][3]  # still symmetric; the cross term of x2 and e2 reversed
    r = verify(tampered)
    assert r.returncode == 1 and "lmi.evidence[2]" in r.stdout and "does not verify" in r.stdout
    tampered = json.loads(json.dumps(data))
    mult = tampered["lmi"]["evidence"][0]["multipliers"]
    max(mult, key=lambda m: m["lambda"])["lambda"] *= 1e6  # the active multiplier (others may be 0 at the optimum)
    r = verify(tampered)
    assert r.returncode == 1 and "lmi.evidence[0]" in r.stdout
    tampered = json.loads(json.dumps(data))
    tampered["lmi"]["eps_star"] *= 1.01  # a claim without evidence at it
    r = verify(tampered)
    assert r.returncode == 1 and "lmi.eps_star" in r.stdout
    tampered = json.loads(json.dumps(data))
    tampered["lmi"]["evidence"] = "none"
    r = verify(tampered)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "lmi.evidence" in r.stderr


def test_the_tracking_bound_shrinks_with_eps_and_stays_above_what_is_reached():
    """The certified form of the paper's tunable bound: smaller eps, smaller bound; never below the
    |x1| that the simulated worst constant admissible delta reaches; that simulation in turn reaches
    at least the closed-form steady state (A_cl + c b s^T) x = -b v at the vertices."""
    from exo_design.design.lmi.bounds import tracking_bound, worst_case_response

    des = load_design("paper")
    g = design_gains(des)
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    bounds = []
    for eps in (0.5, 0.25, 0.125, 0.0625):
        ev = solve_lmi(k, l, des.c, des.rho_min, des.rho_max, eps).evidence
        assert ev is not None
        b = tracking_bound(ev, k=k, l=l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max, v=des.v)
        worst = worst_case_response(k, l, c=des.c, rho_min=des.rho_min, rho_max=des.rho_max, v=des.v, eps=eps)
        assert b > worst
        steady = max(abs(np.linalg.solve(closed_loop(k, l, r, eps) + des.c * np.outer(B_DELTA, [s1, s2, 0, 0]),
                                         -B_DELTA * des.v)[0])
                     for r in (des.rho_min, des.rho_max) for s1 in (-1, 1) for s2 in (-1, 1))  # fmt: skip
        assert steady * (1 - 1e-6) <= worst <= 1.5 * steady  # the run overshoots its steady state a little
        bounds.append(b)
    assert all(b2 < 0.7 * b1 for b1, b2 in itertools.pairwise(bounds))
