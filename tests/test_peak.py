"""The peak route (issue 42): the loop about its moving equilibrium bounded in time by L1 norms.

Checked: the kernels' bounds against a second algorithm (the loop's impulse responses integrated by an adaptive
ODE solver at tight tolerances: each bound lies above the integral and within 2 % of it, or of 1e-4 of its output's largest, on the outputs the route's claims use), also at rho between
the grid's points (the widening); and the whole route against simulations of a one-joint loop with a known
equilibrium torque, rho stepping once, the worst admissible deltas (at the premise's bound, switching sign with the
command, constant, and in the fault's direction) from the initial set's corners: the state, the command, the
computed torque (the law's own tau = tau^ - Mh u) and the ultimate x1 stay inside the route's bounds.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from exo_design.design.kernels import OUTPUTS, _at, kernel_bounds
from exo_design.design.lmi.problem import B_DELTA, closed_loop, command_row
from exo_design.design.lmi.shifted import zeta
from exo_design.design.peak import peak_route

# the probe of issue 42 (controller poles -5, -8, observer poles -30, -40) at eps = 0.06
K, L, EPS = (-40.0, -13.0), (-70.0, -1200.0), 0.06


def _rows(eps: float) -> np.ndarray:
    """u, x1, x2, e1, e2, x2 - e2 (the route's outputs, built here on their own)."""
    e, kap = np.eye(4), command_row(K, eps)
    return np.array([kap, e[0], e[1], e[2], e[3], e[1] - e[3]])


def _reference(rho: float, v: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """L1 and sup of c e^{A t} v per output by an adaptive ODE solver (dense output on a fine grid)."""
    A = closed_loop(K, L, rho, EPS)
    sol = solve_ivp(lambda t, x: A @ x, (0.0, T), v, method="DOP853", rtol=1e-11, atol=1e-14, dense_output=True)
    t = np.linspace(0.0, T, 120_001)
    y = _rows(EPS) @ sol.sol(t)
    return np.trapezoid(np.abs(y), t, axis=1), np.abs(y).max(axis=1)


@pytest.mark.parametrize("rho", [0.6, 1.2])
def test_the_kernel_bounds_lie_just_above_the_responses(rho):
    s = _at(K, L, EPS, rho, 0.0, (1.0, 1.0, 0.3))
    T = 0.6  # the slowest mode at rho = 0.6 decays like e^{-48 t}: beyond 0.6 s nothing is left
    cols = {0: B_DELTA, 1: zeta(K, L, EPS), 2: np.eye(4)[0], 5: np.eye(4)[3]}
    ref = {col: _reference(rho, v, T) for col, v in cols.items()}
    # the slack allowed: 2 % of the response, or 1e-4 of the row's largest response (an output's kernels span decades)
    scale_l1 = np.max([r[0] for r in ref.values()], axis=0)
    scale_sup = np.max([r[1] for r in ref.values()], axis=0)
    used = [OUTPUTS.index(x) for x in ("u", "x1", "x2", "e2", "x2_hat")]  # the outputs the route's claims use
    for col, (l1, sup) in ref.items():
        assert np.all(s["L1"][:, col] >= l1 * (1 - 1e-6)), (OUTPUTS, s["L1"][:, col], l1)
        assert np.all(s["SUP"][:, col] >= sup * (1 - 1e-9))
        assert np.all(s["L1"][used, col] <= (l1 * 1.02 + 1e-4 * scale_l1)[used]), (s["L1"][:, col], l1)
        assert np.all(s["SUP"][used, col] <= (sup * 1.02 + 1e-4 * scale_sup)[used])
    # psi = -kappa . eta: starts at 1; its signed extremes bracket the response's
    A = closed_loop(K, L, rho, EPS)
    t = np.linspace(0.0, T, 200_001)
    psi = -np.array([command_row(K, EPS) @ expm(A * x) @ zeta(K, L, EPS) for x in t[::50]])
    assert -s["LO"][0, 1] >= psi.max() - 1e-9 and -s["HI"][0, 1] <= psi.min() + 1e-9
    assert psi[0] == pytest.approx(1.0, rel=1e-12)


def test_the_widened_bounds_hold_between_the_grids_rho():
    """A cell's bounds hold at every rho inside it (here its ends and a quarter), not only at its centre."""
    cells = kernel_bounds(K, L, EPS, 0.6, 1.2, 0.0, pulse=(1.0, 1.0, 0.3), cells=4)
    for a, b, s in (cells[0], cells[-1]):  # the least damped cell and the stiffest
        for rho in (a, a + 0.25 * (b - a), b):
            for col, v in ((0, B_DELTA), (1, zeta(K, L, EPS))):
                l1, sup = _reference(rho, v, 0.6)
                assert np.all(s["L1"][:, col] >= l1 * (1 - 1e-6))
                assert np.all(s["SUP"][:, col] >= sup * (1 - 1e-9))


# --- the route against a one-joint loop -------------------------------------------------------------------------


SHIFT = {"c_x": 0.8, "c_e": 0.5, "gamma": 0.15, "v_r": 0.02, "sigma": 0.0}
TAU_FF0, TAU_HAT, MH = 3.0, 2.6, 0.9  # N m, N m, kg m^2: the equilibrium torque, the controller's, the inertia
RHO_MIN, RHO_MAX = 0.6, 1.2


def _s(rho: float) -> float:
    """The equilibrium's command: Mh s = tau_ff0 / rho - tau_ff0^."""
    return (TAU_FF0 / rho - TAU_HAT) / MH


@pytest.fixture(scope="module")
def route():
    S = max(abs(_s(RHO_MIN)), abs(_s(RHO_MAX)))
    shift = {**SHIFT, "S": S, "hop": TAU_FF0 / MH}
    region = SimpleNamespace(initial_x1=2e-4, initial_x2=0.0, initial_e2=0.0, torque_max=(50.0,), qd_max=0.0,
                             qdd_max=0.0)  # fmt: skip
    terms = {"holding_1": TAU_FF0, "Mh_row_1": MH, "Hh_1": 0.0, "Gh_1": TAU_HAT}
    r = peak_route(k=K, l=L, path=[EPS], shift=shift, rho_min=RHO_MIN, rho_max=RHO_MAX, rho_steps=1,
                   step_after=0.3, region=region, terms=terms)  # fmt: skip
    assert r["envelope"] is not None, r["reasons"]
    return r


def _simulate(rho_a: float, rho_b: float, t0: float, x1_0: float, mode: str, rng, T: float = 0.9,
              dt: float = 5e-5, noise: float = 0.0) -> dict[str, np.ndarray]:  # fmt: skip
    """The one-joint loop xi' = A(rho) xi + b (rho s + d1) + v_n n, from (x1_0, 0, 0, 0), rho stepping at t0, with
    d1 = 0.995 times the premise's bound c_x |x2| + c_e |e2| + gamma_rho |u~| + v_r and a sign by ``mode``, and the
    measurement's error n = +-0.995 ``noise`` switching at random (a few to a few tens of samples)."""
    kap = command_row(K, EPS)
    v_n = np.array([0.0, 0.0, -L[0] / EPS, -L[1] / EPS**2])  # y = x1 - n enters the observer
    n_sign, n_flip = 1.0, 0.0
    out = {k: [] for k in ("t", "x1", "x2", "e2", "u_dev", "tau")}
    xi = np.array([x1_0, 0.0, 0.0, 0.0])
    steps = round(T / dt)
    maps = {}
    for rho in (rho_a, rho_b):
        A = closed_loop(K, L, rho, EPS)
        Phi = expm(A * dt)
        G = np.linalg.solve(A, (Phi - np.eye(4)) @ B_DELTA)  # int_0^dt e^{A s} ds b
        maps[rho] = (Phi, G, np.linalg.solve(A, (Phi - np.eye(4)) @ v_n))
    sign, next_flip = 1.0, 0.0
    for i in range(steps):
        t = i * dt
        rho = rho_a if t < t0 else rho_b
        s = _s(rho)
        u = float(kap @ xi)
        u_dev = u + s
        g = SHIFT["gamma"] * rho / RHO_MAX
        bound = SHIFT["c_x"] * abs(xi[1]) + SHIFT["c_e"] * abs(xi[3]) + g * abs(u_dev) + SHIFT["v_r"]
        if mode == "against":  # push the command's deviation up
            sign = 1.0 if u_dev >= 0 else -1.0
        elif mode == "switching" and t >= next_flip:
            sign, next_flip = -sign, t + rng.uniform(0.002, 0.05)
        elif mode == "fault":  # along the fault's direction: the sign of the equilibrium's move
            sign = 1.0 if _s(rho_b) - _s(rho_a) >= 0 else -1.0
        d1 = 0.995 * bound * sign
        out["t"].append(t)
        out["x1"].append(xi[0])
        out["x2"].append(xi[1])
        out["e2"].append(xi[3])
        out["u_dev"].append(u_dev)
        out["tau"].append(TAU_HAT - MH * u)  # the law's torque (Hh = 0 here), the equilibrium's: tau_ff0 / rho
        Phi, G, Gn = maps[rho]
        if t >= n_flip:
            n_sign, n_flip = -n_sign, t + dt * rng.integers(2, 40)
        xi = Phi @ xi + G * (rho * s + d1) + Gn * (0.995 * noise * n_sign)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("rho_a, rho_b", [(1.2, 0.6), (0.6, 1.2), (1.0, 0.75), (0.6, 0.6)])
@pytest.mark.parametrize("mode", ["against", "switching", "fault"])
def test_the_route_holds_on_the_one_joint_loop_with_adversarial_deltas(route, rho_a, rho_b, mode, rng):
    env, (tau,) = route["envelope"], route["torque"]
    z = zeta(K, L, EPS)
    for x1_0 in (2e-4, -2e-4):
        r = _simulate(rho_a, rho_b, 0.3, x1_0, mode, rng)
        assert np.abs(r["x1"]).max() <= env["x1"]
        assert np.abs(r["x2"]).max() <= env["x2"]
        assert np.abs(r["e2"]).max() <= env["e2"]
        assert np.abs(r["u_dev"]).max() <= env["u_dev"]
        assert np.abs(r["tau"]).max() <= tau, (np.abs(r["tau"]).max(), tau)
        late = r["t"] >= 0.75  # the step's transient has decayed (the slowest mode like e^{-48 t})
        assert np.abs(r["x1"][late]).max() <= route["x1"] * (1 + 1e-3)
    assert math.isfinite(float(z[0]))


def test_the_route_with_the_measurements_error_holds_on_the_one_joint_loop(rng):
    """With the position measurement's error at its bound (any sign at any sample) the measured route's bounds hold,
    and they are wider than the exact measurements' (the high-gain observer amplifies it)."""
    S = max(abs(_s(RHO_MIN)), abs(_s(RHO_MAX)))
    shift = {**SHIFT, "S": S, "hop": TAU_FF0 / MH}
    region = SimpleNamespace(initial_x1=2e-4, initial_x2=0.0, initial_e2=0.0, torque_max=(50.0,), qd_max=0.0,
                             qdd_max=0.0)  # fmt: skip
    terms = {"holding_1": TAU_FF0, "Mh_row_1": MH, "Hh_1": 0.0, "Gh_1": TAU_HAT}
    kw = dict(k=K, l=L, path=[EPS], shift=shift, rho_min=RHO_MIN, rho_max=RHO_MAX, rho_steps=1, step_after=0.3,
              region=region, terms=terms)  # fmt: skip
    exact, measured = peak_route(**kw), peak_route(**kw, noise=1e-5)
    assert measured["torque"][0] > exact["torque"][0] and measured["x1"] > exact["x1"]
    env = measured["envelope"]
    for rho_a, rho_b, mode in ((1.2, 0.6, "against"), (0.6, 1.2, "switching"), (0.9, 0.9, "fault")):
        r = _simulate(rho_a, rho_b, 0.3, 2e-4, mode, rng, noise=1e-5)
        assert np.abs(r["x1"]).max() <= env["x1"] and np.abs(r["x2"]).max() <= env["x2"]
        assert np.abs(r["u_dev"]).max() <= env["u_dev"] and np.abs(r["tau"]).max() <= measured["torque"][0]
        assert np.abs(r["x1"][r["t"] >= 0.75]).max() <= measured["x1"]
    assert any("measurement's error" in x for x in measured["reasons"])
    assert any("exact measurements" in x for x in exact["reasons"])


def test_the_route_is_not_vacuous(route, rng):
    """The bounds are within a small factor of what the worst simulated inputs reach."""
    r = _simulate(1.2, 0.6, 0.3, 2e-4, "against", rng)
    assert np.abs(r["tau"]).max() >= 0.5 * route["torque"][0]
    assert np.abs(r["u_dev"]).max() >= 0.4 * route["envelope"]["u_dev"]
    # the ultimate bound is what a constant delta at the premise's bound reaches, to a few percent
    assert np.abs(r["x1"][r["t"] >= 0.75]).max() >= 0.95 * route["x1"]


def test_the_route_says_when_it_does_not_apply(route):
    region = SimpleNamespace(initial_x1=0.0, initial_x2=0.0, initial_e2=0.0, torque_max=None, qd_max=0.0, qdd_max=0.0)
    shift = {**SHIFT, "S": 1.0, "hop": 1.0}
    r = peak_route(k=K, l=L, path=[EPS, EPS / 2], shift=shift, rho_min=RHO_MIN, rho_max=RHO_MAX, rho_steps=1,
                   step_after=0.0, region=region, terms=None)  # fmt: skip
    assert r["envelope"] is None and "path of one eps" in r["reasons"][0]
    r = peak_route(k=K, l=L, path=[EPS], shift=shift, rho_min=RHO_MIN, rho_max=RHO_MAX, rho_steps=2,
                   step_after=0.0, region=region, terms=None)  # fmt: skip
    assert r["envelope"] is None and "at most once" in r["reasons"][0]
    big = {**shift, "gamma": 5.0}  # the gain's share alone closes no small gain (one rho: a single cell)
    r = peak_route(k=K, l=L, path=[EPS], shift=big, rho_min=1.0, rho_max=1.0, rho_steps=1, step_after=0.0,
                   region=region, terms=None)  # fmt: skip
    assert r["envelope"] is None and "small gain" in r["reasons"][0]


# --- the route joint by joint, against a two-joint loop -----------------------------------------------------------

# joint 1 carries a holding torque, joint 2 a small one; Mh couples them; each joint's residual has its own rates
MH2 = np.array([[0.9, 0.1], [0.1, 0.4]])
TAU0, THAT0 = np.array([3.0, 0.2]), np.array([2.6, 0.17])  # N m at the base of the equilibrium's swing
SWING, OMEGA = 0.3, 6.0  # tau_ff0(t) = TAU0 (1 + SWING sin(OMEGA t)), the controller's likewise
JOINTS = {"c_x": (0.75, 0.1), "c_e": (0.45, 0.05), "gamma": (0.12, 0.02)}
X0 = 2e-5  # rad: the initial set's radius (small, so that the joints' own inputs, not the start, set their bounds)


def _s2(rho: float) -> np.ndarray:
    """The equilibrium's command at the swing's base: Mh s0 = TAU0 / rho - THAT0."""
    return np.linalg.solve(MH2, TAU0 / rho - THAT0)


def _two_joint_shift(per_joint: bool) -> dict[str, float]:
    ends = [np.abs(_s2(r)) for r in (RHO_MIN, RHO_MAX)]
    top = np.maximum(*ends)
    hop = np.abs(np.linalg.solve(MH2, TAU0)) * (1 + SWING)
    sh = {**SHIFT, "S": (1 + SWING) * max(float(np.linalg.norm(e)) for e in ends), "hop": float(np.linalg.norm(hop)),
          "sigma": SWING * OMEGA * max(float(np.linalg.norm(e)) for e in ends)}  # fmt: skip
    for j in range(2):
        sh[f"S_joint_{j + 1}"], sh[f"sigma_joint_{j + 1}"] = (1 + SWING) * top[j], SWING * OMEGA * top[j]
        sh[f"hop_joint_{j + 1}"] = float(hop[j])
        if per_joint:
            for key, vals in JOINTS.items():
                sh[f"{key}_joint_{j + 1}"] = vals[j]
    return sh


def _route2(box=None):
    region = SimpleNamespace(initial_x1=X0, initial_x2=0.0, initial_e2=0.0, torque_max=(50.0, 50.0), qd_max=0.0,
                             qdd_max=0.0, initial_x1_joint=box)  # fmt: skip
    terms = {}
    for i in range(2):
        terms.update({f"holding_{i + 1}": (1 + SWING) * TAU0[i], f"Gh_{i + 1}": (1 + SWING) * THAT0[i],
                      f"Hh_{i + 1}": 0.0, f"Mh_row_{i + 1}": float(np.linalg.norm(MH2[i]))})  # fmt: skip
        terms.update({f"Mh_abs_{i + 1}_{j + 1}": abs(float(MH2[i, j])) for j in range(2)})
    kw = dict(k=K, l=L, path=[EPS], rho_min=RHO_MIN, rho_max=RHO_MAX, rho_steps=1, step_after=0.3, region=region,
              terms=terms)  # fmt: skip
    whole, joints = peak_route(shift=_two_joint_shift(False), **kw), peak_route(shift=_two_joint_shift(True), **kw)
    assert whole["envelope"] is not None and joints["envelope"] is not None, joints["reasons"]
    assert "joints" not in whole["section"] and "joints" in joints["section"]
    return whole, joints


@pytest.fixture(scope="module")
def route2():
    return _route2()


def _simulate2(rho_a: float, rho_b: float, t0: float, x1_0: np.ndarray, mode: str, rng, T: float = 0.9,
               dt: float = 5e-5) -> dict[str, np.ndarray]:  # fmt: skip
    """The two-joint loop (A kron I_2) with the equilibrium swinging, rho stepping at t0 and each joint's d1 at
    0.995 of its own premise c_x,j ||x2|| + c_e,j ||e2|| + gamma_j rho / rho_max ||u~|| + v_r (the norms over both
    joints), its sign by ``mode``; the law's torque tau = tau^(t) - Mh u."""
    kap = command_row(K, EPS)
    cxj, cej, gj = (np.array(JOINTS[k]) for k in ("c_x", "c_e", "gamma"))
    xi = np.zeros((4, 2))
    xi[0] = x1_0
    maps = {}
    for rho in (rho_a, rho_b):
        A = closed_loop(K, L, rho, EPS)
        Phi = expm(A * dt)
        maps[rho] = (Phi, np.linalg.solve(A, (Phi - np.eye(4)) @ B_DELTA))
    out = {k: [] for k in ("t", "x1", "x2", "e2", "u_dev", "tau")}
    sign, flip = np.ones(2), np.zeros(2)
    for i in range(round(T / dt)):
        t = i * dt
        rho = rho_a if t < t0 else rho_b
        swing = 1.0 + SWING * math.sin(OMEGA * t)
        s = swing * _s2(rho)
        u = kap @ xi
        u_dev = u + s
        norms = np.linalg.norm(xi[1]), np.linalg.norm(xi[3]), np.linalg.norm(u_dev)
        bound = cxj * norms[0] + cej * norms[1] + gj * rho / RHO_MAX * norms[2] + SHIFT["v_r"]
        if mode == "against":
            sign = np.where(u_dev >= 0, 1.0, -1.0)
        elif mode == "switching":
            due = t >= flip
            sign = np.where(due, -sign, sign)
            flip = np.where(due, t + rng.uniform(0.002, 0.05, 2), flip)
        else:  # the fault's direction, joint by joint
            sign = np.where(_s2(rho_b) - _s2(rho_a) >= 0, 1.0, -1.0)
        for key, val in (("t", t), ("x1", xi[0].copy()), ("x2", xi[1].copy()), ("e2", xi[3].copy()),
                         ("u_dev", u_dev), ("tau", swing * THAT0 - MH2 @ u)):  # fmt: skip
            out[key].append(val)
        Phi, G = maps[rho]
        xi = Phi @ xi + np.outer(G, rho * s + 0.995 * bound * sign)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("rho_a, rho_b, mode", [(1.2, 0.6, "against"), (0.6, 1.2, "switching"),
                                                (1.0, 0.75, "fault"), (1.2, 0.6, "switching")])  # fmt: skip
def test_the_route_joint_by_joint_holds_on_a_two_joint_loop(route2, rho_a, rho_b, mode, rng):
    """Each joint's extents, its ultimate x1 and each joint's torque hold against the worst admissible inputs from
    the initial set's corners (one joint displaced, or both)."""
    _, r2 = route2
    J, torque = r2["section"]["joints"], r2["torque"]
    for x1_0 in (np.array([X0, 0.0]), np.array([0.0, -X0]), np.array([1.0, -1.0]) * X0 / math.sqrt(2)):
        r = _simulate2(rho_a, rho_b, 0.3, x1_0, mode, rng)
        for key in ("x1", "x2", "e2", "u_dev"):
            assert np.all(np.abs(r[key]).max(axis=0) <= np.array(J[key])), (key, np.abs(r[key]).max(axis=0), J[key])
        assert np.all(np.abs(r["tau"]).max(axis=0) <= np.array(torque)), (np.abs(r["tau"]).max(axis=0), torque)
        late = r["t"] >= 0.75
        assert np.all(np.abs(r["x1"][late]).max(axis=0) <= np.array(J["x1_ultimate"]) * (1 + 1e-3))


def test_the_joints_bounds_are_tighter_than_the_wholes_and_not_vacuous(route2, rng):
    """Joint by joint, no bound is looser than the whole's; the light joint's torque bound is well below what the
    whole route charges it (its neighbour's command no longer lands on it through ||Mh_2,:||), and the simulated
    worst reaches a fair share of it."""
    whole, r2 = route2
    J = r2["section"]["joints"]
    assert all(a <= b * (1 + 1e-12) for a, b in zip(r2["torque"], whole["torque"], strict=True))
    for key in ("x1", "x2", "e2", "u_dev"):
        assert max(J[key]) <= whole["envelope"][key] * (1 + 1e-12)
    assert J["u_after"][1] <= 0.5 * whole["section"]["p_after"]["u"], (J, whole["section"]["p_after"])
    assert r2["torque"][1] <= 0.9 * whole["torque"][1], (r2["torque"], whole["torque"])
    r = _simulate2(1.2, 0.6, 0.3, np.array([0.0, X0]), "against", rng)
    assert np.abs(r["tau"][:, 1]).max() >= 0.3 * r2["torque"][1]
    assert np.abs(r["u_dev"][:, 1]).max() >= 0.3 * J["u_dev"][1]


def test_the_initial_sets_per_joint_box_bounds_each_joints_start(route2, rng):
    """``initial_x1_joint``: with joint 2's start within a quarter of the norm's bound, joint 2's bounds before the
    step shrink (the whole's and joint 1's stay), and they hold from the corners of the ball cut by the box."""
    _, plain = route2
    _, boxed = _route2(box=(X0, X0 / 4))
    J, J0 = boxed["section"]["joints"], plain["section"]["joints"]
    assert J["u_before"][1] < 0.8 * J0["u_before"][1] and J["x1"][1] < J0["x1"][1], (J, J0)
    assert J["u_before"][0] == pytest.approx(J0["u_before"][0], rel=1e-12)
    assert boxed["envelope"] == plain["envelope"]
    for x1_0 in (np.array([X0 * math.sqrt(15 / 16), X0 / 4]), np.array([0.0, -X0 / 4]), np.array([-X0, 0.0])):
        r = _simulate2(1.2, 0.6, 0.3, x1_0, "against", rng)
        for key in ("x1", "x2", "e2", "u_dev"):
            assert np.all(np.abs(r[key]).max(axis=0) <= np.array(J[key])), (key, np.abs(r[key]).max(axis=0), J[key])
        assert np.all(np.abs(r["tau"]).max(axis=0) <= np.array(boxed["torque"]))


# --- the route in the certificate ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def probe_cert(probe_certificate):
    """conftest.PROBE's certificate (built once per run, shared with tests/test_shifted.py)."""
    return probe_certificate


def test_the_guarantee_keeps_the_smallest_of_the_routes_bounds(probe_cert):
    """The state lies in every route's set: each extent, the ultimate x1 bound and each joint's torque are the
    smallest of the routes' (the peak route's recomputed here from its own section's numbers)."""
    _, doc = probe_cert
    g = doc["guarantee"]
    pk, (en,) = g["peak"], g["entries"]
    assert doc["premises"]["plant_set"]["step_after"] == 4.0 and pk["step_after"] == 4.0
    assert en["x1_bound_peak"] == pk["x1_ultimate"]
    routes = [en["x1_bound_shifted"], en["ultimate"]["x1"], pk["x1_ultimate"]]
    if "tight" in en:
        routes.append(en["tight"]["ultimate"]["x1"])
    assert en["x1_bound"] == pytest.approx(min(routes), rel=1e-12)
    for key in ("x1", "x2", "e2", "u"):
        assert g["envelope"][key] <= g["envelope_peak"][key] * (1 + 1e-12)
        assert g["envelope"][key] <= g["envelope_shifted"][key] * (1 + 1e-12)
    best = np.minimum.reduce([g["torque_envelope_norm"], g["shifted"]["torque"], pk["torque"]])
    assert g["torque_envelope"] == pytest.approx(best, rel=1e-12)
    # the torque from the section's own numbers (module docstring of exo_design.design.peak)
    terms, region = doc["premises"]["evidence"]["terms"], doc["premises"]["region"]
    lo, hi = pk["psi"]
    rmin, rmax = doc["premises"]["plant_set"]["rho_min"], doc["premises"]["plant_set"]["rho_max"]
    J = pk["joints"]
    n = len(pk["torque"])
    for i, t in enumerate(pk["torque"], start=1):
        hold, row, hh = terms[f"holding_{i}"], terms[f"Mh_row_{i}"], terms[f"Hh_{i}"]
        ff = row * region["qdd_max"] + hh * region["qd_max"] ** 2 + terms[f"Gh_{i}"]
        # the rest's command: the whole's bound through the row's norm, or each joint's through the row's entries
        cmd = [min(row * pk[f"p_{when}"]["u"], sum(terms[f"Mh_abs_{i}_{j}"] * J[f"u_{when}"][j - 1]
                                                  for j in range(1, n + 1))) for when in ("before", "after")]
        before = max(abs(1 - p) * hold / rmin + abs(p) * ff for p in (lo, hi)) + cmd[0]
        after = hold * (1 / rmin + pk["over"] * (1 / rmin - 1 / rmax)) + cmd[1]
        assert t >= max(before, after) * (1 - 1e-12)  # the estimated rates' Coriolis term on top
        r = pk["envelope"]["x2_hat"]
        assert t <= max(before, after) + hh * r * (2 * region["qd_max"] + r) * (1 + 1e-9)


def test_verify_recomputes_the_peak_route_and_refuses_a_tampered_one(probe_cert, tmp_path):
    import copy
    import json

    from conftest import cli_here

    path, doc = probe_cert
    r = cli_here("verify", str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    bad = copy.deepcopy(doc)  # three numbers tampered at once: verify names each
    places = (("peak", "torque", 1), ("peak", "envelope", "u_dev"), ("peak", "psi", 0))
    for where in places:
        node = bad["guarantee"]
        for key in where[:-1]:
            node = node[key]
        node[where[-1]] *= 0.5
    p = tmp_path / "t.json"
    p.write_text(json.dumps(bad))
    r = cli_here("verify", str(p))
    assert r.returncode == 1, r.stdout + r.stderr
    for where in places:
        name = "guarantee." + ".".join(str(x) for x in where[:-1]) + (f"[{where[-1]}]" if isinstance(where[-1], int)
                                                                       else f".{where[-1]}")  # fmt: skip
        assert name in r.stdout, (name, r.stdout)


def test_a_measurement_error_in_the_premises_gives_the_measured_loops_claims_beside(tmp_path):
    """``[premises] measurement_max``: the guarantee keeps the exact measurements' least of the routes and states the
    measured loop's bounds (the peak route with the error at its bound) in one more line; verify recomputes both."""
    import json

    from conftest import PROBE, cli_here

    out = tmp_path / "m.json"
    r = cli_here("certify", "clinical-tuned", *[x for s in (*PROBE, "premises.measurement_max=4.794e-5")
                                                for x in ("--set", s)], "--json", str(out))  # fmt: skip
    assert r.returncode == 1, r.stdout + r.stderr
    g = json.loads(out.read_text())["guarantee"]
    m = g["peak"]["measured"]
    assert all(a > b for a, b in zip(m["torque"], g["peak"]["torque"], strict=True))
    assert m["x1_ultimate"] > g["peak"]["x1_ultimate"]
    assert any(x.startswith("with the position measurement's error at its bound") for x in g["reasons"])
    assert cli_here("verify", str(out)).returncode == 0


def test_the_joints_bounds_hold_on_the_plant(probe_cert):
    """The probe on the clinical reach (the full form's plant at its nominal constants, the continuous loop with
    exact measurements, the route's own model), started from the initial set's per-joint corner on joint 1 and
    with rho stepping to 0.6 at 5 s (after step_after): each joint's x1, x2 and torque stay inside the peak route's
    per-joint bounds, and, once the start's transient has gone, x1_j inside its ultimate bound (measured: joint 2's
    ultimate within 1.6x, its torque 91 N m against 237)."""
    from conftest import PROBE

    from exo_design.design.spec import load_design
    from exo_design.sim import load_scenario, simulate

    _, doc = probe_cert
    pk = doc["guarantee"]["peak"]
    J = pk["joints"]
    corner = doc["premises"]["region"]["initial_x1_joint"][0]
    q0 = [0.0 - corner, 0.3, 0.6, 0.0, 0.0]  # x1_1(0) = q_d,1(0) - q_1(0) at the box's corner, the rest at rest
    sc = load_scenario("clinical", ['reference.start="fixed"', f"initial.q={q0}",
                                    'fault=[{time = 5.0, kind = "effectiveness", rho = 0.6}]'])  # fmt: skip
    r = simulate(scenario=sc, design=load_design("clinical-tuned", list(PROBE)))
    assert r.x1[0, 0] == pytest.approx(corner, rel=1e-9) and r.eps.min() == pytest.approx(0.06, rel=1e-9)
    for key, got in (("x1", r.x1), ("x2", r.x2)):
        assert np.all(np.abs(got).max(axis=0) <= np.array(J[key])), (key, np.abs(got).max(axis=0), J[key])
    peaks = np.abs(r.tau).max(axis=0)
    assert np.all(peaks <= np.array(pk["torque"])), (peaks, pk["torque"])
    assert peaks[1] >= 0.3 * pk["torque"][1]  # joint 2's holding torque over rho: the bound is not vacuous
    late = ((r.t > 1.0) & (r.t < 5.0)) | (r.t > 6.0)
    ult = np.abs(r.x1[late]).max(axis=0)
    assert np.all(ult <= np.array(J["x1_ultimate"])), (ult, J["x1_ultimate"])
    assert ult[1] >= 0.5 * J["x1_ultimate"][1]
