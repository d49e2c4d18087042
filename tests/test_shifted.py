"""The loop about its moving equilibrium (issue 32, item 2): xi* = zeta kron s and the deviation's invariant set.

Checked: zeta against its closed form and the identities that make xi* the equilibrium for any matrix gain; the
torque at the equilibrium against the plant's own holding torque tau_ff0 / rho (the models, at a plant of the box);
the bounds S, hop and sigma against the models at random and adversarial states of the clinical region, plants of
the box and both ends of rho (sigma against a central difference along trajectories); the float64 check of the
deviation's ellipsoid (and its refusal of tampered evidence); its invariance against simulations of the loop with
the worst admissible inputs, for one joint and for five joints with a matrix gain.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design.design.lmi.problem import B_DELTA, closed_loop, command_row
from exo_design.design.lmi.shifted import check_shifted, deviation_extents, solve_shifted, zeta
from exo_design.design.premises import derived_cached, parse_premises
from exo_design.design.premises.shifted import shift_cached
from exo_design.model.core import build_model
from exo_design.parameters import load_parameters

RHO = (0.6, 1.2)
# clinical-tuned's gains (controller poles -3.816, -4.546; observer poles -21.75, -12.16)
K, L = (-17.347536, -8.362), (-33.91, -264.48)


@pytest.fixture(scope="module")
def clinical():
    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    d = derived_cached(region, pset)
    return region, pset, shift_cached(region, pset, terms=d.terms)


@pytest.mark.parametrize("eps", [0.01, 0.045, 0.3])
def test_zeta_is_the_equilibrium_per_unit_of_s_for_every_gain(eps):
    k1, k2 = K
    l1, l2 = L
    z = zeta(K, L, eps)
    closed = np.array([eps**2 * (l1 * k2 - l2 - k1) / (k1 * l2), 0.0, -(eps**2) / l2, eps * l1 / l2])
    assert z == pytest.approx(closed, rel=1e-12, abs=1e-300)
    assert float(command_row(K, eps) @ z) == pytest.approx(-1.0, rel=1e-12)  # u* = -s
    for g in (0.3, 1.0, 2.7):  # A_cl(g) zeta = -g b: the equilibrium of a constant delta_0 is zeta delta_0 / g
        r = closed_loop(K, L, g, eps) @ z + g * B_DELTA
        assert np.abs(r).max() <= 1e-12 * np.abs(closed_loop(K, L, g, eps)).max() * np.abs(z).max()


def _spd(rng, n, lo, hi):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q @ np.diag(rng.uniform(lo, hi, n)) @ Q.T


def test_the_five_joint_loop_with_a_matrix_gain_settles_at_zeta_kron_s():
    """For G = rho M^-1 Mh (not symmetric) the loop's equilibrium is zeta kron G^-1 delta_0: the residual of the
    linear equations is at rounding level, and a simulation from rest converges to it with u -> -G^-1 delta_0."""
    from scipy.linalg import expm, solve

    rng = np.random.default_rng(3)
    n, eps = 5, 0.05
    M, Mh = _spd(rng, n, 0.2, 8.0), _spd(rng, n, 0.2, 8.0)
    G = 0.7 * solve(M, Mh)
    A1 = closed_loop(K, L, 0.0, eps)  # A_bar
    kap = command_row(K, eps)
    A = np.kron(A1, np.eye(n)) + np.kron(np.outer(B_DELTA, kap), G)
    d0 = rng.normal(size=n)
    s = solve(G, d0)
    xs = np.kron(zeta(K, L, eps), s)
    res = A @ xs + np.kron(B_DELTA, d0)
    assert np.abs(res).max() <= 1e-9 * np.abs(A).max() * np.abs(xs).max()
    aug = np.zeros((4 * n + 1, 4 * n + 1))
    aug[:-1, :-1], aug[:-1, -1] = A, np.kron(B_DELTA, d0)
    x = (expm(aug * 20.0) @ np.r_[np.zeros(4 * n), 1.0])[:-1]  # 20 s: hundreds of the slowest time constants
    assert x == pytest.approx(xs, rel=1e-6, abs=1e-9 * np.abs(xs).max())
    u = np.kron(kap, np.eye(n)) @ x
    assert u == pytest.approx(-s, rel=1e-6)


def _box_plant(pset, rng):
    table = load_parameters(which="corrected")
    plant = build_model(pset.plant)
    names = [s.name for s in plant.sym.constants]
    x = rng.choice([-1.0, 1.0], size=len(names)) * rng.uniform(0.5, 1.0, size=len(names)) ** 0.1
    vals = {k: table.nominal[k] + pset.tolerance * xi * table.tolerance[k] for k, xi in zip(names, x, strict=True)}
    return plant.with_params(table.replace(**vals))


def _ball(rng, k, radius):
    x = rng.normal(size=(k, 5))
    r = radius * np.where(rng.uniform(size=(k, 1)) < 0.5, 1.0, rng.uniform(size=(k, 1)) ** 0.2)
    return x * r / np.linalg.norm(x, axis=1, keepdims=True)


def _s(plant, ctrl, q, qd, qdd, rho):
    """s = Mh^-1 (tau_ff0 / rho - tau_ff0^) at (q, qd_d, qdd_d), per row."""
    tau = (np.einsum("pab,pb->pa", plant.inertia(q), qdd) + np.einsum("pab,pb->pa", plant.coriolis(q, qd), qd)
           + plant.gravload(q))  # fmt: skip
    Mh = ctrl.inertia(q)
    tau_h = np.einsum("pab,pb->pa", Mh, qdd) + np.einsum("pab,pb->pa", ctrl.coriolis(q, qd), qd) + ctrl.gravload(q)
    return np.linalg.solve(Mh, (tau / rho - tau_h)[..., None])[..., 0], np.linalg.solve(Mh, tau[..., None])[..., 0]


def test_the_torque_at_the_equilibrium_is_the_plants_holding_torque_over_rho():
    """At u* = -s the law's torque Mh (qdd_d - u*) + Hh(qd_d) + Gh is tau_ff0 / rho exactly (each joint its own)."""
    rng = np.random.default_rng(5)
    _, _, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    plant, ctrl = _box_plant(pset, rng), build_model("paper")
    q = rng.uniform(-1, 1, size=(50, 5))
    qd, qdd = rng.normal(size=(50, 5)), rng.normal(size=(50, 5))
    rho = 0.65
    s, _ = _s(plant, ctrl, q, qd, qdd, rho)
    law = (np.einsum("pab,pb->pa", ctrl.inertia(q), qdd + s) + np.einsum("pab,pb->pa", ctrl.coriolis(q, qd), qd)
           + ctrl.gravload(q))  # fmt: skip
    tau = (np.einsum("pab,pb->pa", plant.inertia(q), qdd) + np.einsum("pab,pb->pa", plant.coriolis(q, qd), qd)
           + plant.gravload(q))  # fmt: skip
    assert law == pytest.approx(tau / rho, rel=1e-10, abs=1e-10)


