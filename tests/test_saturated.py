"""The saturated loop (issue 32, item 3): the generalised sector condition about the moving equilibrium.

Checked: the shifted sector condition itself at random points (psi (psi - w) <= 0 on the slab, and a point off it
where it fails); the slab's level against the largest command deviation over sampled points of the set; the float64
check of the evidence and its refusal of tampered evidence; and the claim itself against simulations of the clipped
loop driven by the worst admissible inputs, from the boundary of the initial set (the donning offset, at both ends
of the equilibrium's command) and from the boundary of the certified set, for one joint and for five joints with
their own levels and a matrix gain error: V never leaves the level, and the runs end in the ultimate set.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import once

from exo_design.design.lmi.problem import B_DELTA, closed_loop, command_row
from exo_design.design.lmi.saturated import (
    SaturatedEvidence,
    check_saturated,
    command_input,
    saturated_extents,
    slab_level,
    solve_saturated,
    start_level,
)
from exo_design.design.lmi.shifted import zeta

RHO = (0.6, 1.2)
# a fast design of the clinical conditions (controller poles -5, -8; observer poles -30, -40), at eps = 0.06
K, L = (-40.0, -13.0), (-70.0, -1200.0)
EPS = 0.06
X1_0 = 0.04473  # the clinical donning offset (rad): the unclipped command starts near 500 rad/s^2
PREM = {"c_x": 2.0, "c_e": 1.0, "gamma": 0.1, "v_r": 0.3, "sigma": 5.0, "rho_min": RHO[0], "rho_max": RHO[1]}
S_NORM = 1.0  # sup ||s|| (rad/s^2)
S_JOINT = np.array([0.4, 0.8, 0.8, 0.3, 0.3])  # sup |s_j|
U_JOINT = np.array([151.0, 151.0, 152.0, 151.0, 152.0])  # the command's levels (rad/s^2)
U_PRIME = float(np.min(U_JOINT - S_JOINT))  # 150.2


@pytest.fixture(scope="session")
def evidence(run_dir):
    """Solved once in the run, whichever worker asks first (the others read its JSON)."""

    def build(folder):
        ev, failures = solve_saturated(K, L, S=S_NORM, u_level=U_PRIME, init=[X1_0, 0.0, 0.0, 0.0], x1_max=1.0,
                                       x2_max=10.0, e2_max=10.0, eps=EPS, **PREM)  # fmt: skip
        assert ev is not None, failures
        (folder / "ev.json").write_text(json.dumps(ev.to_dict()))

    ev = SaturatedEvidence.from_dict(json.loads((once(run_dir, "saturated-evidence", build) / "ev.json").read_text()))
    assert start_level(ev, [X1_0, 0, 0, 0], K, L, S_NORM) < ev.level  # the initial set is inside
    return ev


def test_the_shifted_sector_condition_holds_on_its_slab():
    """psi(u) = u - sat(u) with u = u~ - s, |s| <= S, obeys psi (psi - w) <= 0 whenever |u~ - w| <= U - S."""
    rng = np.random.default_rng(3)
    U, S = 2.0, 0.7
    s = rng.uniform(-S, S, 200_000)
    ut = rng.uniform(-20, 20, s.size)
    w = ut + rng.uniform(-(U - S), U - S, s.size)
    u = ut - s
    psi = u - np.clip(u, -U, U)
    assert (psi * (psi - w) <= 1e-12).all()
    assert (psi != 0).mean() > 0.5  # most of the points are clipped: the condition is not vacuous
    # off the slab it can fail: |u~ - w| = U - S + 0.5 with the worst s
    ut, s_, w_ = 5.0, -S, 5.0 - (U - S) - 0.5
    psi = (ut - s_) - min(max(ut - s_, -U), U)
    assert psi * (psi - w_) > 0


def test_the_slab_level_is_the_largest_command_deviation_over_the_set(evidence):
    ev = evidence
    kap = command_row(K, EPS)
    c0 = slab_level(ev.P, kap, ev.g, U_PRIME)
    # the maximum of |(kappa - g) . xi| over {xi^T P xi <= c0} is U' (at xi = c0 P^-1 w / sqrt(c0 w^T P^-1 w))
    w = kap - ev.g
    xi = np.linalg.solve(ev.P, w)
    xi *= math.sqrt(c0 / float(xi @ ev.P @ xi))
    assert abs(float(w @ xi)) == pytest.approx(U_PRIME, rel=1e-9)
    rng = np.random.default_rng(5)
    d = rng.normal(size=(4, 20_000))
    d *= np.sqrt(c0 / np.einsum("ij,ik,kj->j", d, ev.P, d))
    assert np.abs(w @ d).max() <= U_PRIME * (1 + 1e-9)
    assert ev.level <= c0


def _args(ev):
    return (ev.P, ev.alpha, ev.T, ev.g, ev.t, ev.s, ev.tau, ev.lam, ev.mu, ev.level)


def test_the_evidence_is_checked_in_float64_and_refuses_tampering(evidence):
    ev = evidence
    names = ("P", "alpha", "T", "g", "t", "s", "tau", "lam", "mu", "level")
    ok, ell, margin, why = check_saturated(*_args(ev), k=K, l=L, **PREM, u_level=U_PRIME, eps=EPS)
    assert ok, why
    by_hand = (PREM["v_r"] ** 2 * sum(a * (1 + 1 / b) for a, b in zip(ev.lam, ev.tau, strict=True))
               + ev.mu * PREM["sigma"] ** 2) / ev.alpha  # fmt: skip
    assert ell == pytest.approx(by_hand, rel=1e-9)
    assert ell < ev.level and margin > 0
    bad = [("g", ev.g * 0.5), ("T", ev.T * 1e3), ("level", ev.level * 4.0), ("alpha", ev.alpha * 100),
           ("P", ev.P * np.diag([1, 1, 1, 0.2])), ("P", ev.P * np.nan), ("level", math.inf),
           ("mu", -1.0)]  # fmt: skip
    for name, value in bad:
        a = dict(zip(names, _args(ev), strict=True))
        a[name] = value
        ok, ell, _, why = check_saturated(*a.values(), k=K, l=L, **PREM, u_level=U_PRIME, eps=EPS)
        assert not ok and why, name
    # a lower saturation level, or a larger premise, than the evidence was made for is refused
    ok, _, _, why = check_saturated(*_args(ev), k=K, l=L, **PREM, u_level=U_PRIME / 2, eps=EPS)
    assert not ok and "slab" in why
    ok, _, _, why = check_saturated(*_args(ev), k=K, l=L, **{**PREM, "gamma": 3.0}, u_level=U_PRIME, eps=EPS)
    assert not ok and "negative definite" in why
    ok, _, _, why = check_saturated(*_args(ev), k=K, l=L, **PREM, u_level=-1.0, eps=EPS)
    assert not ok and "U'" in why


def _clipped_run(ev, x0, s0, *, joints=1, rng=None, T_end=0.4, dt=1e-4):
    """RK4 on the clipped loop about the equilibrium, driven by the worst admissible inputs at every step.

    State per joint: the deviation xi~ and s (|s_j| <= S_j, ||s|| <= S, |s'| <= sigma). The command is
    u = kappa . (xi~ + zeta s), clipped per joint at U_j; psi = u - sat(u). d1 pushes V up at the premise's bound
    (c_x ||x2|| + c_e ||e2|| + v_r, plus gamma ||u~ - psi|| through a matrix gain error of that norm for five joints),
    d2 = s' likewise (while s stays within its bounds), rho at the vertex with the larger V'. Returns (max V,
    final V) over the run."""
    P, n = ev.P, joints
    z, kap = zeta(K, L, EPS), command_row(K, EPS)
    A = {r: closed_loop(K, L, r, EPS) for r in RHO}
    Bu = {r: command_input(r) for r in RHO}
    Uj, Sj = U_JOINT[:n], S_JOINT[:n] * (S_NORM / max(S_NORM, float(np.linalg.norm(S_JOINT[:n]))))
    Delta = None
    if n > 1:
        X = rng.normal(size=(n, n))
        Delta = PREM["gamma"] / RHO[1] * X / np.linalg.norm(X, 2)

    def f(y):
        X, s = y[: 4 * n].reshape(4, n), y[4 * n :]
        grad = P @ X
        u = kap @ (X + np.outer(z, s))
        psi = u - np.clip(u, -Uj, Uj)
        ut = kap @ X
        best = None
        for r in RHO:
            dx = A[r] @ X - np.outer(Bu[r], psi)
            if Delta is not None:
                dx = dx + np.outer(B_DELTA, r * (Delta @ (ut - psi)))
            vdot = float(np.sum(grad * dx))
            if best is None or vdot > best[0]:
                best = (vdot, dx)
        dx = best[1]
        bound = PREM["c_x"] * np.linalg.norm(X[1]) + PREM["c_e"] * np.linalg.norm(X[3]) + PREM["v_r"]
        if Delta is None:
            bound += PREM["gamma"] * np.linalg.norm(ut - psi)
        gb, gz = B_DELTA @ grad, z @ grad
        nb = np.linalg.norm(gb)
        d1 = bound * gb / nb if nb > 0 else np.zeros(n)
        d2 = -PREM["sigma"] * np.sign(gz) / math.sqrt(n)
        d2 = np.where((np.abs(s) >= Sj) & (np.sign(d2) == np.sign(s)), 0.0, d2)  # s stays within its bounds
        return np.concatenate([(dx + np.outer(B_DELTA, d1) - np.outer(z, d2)).ravel(), d2])

    y = np.concatenate([np.asarray(x0, dtype=float).ravel(), np.asarray(s0, dtype=float)])
    top, clipped = 0.0, 0
    for _ in range(int(T_end / dt)):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[4 * n :] = np.clip(y[4 * n :], -Sj, Sj)
        X = y[: 4 * n].reshape(4, n)
        top = max(top, float(np.sum(X * (P @ X))))
        clipped += int((np.abs(kap @ (X + np.outer(z, y[4 * n :]))) > Uj).any())
    X = y[: 4 * n].reshape(4, n)
    return top, float(np.sum(X * (P @ X))), clipped * dt, y


def _expected_end(ev, V0, T_end):
    """V' <= -alpha (V - ell): V(T) <= ell + (V0 - ell) exp(-alpha T)."""
    return ev.ell + max(V0 - ev.ell, 0.0) * math.exp(-ev.alpha * T_end)


def test_the_clipped_loop_from_the_initial_sets_boundary_stays_in_the_set_and_settles(evidence):
    """The donning offset at +-X1_0 with the equilibrium's command at either end (one joint; then five joints with
    their own levels and a gain error of norm gamma): the command is clipped for a while, V stays below the level
    and ends below the decay's prediction from the start's bound."""
    ev = evidence
    z = zeta(K, L, EPS)
    V_start = start_level(ev, [X1_0, 0, 0, 0], K, L, S_NORM)
    for x1 in (X1_0, -X1_0):
        for s0 in (S_JOINT[0], -S_JOINT[0]):
            xi0 = np.array([x1, 0.0, 0.0, 0.0]) - z * s0
            assert float(xi0 @ ev.P @ xi0) <= V_start * (1 + 1e-12)
            top, end, clipped, _ = _clipped_run(ev, xi0, [s0])
            assert top <= ev.level * (1 + 1e-3)
            assert end <= _expected_end(ev, V_start, 0.4) * (1 + 1e-3) + 1e-9
            assert clipped > 2e-3  # the unclipped command would be some 500 rad/s^2: the clipped loop is tested
    rng = np.random.default_rng(17)
    for _ in range(2):
        d = rng.normal(size=5)
        x1 = X1_0 * d / np.linalg.norm(d)
        s0 = rng.uniform(-1, 1, 5) * S_JOINT
        s0 *= min(1.0, S_NORM / float(np.linalg.norm(s0)))
        X0 = np.vstack([x1, np.zeros((3, 5))]) - np.outer(z, s0)
        top, end, clipped, _ = _clipped_run(ev, X0, s0, joints=5, rng=rng, T_end=0.3)
        assert top <= ev.level * (1 + 1e-3)
        assert clipped > 1e-3


def test_the_clipped_loop_from_the_sets_boundary_stays_inside(evidence):
    """From random points of the boundary {V = level}, under the worst inputs: V never exceeds the level and ends
    below the decay's prediction."""
    ev = evidence
    rng = np.random.default_rng(23)
    for _ in range(4):
        d = rng.normal(size=4)
        xi0 = d * math.sqrt(ev.level / float(d @ ev.P @ d))
        top, end, _, _ = _clipped_run(ev, xi0, [0.0], T_end=0.2)
        assert top <= ev.level * (1 + 1e-3)
        assert end <= _expected_end(ev, ev.level, 0.2) * (1 + 1e-3) + 1e-9


def test_the_sets_extents_and_the_ultimate_bound(evidence):
    ev = evidence
    x = saturated_extents(ev, K, L, S_NORM, level=ev.ell)
    Pi = np.linalg.inv(ev.P)
    assert x["x1"] == pytest.approx(math.sqrt(ev.ell * Pi[0, 0]) + abs(zeta(K, L, EPS)[0]) * S_NORM, rel=1e-12)
    full = saturated_extents(ev, K, L, S_NORM)
    assert full["x1"] >= X1_0  # the set holds the donning offset
    assert full["u_dev"] >= U_PRIME  # and reaches where the command is clipped


def _region():
    from exo_design.design.premises.region import Region

    return Region(q_min=(-1.0,) * 5, q_max=(1.0,) * 5, qd_max=0.5, qdd_max=0.5, x1_max=1.0, x2_max=10.0, e2_max=10.0,
                  initial_x1=X1_0)


def _route_shift():
    shift = {"S": S_NORM, "hop": 0.6, **{k: v for k, v in PREM.items() if not k.startswith("rho")}}
    shift.update({f"S_joint_{j + 1}": float(x) for j, x in enumerate(S_JOINT)})
    return shift


def _linear():
    """The unclipped loop's ellipsoid about the equilibrium at EPS, on the same premises (for the hand-over)."""
    from exo_design.design.lmi.shifted import solve_shifted

    prem = {**PREM, "v_r": PREM["v_r"] + PREM["c_e"] * abs(zeta(K, L, EPS)[3]) * S_NORM}
    ev, failures = solve_shifted(K, L, eps=EPS, **prem)
    assert ev is not None, failures
    return ev


def _route(given=None, linear=None):
    from exo_design.design.routes import saturated_route

    region = _region()
    shift = _route_shift()
    return saturated_route(k=K, l=L, path=[EPS], shift=shift, u_levels=tuple(U_JOINT), rho_min=RHO[0],
                            rho_max=RHO[1], rho_steps=1, region=region, terms=None, given=given,
                            linear=linear), shift  # fmt: skip


@pytest.fixture(scope="session")
def route(run_dir):
    """The route without an unclipped ellipsoid, solved once in the run (its section and x1 kept as JSON)."""

    def build(folder):
        out, _ = _route()
        (folder / "route.json").write_text(json.dumps({"section": out["section"], "x1": out["x1"],
                                                       "envelope": out["envelope"]}))  # fmt: skip

    out = json.loads((once(run_dir, "saturated-route", build) / "route.json").read_text())
    return out, _route_shift()


def test_the_guarantees_clipped_route_recomputed_from_its_evidence(route):
    """The chain's level from the initial set and one step of rho (sqrt(V_0) + sqrt(zeta^T P zeta) (S + kick)) lies
    inside the region's level; the ultimate x1 bound is the set's extent at ell plus the equilibrium's; U' is the
    joints' smallest room above their equilibrium's command; verify's path re-checks the evidence and refuses a
    tampered one."""
    out, shift = route
    sec = out["section"]
    assert out["envelope"] is not None, out["reasons"]
    assert sec["u_level"] == pytest.approx(float(np.min(U_JOINT - S_JOINT)), rel=1e-12)
    (en,) = sec["entries"]
    P = np.array(en["evidence"]["P"])
    z = zeta(K, L, EPS)
    kick = (1 / RHO[0] - 1 / RHO[1]) * shift["hop"]
    start = (math.sqrt(P[0, 0]) * X1_0 + math.sqrt(z @ P @ z) * S_NORM + math.sqrt(z @ P @ z) * kick) ** 2
    assert en["level_reached"] == pytest.approx(max(start, en["evidence"]["ell"]), rel=1e-9)
    assert en["level_reached"] <= en["evidence"]["level"]
    ell = en["evidence"]["ell"]
    x1 = math.sqrt(ell * np.linalg.inv(P)[0, 0]) + abs(z[0]) * S_NORM
    assert en["ultimate"]["x1"] == pytest.approx(x1, rel=1e-9)
    # the nested stages (no unclipped ellipsoid given here) each end in their own ultimate set: the smallest bound
    stages = [math.sqrt(st["ell"] * np.linalg.inv(np.array(st["P"]))[0, 0]) + abs(z[0]) * S_NORM
              for st in en["handover"]["stages"]]  # fmt: skip
    assert out["x1"] == pytest.approx(min([x1, *stages]), rel=1e-9)
    assert out["envelope"]["x1"] >= X1_0  # the donning offset is in the set the chain reaches
    again, _ = _route(given=sec)
    assert again["x1"] == pytest.approx(out["x1"], rel=1e-12)
    bad = {**sec, "entries": [{**en, "evidence": {**en["evidence"], "g": [0.5 * x for x in en["evidence"]["g"]]}}]}
    refused, _ = _route(given=bad)
    assert refused["envelope"] is None and "no verified region" in refused["reasons"][0]


def test_a_level_below_the_equilibriums_command_is_refused_with_the_joint():
    from exo_design.design.routes import saturated_route

    region, shift = _region(), _route_shift()
    levels = (151.0, 0.5, 152.0, 151.0, 152.0)  # joint 2's level is below its sup |s_2| = 0.8
    out = saturated_route(k=K, l=L, path=[EPS], shift=shift, u_levels=levels, rho_min=RHO[0], rho_max=RHO[1],
                           rho_steps=1, region=region, terms=None, given=None)  # fmt: skip
    assert out["envelope"] is None and "joint 2" in out["reasons"][0]


def test_the_unclipped_ellipsoid_takes_over_where_the_clipped_set_ends_inside_it(route, evidence):
    """The hand-over's numbers by hand: each nested clipped stage holds its predecessor's ultimate set after a step
    of rho (strictly, with room for another step); the unclipped ellipsoid's level U'^2 / (kappa^T P_lin^-1 kappa)
    holds the last stage's; the x1 bound is then the unclipped ellipsoid's. A run of the clipped loop from the
    donning offset under the worst inputs ends below it."""
    from exo_design.design.lmi.saturated import contained_level
    from exo_design.design.lmi.shifted import deviation_extents

    lin = _linear()
    out, shift = _route(given=route[0]["section"], linear={EPS: lin})
    (en,) = out["section"]["entries"]
    hand = en["handover"]
    assert hand["holds"], hand
    z, kap = zeta(K, L, EPS), command_row(K, EPS)
    step = (1 / RHO[0] - 1 / RHO[1]) * shift["hop"]

    def outer(P, ell):
        return P / (math.sqrt(ell) + math.sqrt(z @ P @ z) * step) ** 2

    cur = (np.array(en["evidence"]["P"]), en["evidence"]["ell"])
    for st in hand["stages"]:
        P = np.array(st["P"])
        inner = contained_level(P, outer(*cur))
        assert (math.sqrt(max(inner, st["ell"])) + math.sqrt(z @ P @ z) * step) ** 2 < st["level"]
        cur = (P, st["ell"])
    c_lin = U_PRIME**2 / float(kap @ np.linalg.inv(lin.P) @ kap)
    assert hand["level"] == pytest.approx(c_lin, rel=1e-9)
    need = (math.sqrt(max(contained_level(lin.P, outer(*cur)), lin.ell)) + math.sqrt(z @ lin.P @ z) * step) ** 2
    assert hand["needed"] == pytest.approx(need, rel=1e-9) and need < c_lin
    lin_x1 = deviation_extents(lin, K, L, S_NORM)["x1"]
    stages = [math.sqrt(st["ell"] * np.linalg.inv(np.array(st["P"]))[0, 0]) + abs(z[0]) * S_NORM
              for st in hand["stages"]]  # fmt: skip
    assert out["x1"] == pytest.approx(min([en["ultimate"]["x1"], *stages, lin_x1]), rel=1e-12)
    assert out["x1"] < 0.05 * en["ultimate"]["x1"]  # the hand-over tightens the bound by far
    assert out["x1"] <= route[0]["x1"]
    assert "takes over" in out["reasons"][0]
    # verify's path: the stages re-checked, not solved; a tampered stage ends the chain there
    again, _ = _route(given=out["section"], linear={EPS: lin})
    assert again["x1"] == pytest.approx(out["x1"], rel=1e-12)
    if hand["stages"]:
        bad_stage = {**hand["stages"][0], "g": [0.0, 0.0, 0.0, 0.0]}
        bad = {**out["section"], "entries": [{**en, "handover": {**hand, "stages": [bad_stage]}}]}
        worse, _ = _route(given=bad, linear={EPS: lin})
        assert worse["x1"] > out["x1"]
    # the clipped loop itself, from the donning offset, under the worst inputs: ||x1|| ends below the bound
    ev = evidence
    s0 = S_JOINT[0]
    _, _, _, y = _clipped_run(ev, np.array([X1_0, 0.0, 0.0, 0.0]) - z * s0, [s0], T_end=1.0)
    assert abs(y[0] + z[0] * y[4]) <= out["x1"]


def test_the_guarantee_proves_the_clipped_loop_when_the_linear_sets_reach_the_levels():
    """guarantee_section end to end: the linear routes' envelope reaches the command's levels (the donning offset's
    unclipped command is some 500 rad/s^2), so the clipped route is the one proved: its bound replaces theirs, entry
    by entry, its envelope is the guarantee's and the command's claim holds by the clip."""
    from exo_design.design.guarantee import guarantee_section

    region, shift = _region(), _route_shift()
    g = guarantee_section(k=K, l=L, c=PREM["c_x"], v=PREM["v_r"], gamma=PREM["gamma"], rho_min=RHO[0],
                          rho_max=RHO[1], kind="derived", region=region, path=[EPS], path_basis="one eps",
                          evidence={}, u_levels=tuple(U_JOINT), shift=shift, rho_steps=1)  # fmt: skip
    sat = g["saturated"]
    assert sat["envelope"] is not None, sat["reasons"]
    assert g["envelope_linear"]["u"] > min(U_JOINT)  # the linear sets reach the clip
    assert g["x1_bound"] == pytest.approx(sat["x1"], rel=1e-12)
    (en,) = g["entries"]
    assert en["x1_bound"] == pytest.approx(sat["x1"], rel=1e-12) and "x1_bound_linear" in en
    assert g["envelope"]["x2"] == pytest.approx(sat["envelope"]["x2"], rel=1e-12)
    assert g["envelope"]["u"] <= float(np.linalg.norm(U_JOINT)) * (1 + 1e-12)
    assert g["invariant"] is True
    assert any("clipped loop is the one proved" in r for r in g["reasons"])
    assert not any("it may saturate" in r for r in g["reasons"])
    assert not any(r in g["reasons"] for r in g["shifted"]["reasons"])  # the unclipped loop's claims are not made
    # verify's path: the same section from the certificate's own, no solver
    again = guarantee_section(k=K, l=L, c=PREM["c_x"], v=PREM["v_r"], gamma=PREM["gamma"], rho_min=RHO[0],
                              rho_max=RHO[1], kind="derived", region=region, path=[EPS], path_basis="one eps",
                              evidence={}, u_levels=tuple(U_JOINT), shift=shift, rho_steps=1, given=g)  # fmt: skip
    assert again["x1_bound"] == pytest.approx(g["x1_bound"], rel=1e-12) and again["invariant"] is True
