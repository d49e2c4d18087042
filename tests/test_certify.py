"""Gain design and certification: gains, Lyapunov residuals, eps* (casadi against the closed form),
the first crossing, the worst case and d against brute force, switching, the linear check, the
certificate's JSON, verify, and every invalid input."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import cli as _cli
from conftest import cli_here
from hypothesis import given
from hypothesis import strategies as st

import exo_design as ex
from exo_design.design.gains import design_gains
from exo_design.design.lemma1 import (
    eps_star_casadi,
    eps_star_closed_form,
    optimize_d,
    sigma,
    solve_lyapunov,
    t_matrix,
    worst_case,
)
from exo_design.design.linear import closed_loop_matrix, linear_check
from exo_design.design.spec import load_design, parse_design

PAPER = load_design("paper").to_dict()


def design(**changes):
    """The shipped design with some sections changed (a deep copy)."""
    doc = json.loads(json.dumps(PAPER))
    for key, value in changes.items():
        section, field = key.split("__")
        if value is None:
            doc[section].pop(field, None)
        else:
            doc[section][field] = value
    return parse_design(doc, source="test")


real_pole = st.floats(-20.0, -0.2)


@st.composite
def designs(draw):
    p = sorted([draw(real_pole), draw(real_pole)])
    q = sorted([draw(real_pole), draw(real_pole)])
    rho_min = draw(st.floats(0.05, 1.5))
    rho_max = rho_min + draw(st.floats(0.0, 1.5))
    return design(gains__controller_poles=p, gains__observer_poles=q, uncertainty__c=draw(st.floats(0.0, 3.0)),
                  uncertainty__rho_min=rho_min, uncertainty__rho_max=rho_max,
                  lyapunov__d=draw(st.floats(0.01, 100.0)), lyapunov__d_bounds=None)  # fmt: skip


def test_gains_from_poles_match_the_closed_form():
    """MODEL_NOTES 7: k2 = p1 + p2, k1 = -p1 p2; l1 = p1 + p2, l2 = -p1 p2."""
    g = design_gains(design(gains__controller_poles=[-2.0, -3.5], gains__observer_poles=[-6.0, -9.0]))
    assert (g.k1, g.k2) == pytest.approx((-7.0, -5.5), abs=1e-12)
    assert (g.l1, g.l2) == pytest.approx((-15.0, -54.0), abs=1e-12)
    rep = design_gains(design(gains__controller_poles=[-4.0, -4.0], gains__observer_poles=[[-3.0, 2.0], [-3.0, -2.0]]))
    assert (rep.k1, rep.k2) == pytest.approx((-16.0, -8.0), abs=1e-12)  # acker: repeated poles
    assert (rep.l1, rep.l2) == pytest.approx((-6.0, -13.0), abs=1e-12)  # -(9 + 4)
    coef = design_gains(design(gains__controller_poles=None, gains__k1=-6.0, gains__k2=-5.0))
    assert np.sort(np.linalg.eigvals(coef.A_K).real)[[0, -1]] == pytest.approx([-3.0, -2.0])


@given(designs())
def test_lyapunov_residuals_and_norms(des):
    g = design_gains(des)
    ly = solve_lyapunov(g)
    assert ly.residual < 1e-10
    for A, P in ((g.A_K, ly.P_K), (g.A_L, ly.P_L)):
        assert np.abs(A.T @ P + P @ A + np.eye(10)).max() < 1e-10
        assert np.linalg.eigvalsh(P)[0] > 0
    assert ly.norm_K == pytest.approx(math.hypot(g.k1, g.k2), rel=1e-12)  # ||[k1 I, k2 I]||
    assert ly.norm_BK == pytest.approx(ly.norm_K, rel=1e-12)
    expected = 2 * math.sqrt(5) * ly.norm_PK + 4 * math.sqrt(5) * ly.norm_K * ly.norm_PK * ly.norm_PL
    assert sigma(ly) == pytest.approx(expected, rel=1e-14)


def test_python_controls_answers_are_kept_bit_for_bit(tmp_path, monkeypatch):
    """The gains and Lyapunov solutions python-control gives, kept on disk by their inputs: read back they equal its
    own answers bit for bit, a damaged entry is computed again, and a process that finds them does not import it."""
    import control

    from exo_design.design.lemma1 import solve_lyapunov

    monkeypatch.setenv("EXO_DESIGN_CACHE", str(tmp_path))
    des = load_design("paper")
    g = design_gains(des)  # computed (and kept)
    eye = np.eye(g.A.shape[0])
    P_K = np.asarray(control.lyap(g.A_K.T, eye))
    first = solve_lyapunov(g)
    again = solve_lyapunov(g)  # read back
    for ly in (first, again):
        assert np.array_equal(ly.P_K, 0.5 * (P_K + P_K.T)) and ly.residual < 1e-9
    assert np.array_equal(again.P_L, first.P_L)
    F = np.asarray(control.place(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                 np.array(des.controller_poles)))  # fmt: skip
    assert (g.k1, g.k2) == tuple(float(x) for x in (-F).ravel())
    entries = sorted((tmp_path / "memo").glob("control-*.json"))
    assert {p.name.split("-")[1] for p in entries} == {"lyap", "place"}
    for p in entries:
        p.write_text("{not json")
    assert np.array_equal(solve_lyapunov(design_gains(des)).P_K, first.P_K)  # damaged: computed again
    code = ("import sys; import exo_design as ex; ex.certify(ex.load_design('paper')); "
            "print('control' in sys.modules)")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ})
    assert r.returncode == 0 and r.stdout.strip() == "False", (r.stdout, r.stderr)


@given(designs(), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_casadi_eps_star_equals_the_closed_form(des, u, v):
    ly = solve_lyapunov(design_gains(des))
    rho = des.rho_min + u * (des.rho_max - des.rho_min)
    c = v * des.c
    a = float(eps_star_casadi(des.d, c, rho, ly))
    b = float(eps_star_closed_form(des.d, c, rho, ly))
    assert a == pytest.approx(b, rel=1e-9)


def test_the_first_crossing_is_returned_when_there_are_two_positive_roots():
    des = design(uncertainty__rho_min=0.5, uncertainty__rho_max=0.5, uncertainty__c=1.0, lyapunov__d=2.0,
                 lyapunov__d_bounds=None)  # fmt: skip
    ly = solve_lyapunov(design_gains(des))
    nPK, nPL, nK, nBK = ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK
    rho, c, d, n = 0.5, 1.0, 2.0, 5
    alpha = 2 * abs(1 - rho) * nPL * nBK
    beta = 2 * math.sqrt(n) * nPK * c + 2 * abs(1 - rho) * nPK * nBK
    lam = -nPK * nK - d * math.sqrt(n) * c * nPL + 2 * abs(1 - rho) * nPL * nBK + 2 * rho * nPK * nBK
    roots = np.sort(np.roots([d * alpha * beta, -(d * (alpha + beta) + lam**2), d]).real)
    assert roots[0] > 0 and roots[1] > roots[0]  # two positive roots
    e = float(eps_star_casadi(d, c, rho, ly))
    assert e == pytest.approx(roots[0], rel=1e-12)
    # T(eps) is positive definite on (0, eps*) and not just above it, nor between the roots.
    for x in np.geomspace(e * 1e-6, e * 0.999, 50):
        assert np.linalg.eigvalsh(t_matrix(x, d, c, rho, ly))[0] > 0
    assert np.linalg.eigvalsh(t_matrix(e * 1.001, d, c, rho, ly))[0] < 0
    assert np.linalg.eigvalsh(t_matrix(0.5 * (roots[0] + roots[1]), d, c, rho, ly))[0] < 0
    assert np.linalg.eigvalsh(t_matrix(roots[1] * 1.01, d, c, rho, ly))[0] < 0  # past the later root: T11 < 0


@given(designs())
def test_worst_case_against_a_brute_force_grid(des):
    ly = solve_lyapunov(design_gains(des))
    wc = worst_case(ly, des.d, des.c, des.rho_min, des.rho_max)
    # The grid holds rho = 1 when the interval does: |1 - rho| has its kink there, where the minimum
    # often lies, and a grid stepping over it is off by more than the tolerance below (hypothesis
    # found rho in [0.125, 1.125], c = 2, d = 3: the minimum 0.0053851 at rho = 1, the grid 0.0053906).
    R = np.linspace(des.rho_min, des.rho_max, 301)
    R = np.union1d(R, [1.0]) if des.rho_min < 1.0 < des.rho_max else R
    C = np.linspace(0.0, des.c, 301)
    rr, cc = np.meshgrid(R, C, indexing="ij")
    brute = eps_star_closed_form(des.d, cc, rr, ly).min()
    assert wc.eps_star <= brute * (1 + 1e-12)  # the search finds every minimum a fine grid finds
    assert wc.eps_star >= brute * (1 - 1e-3)  # and is not below the true minimum by more than the grid's error
    assert float(eps_star_closed_form(des.d, wc.c, wc.rho, ly)) == pytest.approx(wc.eps_star, rel=1e-9)


def test_worst_case_is_not_always_at_the_largest_rate():
    """Lemma 1 as printed is not monotone in c: its Lambda falls as c grows."""
    found = []
    for d in (0.05, 0.2, 1.0, 5.0, 20.0):
        des = design(lyapunov__d=d, lyapunov__d_bounds=None, uncertainty__c=2.0)
        ly = solve_lyapunov(design_gains(des))
        found.append(worst_case(ly, d, 2.0, des.rho_min, des.rho_max).c)
    assert any(c < 2.0 - 1e-9 for c in found)


def test_optimal_d_against_brute_force():
    des = load_design("paper")
    ly = solve_lyapunov(design_gains(des))
    wc, at_bound = optimize_d(ly, des.d_bounds, des.c, des.rho_min, des.rho_max)
    D = np.geomspace(*des.d_bounds, 3001)
    R, C = np.linspace(des.rho_min, des.rho_max, 41), np.linspace(0.0, des.c, 41)
    rr, cc = np.meshgrid(R, C, indexing="ij")
    W = np.array([eps_star_closed_form(d, cc, rr, ly).min() for d in D])
    assert not at_bound
    assert wc.eps_star >= W.max() * (1 - 1e-6)  # no d on a fine grid does better
    assert wc.eps_star == pytest.approx(0.0299665, rel=1e-5)


def test_switching_law_numbers():
    cert = ex.certify("paper")
    sw, e = cert["switching"], cert.eps_star
    assert sw["theta0"] == pytest.approx(1 / (cert["sigma"] * 0.5), rel=1e-14)
    n = sw["switches_to_certified"]
    seq = sw["eps_sequence"]
    assert seq[n] < e <= seq[n - 1] and seq[n] == pytest.approx(0.5 / 2**n)
    assert sw["dead_zone_constant"] == pytest.approx(2 * cert["M"] * max(0.5 * cert["norms"]["P_L"],
                                                                             cert["norms"]["P_K"]))  # fmt: skip


def test_linear_check_scale_invariance_and_eps_max():
    g = design_gains(load_design("paper"))
    # With c = 0 the eigenvalues at eps are those at eps = 1 divided by eps.
    for rho in (0.5, 1.0, 1.7):
        e1 = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(g, 1.0, rho, 0.0, 0, 0)))
        e3 = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(g, 0.3, rho, 0.0, 0, 0)))
        np.testing.assert_allclose(e3, e1 / 0.3, rtol=1e-9)
    assert linear_check(g, 0.03, 0.0, 0.8, 1.2).eps_max_stable is None
    lc = linear_check(g, 0.03, 0.5, 0.8, 1.2)
    e = lc.eps_max_stable
    worst = lambda x: max(np.linalg.eigvals(closed_loop_matrix(g, x, r, 0.5, s1, s2)).real.max()  # noqa: E731
                          for r in np.r_[np.linspace(0.8, 1.2, 9), 1.0] for s1 in (-1, 1) for s2 in (-1, 1))
    assert worst(e * 0.999) < 0 < worst(e * 1.001)


def test_certify_many_equals_certify():
    ds = [design(lyapunov__d=d, lyapunov__d_bounds=None) for d in (0.5, 5.0)] + [load_design("paper")]
    many = ex.certify_many(ds)
    for d, c in zip(ds, many, strict=True):
        single = ex.certify(d)
        assert single.to_dict() == c.to_dict()


def test_certificate_json_round_trip_and_verify(tmp_path):
    cert = ex.certify("paper")
    again = ex.Certificate.from_json(cert.to_json())
    assert again.to_dict() == cert.to_dict() and again.certified
    assert ex.verify(cert) == []
    f = tmp_path / "cert.json"
    f.write_text(cert.to_json())
    assert ex.verify(f) == []



def test_cli_certify_verify_and_exit_codes(tmp_path):
    out = tmp_path / "c.json"
    # the certification as a CI job runs it (its own process); the verifications and the operating eps below in
    # this process (the same exit codes and output, without an interpreter's start each)
    r = _cli("certify", "paper", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "CERTIFIED" in r.stdout and json.loads(out.read_text())["verdict"] == "certified"
    keys = {"schema", "exo_design_version", "input_sha256", "design", "gains", "norms", "sigma", "lyapunov_residual",
            "eps_star", "eps_star_closed_form", "worst_rho", "worst_c", "d", "d_at_bound", "switching",
            "linear_check", "verdict", "reasons"}  # fmt: skip
    data = json.loads(out.read_text())
    assert keys <= set(data)
    assert {"theta0", "switches_to_certified", "dead_zone_constant"} <= set(data["switching"])
    assert {"stable", "eps_max_stable"} <= set(data["linear_check"])
    assert set(data["gains"]) == {"k1", "k2", "l1", "l2"} and set(data["norms"]) == {"P_K", "P_L", "K", "BK"}
    assert cli_here("verify", str(out)).returncode == 0
    # A changed number is caught, and named.
    data["eps_star"] *= 1.5
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(data))
    r = cli_here("verify", str(bad))
    assert r.returncode == 1 and "eps_star" in r.stdout
    data["eps_star"] /= 1.5
    data["design"]["uncertainty"]["c"] = 0.7  # an edited design: its recorded input does not give it
    bad.write_text(json.dumps(data))
    r = cli_here("verify", str(bad))
    assert r.returncode == 1 and "design: differs" in r.stdout and "design.uncertainty.c" in r.stdout
    # Without the recorded input (a design built in Python), the numbers still have to follow from the design.
    del data["input"]
    data["input_sha256"] = data["design_sha256"] = hashlib.sha256(b"x").hexdigest()
    bad.write_text(json.dumps(data))
    r = cli_here("verify", str(bad))
    assert r.returncode == 1 and "eps_star" in r.stdout and "input_sha256" in r.stdout
    # An operating eps below Lemma 1's eps* (0.0300) is certified by both proofs; 0.1 by the LMI only (eps*_LMI
    # 1.57), so its exit code depends on [check] by; 1.7 lies between eps*_LMI and the linear limit (1.93).
    assert cli_here("certify", "paper", "--set", "check.eps=0.01", "--set", "check.by=lemma1").returncode == 0
    r = cli_here("certify", "paper", "--set", "check.eps=0.1", "--set", "check.by=lemma1")
    assert r.returncode == 1 and "NOT CERTIFIED (by Lemma 1" in r.stdout and "LMI: certified" in r.stdout
    r = cli_here("certify", "paper", "--set", "check.eps=0.1")
    assert r.returncode == 0 and "CERTIFIED (by the LMI" in r.stdout and "Lemma 1: not certified" in r.stdout
    r = cli_here("certify", "paper", "--set", "check.eps=1.7")
    assert r.returncode == 1 and "Lemma 1: not certified; LMI: not certified" in r.stdout


BAD = {
    "non-Hurwitz controller": ("gains.controller_poles=[-2.0, 3.0]", "gains.controller_poles"),
    "non-Hurwitz k1 > 0": (("gains.k1=6.0", "gains.k2=-5.0"), "gains.k1"),
    "non-Hurwitz observer": ("gains.observer_poles=[[1.0, 2.0], [1.0, -2.0]]", "gains.observer_poles"),
    "not conjugate": ("gains.observer_poles=[[-1.0, 2.0], [-2.0, -2.0]]", "gains.observer_poles"),
    "three poles": ("gains.controller_poles=[-1.0, -2.0, -3.0]", "gains.controller_poles"),
    "rho_min <= 0": ("uncertainty.rho_min=0.0", "uncertainty.rho_min"),
    "rho_min > rho_max": ("uncertainty.rho_min=1.5", "uncertainty.rho_max"),
    "c < 0": ("uncertainty.c=-0.1", "uncertainty.c"),
    "v < 0": ("uncertainty.v=-1", "uncertainty.v"),
    "a <= 1": ("switching.a=1.0", "switching.a"),
    "eps0 <= 0": ("switching.eps0=0", "switching.eps0"),
    "mu <= 0": ("switching.mu=-2", "switching.mu"),
    "d_bounds not positive": ("lyapunov.d_bounds=[0.0, 10.0]", "lyapunov.d_bounds"),
    "d_bounds not increasing": ("lyapunov.d_bounds=[10.0, 1.0]", "lyapunov.d_bounds"),
    "d not a number": ("lyapunov.d=best", "lyapunov.d"),
    "d negative": ("lyapunov.d=-1.0", "lyapunov.d"),
    "unknown key": ("switching.gamma=1.0", "switching.gamma"),
    "unknown section": ("weights.q=1.0", "weights"),
    "nan": ("uncertainty.c=nan", "uncertainty.c"),
    "infinity": ("switching.eps0=inf", "switching.eps0"),
    "operating eps <= 0": ("check.eps=0.0", "check.eps"),
    "unknown proof": ("check.by=lyapunov", "check.by"),
    "proof not a string": ("check.by=1", "check.by"),
    "sample rate zero": ("implementation.sample_rate=0", "implementation.sample_rate"),
    "sample rate negative": ("implementation.sample_rate=-1000", "implementation.sample_rate"),
    "sample rate 1e308": ("implementation.sample_rate=1e308", "implementation.sample_rate"),
    "delay not whole": ("implementation.delay=1.5", "implementation.delay"),
    "delay negative": ("implementation.delay=-1", "implementation.delay"),
    "delay a string": ("implementation.delay='one'", "implementation.delay"),
    "unknown discretisation": ("implementation.observer='rk4'", "implementation.observer"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_design_field_exits_2_naming_it(case):
    overrides, field = BAD[case]
    overrides = (overrides,) if isinstance(overrides, str) else overrides
    r = _cli("certify", "paper", *[a for o in overrides for a in ("--set", o)])
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert field in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_invalid_files_exit_2(tmp_path):
    toml = load_design("paper")
    text = (tmp_path / "x.toml")
    text.write_text("[gains\ncontroller_poles = [-1, -2]\n")
    r = _cli("certify", str(text))
    assert r.returncode == 2 and "malformed TOML" in r.stderr and str(text) in r.stderr
    both = tmp_path / "both.toml"
    both.write_text((tmp_path / "x.toml").read_text().replace("[gains\n", "[gains]\n") + "k1 = -6.0\nk2 = -5.0\n"
                    "observer_poles = [-6.0, -8.0]\n[uncertainty]\nc = 0.5\nv = 0.5\nrho_min = 0.8\nrho_max = 1.2\n"
                    "[lyapunov]\nd = 1.0\n[switching]\neps0 = 0.5\na = 2.0\nmu = 1.0\n")  # fmt: skip
    r = _cli("certify", str(both))
    assert r.returncode == 2 and "not both" in r.stderr and "gains.controller_poles" in r.stderr
    r = _cli("certify", "no-such-design")
    assert r.returncode == 2 and re.search(r"shipped: [a-z, -]*clinical-tuned, [a-z, -]*paper", r.stderr), r.stderr
    missing = tmp_path / "missing.toml"
    missing.write_text("[gains]\ncontroller_poles = [-1.0, -2.0]\nobserver_poles = [-3.0, -4.0]\n")
    r = _cli("certify", str(missing))
    assert r.returncode == 2 and "lyapunov" in r.stderr
    r = _cli("verify", str(tmp_path / "x.toml"))
    assert r.returncode == 2 and "not valid JSON" in r.stderr
    assert toml.name == "paper"


def test_non_hurwitz_error_names_the_eigenvalues():
    with pytest.raises(ex.NotHurwitzError) as info:
        design_gains(design(gains__controller_poles=[-2.0, 3.0]))
    assert "eigenvalue(s) 3" in str(info.value) and info.value.key == "gains.controller_poles"
    with pytest.raises(ex.NotHurwitzError, match=r"A_L = A \+ LC is not Hurwitz: eigenvalue\(s\) 1\+2j, 1-2j"):
        design_gains(design(gains__observer_poles=[[1.0, 2.0], [1.0, -2.0]]))


def test_a_certificate_does_not_depend_on_what_the_process_solved_before(tmp_path):
    """A design's certificate computed in a new process with an empty cache, and in this one after certifying two
    other designs, are the same to the last bit (cvxpy hands a cached problem's new data to its previous solver
    unless told not to, and Clarabel then keeps the first data's scaling: the evidence moved by 2e-5)."""
    import os

    out = tmp_path / "fresh.json"
    env = {**os.environ, "EXO_DESIGN_CACHE": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "certify", "paper", "--set", "implementation.delay=1",
                        "--json", str(out)], capture_output=True, text=True, env=env)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    fresh = json.loads(out.read_text())
    for other in ("clinical-tuned", "paper"):
        ex.certify(load_design(other))
    again = json.loads(ex.certify(load_design("paper", ["implementation.delay=1"])).to_json())
    assert again["lmi"]["evidence"] == fresh["lmi"]["evidence"] and len(fresh["lmi"]["evidence"]) > 1
    assert again["gains"] == fresh["gains"]