def test_the_equilibriums_bounds_hold_on_the_models(clinical):
    """S >= ||s||, hop >= ||Mh^-1 tau_ff0|| and sigma >= ||s'|| (a central difference along trajectories whose
    rates, reference rates, accelerations and jerks are in the region's bounds) at random and adversarial states,
    plants of the box and both ends of rho. The sampled worst is reported beside the bound (the ratios go in the
    issue's note); S is asserted within 1.6 times it, sigma within 8 times (measured 1.29 and 5.0)."""
    region, pset, b = clinical
    rng = np.random.default_rng(32)
    ctrl = build_model("paper")
    lo, hi = np.array(region.q_min), np.array(region.q_max)
    V, A, X2, J = region.qd_max, region.qdd_max, region.x2_max, region.qddd_max
    worst = {"S": 0.0, "hop": 0.0, "sigma": 0.0}
    joint = {key: np.zeros(5) for key in worst}  # per joint: |s_j|, |(Mh^-1 tau_ff0)_j|, |s_j'|
    h = 1e-5
    for _ in range(8):
        plant = _box_plant(pset, rng)
        k = 1500
        q = lo + (hi - lo) * rng.uniform(size=(k, 5))
        q = np.where(rng.uniform(size=q.shape) < 0.4, np.where(rng.uniform(size=q.shape) < 0.5, lo, hi), q)
        qd, qdd, jerk = _ball(rng, k, V), _ball(rng, k, A), _ball(rng, k, J)
        w = _ball(rng, k, V + X2)  # the arm's own rate, qd_d - x2
        for rho in RHO:
            s, m = _s(plant, ctrl, q, qd, qdd, rho)
            worst["S"] = max(worst["S"], float(np.linalg.norm(s, axis=1).max()))
            worst["hop"] = max(worst["hop"], float(np.linalg.norm(m, axis=1).max()))
            joint["S"], joint["hop"] = np.maximum(joint["S"], np.abs(s).max(0)), np.maximum(joint["hop"], np.abs(m).max(0))

            ends = [_s(plant, ctrl, q + w * t, qd + qdd * t + 0.5 * jerk * t**2, qdd + jerk * t, rho)[0]
                    for t in (h, -h)]  # fmt: skip
            ds = (ends[0] - ends[1]) / (2 * h)
            worst["sigma"] = max(worst["sigma"], float(np.linalg.norm(ds, axis=1).max()))
            joint["sigma"] = np.maximum(joint["sigma"], np.abs(ds).max(0))
    for key, x in worst.items():
        assert x <= b[key], (key, x, b[key])
        rows = np.array([b[f"{key}_joint_{j}"] for j in range(1, 6)])
        assert (joint[key] <= rows).all() and (rows <= b[key] * (1 + 1e-12)).all(), (key, joint[key], rows)
    assert worst["S"] >= b["S"] / 1.6, worst
    assert worst["sigma"] >= b["sigma"] / 8.0, worst


