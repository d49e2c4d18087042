"""The guarantee's own evidence: the invariant ellipsoid of smallest x1 extent (exo_design.design.lmi.tight)."""

import json
import math

import numpy as np
import pytest
from conftest import cli_here
from scipy.linalg import expm

from exo_design.design.lmi import closed_loop, command_row, solve_lmi
from exo_design.design.lmi.bounds import tracking_bound, worst_case_response
from exo_design.design.lmi.tight import TightEvidence, check_tight, solve_tight, verify_tight


def _gains(pc, po):
    return (pc[0] * pc[1] * -1.0, pc[0] + pc[1]), (po[0] + po[1], -po[0] * po[1])


def _switching_runs(k, l, *, c, gamma, v, rho_min, rho_max, eps, rng, runs=40, steps=4000):
    """|x1| of the per-joint linear loop from xi = 0 under rho(t) switching between the vertices and delta(t)
    switching among admissible extremes c (s1 x1 + s2 x2) + gamma s3 u + s0 v (piecewise constant, exact steps)."""
    kap = command_row(k, eps)
    slow = min(-np.linalg.eigvals(closed_loop(k, l, r, eps)).real.max() for r in (rho_min, rho_max))
    h = 40.0 / slow / steps
    worst_late = 0.0
    cache = {}
    for _ in range(runs):
        z = np.zeros(5)
        z[4] = 1.0
        hold = int(rng.integers(20, 400))
        for i in range(steps):
            if i % hold == 0:
                key = (float(rng.choice([rho_min, rho_max])), *(float(x) for x in rng.choice([-1.0, 1.0], size=4)))
                if key not in cache:
                    rho, s0, s1, s2, s3 = key
                    A = closed_loop(k, l, rho, eps) + np.outer([0, 1, 0, 1], c * np.array([s1, s2, 0, 0]) + gamma * s3 * kap)
                    aug = np.zeros((5, 5))
                    aug[:4, :4], aug[:4, 4] = A, np.array([0, 1, 0, 1]) * s0 * v
                    cache[key] = expm(aug * h)
                step = cache[key]
            z = step @ z
            if i > steps // 4:
                worst_late = max(worst_late, abs(z[0]))
    return worst_late


@pytest.mark.parametrize("seed", range(4))
def test_the_tight_bound_holds_for_random_designs_under_switching_rho_and_delta(seed):
    rng = np.random.default_rng(seed)
    pc = sorted(-rng.uniform(1.0, 8.0, size=2))
    po = [p * rng.uniform(4.0, 15.0) for p in pc]
    k, l = _gains(pc, po)
    c, gamma, v = rng.uniform(0.2, 5.0), rng.choice([0.0, rng.uniform(0.05, 0.3)]), rng.uniform(0.5, 8.0)
    eps = float(rng.uniform(0.02, 0.08))
    rho = (0.6, float(rng.choice([1.0, 1.2])))
    ev, _ = solve_tight(k, l, c=c, gamma=gamma, v=v, rho_min=rho[0], rho_max=rho[1], eps=eps)
    if ev is None:
        pytest.skip("no ellipsoid at this draw")  # the draws are fixed: a skip here is a fixed, reviewed fact
    bound = ev.extents()[0]
    worst = _switching_runs(k, l, c=c, gamma=gamma, v=v, rho_min=rho[0], rho_max=rho[1], eps=eps, rng=rng)
    const = worst_case_response(k, l, c=c, rho_min=rho[0], rho_max=rho[1], v=v, eps=eps, gamma=gamma)
    assert 0 < worst <= bound and 0 < const <= bound, (worst, const, bound)
    assert bound <= 5 * max(worst, const)  # tight: within a small factor of what admissible deltas reach


def test_the_tight_bound_is_far_tighter_than_the_decay_lmis_on_the_paper_gains():
    k, l = _gains((-3.816, -4.546), (-21.75, -12.16))
    kw = {"c": 5.37, "v": 7.24, "rho_min": 0.6, "rho_max": 1.2}
    for eps in (0.05, 0.03):
        ev, _ = solve_tight(k, l, gamma=0.0, eps=eps, **kw)
        dec = solve_lmi(k, l, kw["c"], 0.6, 1.2, eps).evidence
        loose = tracking_bound(dec, k=k, l=l, c=kw["c"], rho_min=0.6, rho_max=1.2, v=kw["v"])
        worst = worst_case_response(k, l, c=kw["c"], rho_min=0.6, rho_max=1.2, v=kw["v"], eps=eps)
        assert ev.extents()[0] < loose / 100 and ev.extents()[0] <= 5 * worst


def test_the_check_needs_no_solver_and_refuses_tampering():
    k, l = _gains((-6.0, -8.0), (-72.0, -96.0))
    kw = {"k": k, "l": l, "c": 5.37, "gamma": 0.37, "v": 7.24, "rho_min": 0.6, "rho_max": 1.0}
    ev, _ = solve_tight(eps=0.03, **{x: kw[x] for x in kw if x not in ("k", "l")}, k=k, l=l)
    assert ev is not None
    again = verify_tight(TightEvidence.from_dict(json.loads(json.dumps(ev.to_dict()))), **kw)
    assert again is not None and math.isclose(again.ell, ev.ell, rel_tol=1e-12)
    P = ev.P.copy()
    P[0, 0] *= 0.5
    ok, *_ , why = check_tight(P, ev.alpha, ev.t, ev.s, ev.tau, ev.lam, eps=ev.eps, **kw)
    assert not ok and why
    ok, *_ , why = check_tight(ev.P, ev.alpha, ev.t, ev.s, ev.tau, ev.lam, eps=ev.eps, **{**kw, "gamma": 0.6})
    assert not ok  # a larger premise is not covered by the same evidence
    for bad in (float("nan"), -1.0, 0.0):
        ok, ell, _, why = check_tight(ev.P, bad, ev.t, ev.s, ev.tau, ev.lam, eps=ev.eps, **kw)
        assert not ok and ell == math.inf and why


def test_verify_rechecks_the_tight_evidence_of_a_certificate(tmp_path, verify_json):
    """`exo-design verify` re-checks the guarantee's tight ellipsoids without a solver: intact it passes, a tampered
    P or level does not."""
    out = tmp_path / "paper.json"
    r = cli_here("certify", "paper", "--json", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    entries = doc["guarantee"]["entries"]
    assert all("tight" in en for en in entries) and doc["guarantee"]["ratio"] < 3.0
    assert doc["guarantee"]["x1_bound"] == pytest.approx(max(en["x1_bound"] for en in entries), rel=1e-15)

    verify = verify_json
    assert verify(doc).returncode == 0
    bad = json.loads(json.dumps(doc))
    bad["guarantee"]["entries"][-1]["tight"]["evidence"]["P"][1][1] *= 1e-3
    v = verify(bad)
    assert v.returncode == 1 and "guarantee" in v.stdout
    bad = json.loads(json.dumps(doc))
    bad["guarantee"]["entries"][0]["tight"]["ultimate"]["x1"] *= 0.5  # a claimed bound the evidence does not give
    v = verify(bad)
    assert v.returncode == 1 and "guarantee" in v.stdout