def test_the_residuals_rates_bound_each_joint_on_the_models(clinical):
    """Joint by joint (the peak route's premise): |(delta - delta_0)_j| <= c_x,j ||x2|| + c_e,j ||e2|| + v_r at
    random and adversarial states, plants of the box and both ends of rho, with delta - delta_0 = M^-1 (H(qd) -
    H(qd_d)) - rho M^-1 (Hh(qd_hat) - Hh(qd_d)) from the models (qd = qd_d - x2, qd_hat = qd_d - x2 + e2); each
    joint's rate at most the whole's, and not vacuous on the joints whose residual is not negligible."""
    region, pset, b = clinical
    rng = np.random.default_rng(41)
    ctrl = build_model("paper")
    lo, hi = np.array(region.q_min), np.array(region.q_max)
    cx, ce = (np.array([b[f"{k}_joint_{j}"] for j in range(1, 6)]) for k in ("c_x", "c_e"))
    assert (cx <= b["c_x"]).all() and (ce <= b["c_e"]).all()
    worst = np.zeros(5)

    def H(model, q, w):
        return np.einsum("pab,pb->pa", model.coriolis(q, w), w)

    for _ in range(6):
        plant = _box_plant(pset, rng)
        k = 1500
        q = lo + (hi - lo) * rng.uniform(size=(k, 5))
        q = np.where(rng.uniform(size=q.shape) < 0.4, np.where(rng.uniform(size=q.shape) < 0.5, lo, hi), q)
        qd_d, x2, e2 = _ball(rng, k, region.qd_max), _ball(rng, k, region.x2_max), _ball(rng, k, region.e2_max)
        M = plant.inertia(q)
        for rho in RHO:
            r = np.linalg.solve(M, (H(plant, q, qd_d - x2) - H(plant, q, qd_d)
                                    - rho * (H(ctrl, q, qd_d - x2 + e2) - H(ctrl, q, qd_d)))[..., None])[..., 0]
            bound = (cx * np.linalg.norm(x2, axis=1, keepdims=True) + ce * np.linalg.norm(e2, axis=1, keepdims=True)
                     + b["v_r"])  # fmt: skip
            worst = np.maximum(worst, (np.abs(r) / bound).max(axis=0))
    assert (worst <= 1.0).all(), worst
    assert (worst[:3] > 0.05).all(), worst  # the wrist's residual is tiny beside its rows' bound


def test_the_clinical_jerk_bound_is_the_minimum_jerk_closed_form():
    """qddd_max = 60 ||Delta|| / T^3 rounded up, Delta the first move lengthened by the largest donning offset (the
    reference starts at the measured pose): the worst donned reference's jerk (a central difference of its
    acceleration) stays inside it and reaches it at the first segment's ends."""
    from conftest import DONNING, worst_donned_clinical

    from exo_design.sim.reference import reference_values

    _, region, _ = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    sc = worst_donned_clinical()
    t = np.linspace(0.0, sc.horizon, 140001)
    _, _, qdd = reference_values(sc.reference, t)
    jerk = np.gradient(qdd, t, axis=0)
    peak = float(np.linalg.norm(jerk, axis=1).max())
    assert peak <= region.qddd_max
    assert peak >= 0.98 * region.qddd_max
    delta = np.array([0.35, 0.6, 0.8, 0.3, 0.25]) + DONNING
    assert region.qddd_max == pytest.approx(60 * np.linalg.norm(delta) / 27.0, abs=1e-2)
    assert region.qddd_max >= 60 * np.linalg.norm(delta) / 27.0


def _evidence(eps=0.02):
    z = zeta(K, L, eps)
    prem = {"c_x": 4.51, "c_e": 2.54, "gamma": 0.25, "sigma": 20.0, "rho_min": RHO[0], "rho_max": RHO[1]}
    prem["v_r"] = 0.05 + prem["c_e"] * abs(z[3]) * 6.75
    ev, failures = solve_shifted(K, L, eps=eps, **prem)
    assert ev is not None, failures
    return ev, prem


def test_the_deviations_evidence_is_checked_in_float64_and_refuses_tampering():
    ev, prem = _evidence()
    args = (ev.P, ev.alpha, ev.t, ev.s, ev.tau, ev.lam, ev.mu)
    ok, ell, _, why = check_shifted(*args, k=K, l=L, eps=ev.eps, **prem)
    assert ok, why
    by_hand = (prem["v_r"] ** 2 * sum(lam * (1 + 1 / tau) for lam, tau in zip(ev.lam, ev.tau, strict=True))
               + ev.mu * prem["sigma"] ** 2) / ev.alpha  # fmt: skip
    assert ell == pytest.approx(by_hand, rel=1e-9)
    assert ev.to_dict()["ell"] == pytest.approx(ell, rel=1e-12)
    bad = [("P", ev.P * np.diag([1, 1, 1, 0.5])), ("alpha", ev.alpha * 50), ("mu", -1.0), ("P", ev.P * np.nan)]
    for name, value in bad:
        a = dict(zip(("P", "alpha", "t", "s", "tau", "lam", "mu"), args, strict=True))
        a[name] = value
        ok, ell, _, why = check_shifted(*a.values(), k=K, l=L, eps=ev.eps, **prem)
        assert not ok and why and ell == math.inf, name
    # a larger premise than the evidence was made for is refused
    ok, _, _, why = check_shifted(*args, k=K, l=L, eps=ev.eps, **{**prem, "gamma": 5.0})
    assert not ok and "negative definite" in why
    # the extents: the deviation's plus the equilibrium's share
    x = deviation_extents(ev, K, L, 6.75)
    assert x["x1"] == pytest.approx(x["x1_dev"] + abs(zeta(K, L, ev.eps)[0]) * 6.75, rel=1e-12)


def _worst_run(ev, prem, xi0, *, steps=4000, joints=1, rng=None):
    """RK4 on the deviation loop with the worst admissible inputs at every step: d1 along sign(b^T P xi) at the
    premise's bound (or, for five joints, along P-weighted directions with a matrix gain error), d2 of norm sigma
    against the V decrease, rho at the vertex that increases V. Returns max V / ell."""
    P, eps = ev.P, ev.eps
    z, kap = zeta(K, L, eps), command_row(K, eps)
    A = {r: closed_loop(K, L, r, eps) for r in RHO}
    n = joints
    Delta = None
    if n > 1:
        X = rng.normal(size=(n, n))
        Delta = prem["gamma"] / RHO[1] * X / np.linalg.norm(X, 2)  # ||rho Delta|| <= gamma

    def f(x):
        X = x.reshape(4, n)  # rows: x1, x2, e1, e2 (each a joint vector)
        grad = P @ X  # dV/dx / 2, per coordinate row
        gb, gz = B_DELTA @ grad, z @ grad  # (n,): b^T P X and zeta^T P X
        u = kap @ X
        # rho: the vertex with the larger V' (the loop is affine in it)
        best = None
        for r in RHO:
            dx = A[r] @ X
            if Delta is not None:
                dx = dx + np.outer(B_DELTA, r * (Delta @ u))  # the gain's error enters through b
            vdot = float(np.sum(grad * dx))
            if best is None or vdot > best[0]:
                best = (vdot, dx)
        dx = best[1]
        bound = prem["c_x"] * np.linalg.norm(X[1]) + prem["c_e"] * np.linalg.norm(X[3]) + prem["v_r"]
        if Delta is None:
            bound += prem["gamma"] * np.linalg.norm(u)
        nb, nz = np.linalg.norm(gb), np.linalg.norm(gz)
        d1 = bound * gb / nb if nb > 0 else np.zeros(n)
        d2 = -prem["sigma"] * gz / nz if nz > 0 else np.zeros(n)
        return (dx + np.outer(B_DELTA, d1) - np.outer(z, d2)).ravel()

    slow = min(-np.linalg.eigvals(a).real.max() for a in A.values())
    dt = 5.0 / slow / steps
    x, top = xi0.ravel().copy(), 0.0
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X = x.reshape(4, n)
        top = max(top, float(np.sum(X * (P @ X))) / ev.ell)
    return top


def test_the_deviations_set_is_invariant_under_the_worst_admissible_inputs():
    """From the boundary of {V <= ell}, the loop driven by the worst inputs the premise admits stays inside (up to
    the integrator's error), for one joint and for five joints with a non-symmetric gain error of norm gamma."""
    ev, prem = _evidence()
    rng = np.random.default_rng(11)
    w, U = np.linalg.eigh(ev.P)
    for _ in range(4):
        d = rng.normal(size=4)
        xi0 = d * math.sqrt(ev.ell / float(d @ ev.P @ d))
        assert _worst_run(ev, prem, xi0) <= 1.0 + 1e-3
    for _ in range(2):
        D = rng.normal(size=(4, 5))
        D *= math.sqrt(ev.ell / float(np.sum(D * (ev.P @ D))))
        assert _worst_run(ev, prem, D, joints=5, rng=rng, steps=2000) <= 1.0 + 1e-3
    # and a set smaller than ell is left: the bound is not vacuous (the worst inputs push V up to near ell)
    small = U[:, 0] * math.sqrt(0.01 * ev.ell / w[0])
    assert _worst_run(ev, prem, small) >= 0.05


# A design of the clinical conditions whose decay and tight LMIs verify on its one-eps path (fast observer): the
# guarantee then carries the moving equilibrium's route (conftest.PROBE, certified once per run).


@pytest.fixture(scope="module")
def fast_cert(probe_certificate):
    return probe_certificate


def test_the_guarantee_carries_the_moving_equilibriums_route(fast_cert):
    """Its numbers recomputed from the certificate's own evidence and terms: the ultimate x1 bound (the deviation's
    extent plus |zeta_1| S), the chain's level from the initial set and one step of rho, and the joint-by-joint
    torque bound (holding torque over rho_min plus the deviation's)."""
    _, doc = fast_cert
    g = doc["guarantee"]
    sh, terms = g["shifted"], doc["premises"]["evidence"]["terms"]
    region, pset = doc["premises"]["region"], doc["premises"]["plant_set"]
    k, l = (doc["gains"]["k1"], doc["gains"]["k2"]), (doc["gains"]["l1"], doc["gains"]["l2"])
    (en,) = sh["entries"]
    ev = en["evidence"]
    P, eps, ell = np.array(ev["P"]), ev["eps"], ev["ell"]
    z = zeta(k, l, eps)
    Pi = np.linalg.inv(P)
    x1 = math.sqrt(ell * Pi[0, 0]) + abs(z[0]) * sh["S"]
    assert en["x1"] == pytest.approx(x1, rel=1e-9)
    assert g["entries"][0]["x1_bound_shifted"] == pytest.approx(x1, rel=1e-12)
    assert g["x1_bound"] <= x1 * (1 + 1e-12)
    init = np.array([region["initial_x1"], region["initial_x2"], 0.0, region["initial_e2"]])
    root = math.sqrt(float(init @ np.abs(P) @ init)) + math.sqrt(float(z @ P @ z)) * sh["S"]
    kick = math.sqrt(float(z @ P @ z)) * (1 / pset["rho_min"] - 1 / pset["rho_max"]) * sh["hop"]
    L = (math.sqrt(max(root**2, ell)) + pset["rho_steps"] * kick) ** 2
    assert en["level_reached"] == pytest.approx(L, rel=1e-9)
    kap = command_row(k, eps)
    u_dev = math.sqrt(L * float(kap @ Pi @ kap))
    assert sh["envelope"]["u_dev"] == pytest.approx(u_dev, rel=1e-9)
    c = np.array([0.0, 1.0, 0.0, -1.0])
    r = math.sqrt(L * float(c @ Pi @ c)) + abs(z[3]) * sh["S"]
    for i, t in enumerate(sh["torque"], start=1):
        hand = (terms[f"holding_{i}"] / pset["rho_min"] + terms[f"Mh_row_{i}"] * u_dev
                + terms[f"Hh_{i}"] * r * (2 * region["qd_max"] + r))  # fmt: skip
        assert t == pytest.approx(hand, rel=1e-9)
    routes = [g["torque_envelope_norm"], sh["torque"]] + ([g["peak"]["torque"]] if "torque" in g["peak"] else [])
    assert g["torque_envelope"] == pytest.approx(np.minimum.reduce(routes), rel=1e-12)  # every route's: the least
    assert any(x.startswith("about the moving equilibrium") for x in g["reasons"])


def test_verify_rechecks_the_routes_evidence_and_refuses_a_tampered_one(fast_cert, tmp_path):
    import copy
    import json

    path, doc = fast_cert
    r = _cli("verify", str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    bad = copy.deepcopy(doc)
    P = np.array(bad["guarantee"]["shifted"]["entries"][0]["evidence"]["P"])
    bad["guarantee"]["shifted"]["entries"][0]["evidence"]["P"] = (P * np.diag([1, 1, 1, 0.25])).tolist()
    p = tmp_path / "t.json"
    p.write_text(json.dumps(bad))
    r = _cli("verify", str(p))
    assert r.returncode == 1 and "guarantee" in r.stdout, r.stdout + r.stderr
    gone = copy.deepcopy(doc)  # without its evidence verify runs no solver: the route is missing, and it says so
    del gone["guarantee"]["shifted"]
    p.write_text(json.dumps(gone))
    r = _cli("verify", str(p))
    assert r.returncode == 1 and "guarantee" in r.stdout, r.stdout + r.stderr
