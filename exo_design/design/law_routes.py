"""What theory gives each baseline law (issue 43, item 2): the routes :mod:`.law_certificate` certifies by.

Computed torque with PD (Kelly, Santibanez and Loria, *Control of Robot Manipulators in Joint Space*, ch. 10) is
the paper's loop without the observer and the switching. With the rates v of its velocity source,
tau = Mh (qdd_d - u) + Ch(q, v) v + Gh and u = -(Kp x1 + Kv x2_hat), x2_hat = qd_d - v: the computed torque
the derived premises of :mod:`exo_design.design.premises` describe, with e2 = x2 - x2_hat the velocity source's
error. On their region, for every plant of their plant set,

    x2' = rho u + delta,        ||delta|| <= c (||x1|| + ||x2||) + v + gamma ||u||.

With u = -K x + Kv e2 (K x = Kp x1 + Kv x2, joint by joint), x2' = -rho K x + w with w = delta + rho Kv e2 and

    ||w|| <= c ||x1|| + c ||x2|| + gamma ||K x|| + b0,     b0 = v + (gamma + rho_max) max_j kv_j e2_max.

For r, s, t > 0, (a + b + g + b0)^2 <= (1 + r) [(1 + s) ((1 + t) a^2 + (1 + 1/t) b^2) + (1 + 1/s) g^2]
+ (1 + 1/r) b0^2, so ||w||^2 <= x^T Sigma x + (1 + 1/r) b0^2 with Sigma block diagonal, joint by joint:

    Sigma_j = (1 + r) [(1 + s) c^2 diag(1 + t, 1 + 1/t) + (1 + 1/s) gamma^2 k_j k_j^T],   k_j = (kp_j, kv_j).

The S-procedure (its multiplier normalised to 1): if for every joint j and both vertices rho_min, rho_max

    [[A_j(rho)^T P_j + P_j A_j(rho) + alpha P_j + Sigma_j,  P_j b],
     [b^T P_j,                                              -1   ]]  <= 0,     P_j > 0,

with A_j(rho) = [[0, 1], [-rho kp_j, -rho kv_j]] and b = (0, 1), then V = sum_j x_j^T P_j x_j obeys
V' <= -alpha V + (1 + 1/r) b0^2 for every rho(t) in the interval (A_j is affine in rho: the vertices cover the
segment, and one P for both covers a time-varying rho) and every admissible w. The joints meet only in
||w||^2 = sum_j w_j^2 and in x^T Sigma x, both sums over the joints, so the five 3 x 3 blocks are the whole LMI.
Hence V(t) <= V_max = max(V(0), V_inf), V_inf = (1 + 1/r) b0^2 / alpha, and

    ||x1(t)|| <= sqrt(V_max max_j (P_j^-1)_11),    ||x2(t)|| <= sqrt(V_max max_j (P_j^-1)_22),

with V(0) <= max_j (P_j)_11 initial_x1^2 (x2(0) = 0: the arm at rest on a reference that starts at rest).
The premises hold while the run stays in their region, so the bound is a certificate only when its extents
lie inside x1_max and x2_max; e2 <= e2_max (the velocity source's error), the q box, the reference's bounds
and no torque at a limit are premises of the run, measured on it by :func:`run_within_premises`.

The multipliers (alpha, r, s, t) are searched on a grid (cvxpy with Clarabel; each joint's block a small SDP
minimising (P_j^-1)_11); the best verified point is kept. A solver's "optimal" is never the verdict: each block
is rebuilt from the returned P_j and checked in float64 by its eigenvalues with the margin :data:`STRICTNESS`,
and :func:`verify_law_certificate` redoes that check from the certificate's numbers alone.

PD with gravity compensation and Slotine-Li: :func:`pd_gravity` and :func:`slotine_li` (their docstrings); sliding
mode's reaching condition and layer: :mod:`.law_sliding`. Each route gives its claims, its evidence and the premises
it rests on.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ComputationError

__all__ = ["ALPHA_POINTS", "R_GRID", "S_GRID", "T_GRID", "STRICTNESS", "NOT_COVERED", "Route", "computed_torque",
           "pd_gravity", "slotine_li", "gravity_error_bounds", "not_covered"]  # fmt: skip

#: a route's answer: its claims, its evidence and the premises it rests on (None where there are none)
Route = tuple[dict[str, dict[str, Any]], dict[str, Any] | None, dict[str, Any] | None]
#: the multipliers' grids (r splits the bias b0 off, s the gamma term, t the c terms; alpha is the decay rate, on a
#: log grid up to twice the slowest vertex's decay)
ALPHA_POINTS = 10
R_GRID: tuple[float, ...] = (0.25, 1.0, 4.0)
S_GRID: tuple[float, ...] = (1.0, 4.0, 16.0, 64.0, 256.0)
T_GRID: tuple[float, ...] = (0.1, 1.0, 10.0)
#: every float64 eigenvalue check needs this relative margin, on the Jacobi-scaled matrix (:func:`_definite`)
STRICTNESS = 1e-9
_SDP_PAD = 1e-7  # the normalised SDP asks this much strictness of every block, so that answers are not on the edge
NOT_COVERED = "not covered"


def _gains(law: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    return (np.broadcast_to(np.asarray(law.kp, dtype=float), (n,)).copy(),
            np.broadcast_to(np.asarray(law.kv, dtype=float), (n,)).copy())  # fmt: skip


def _loop(kp: float, kv: float, rho: float) -> np.ndarray:
    return np.array([[0.0, 1.0], [-rho * kp, -rho * kv]])


def _sigma(c: float, gamma: float, kp: float, kv: float, r: float, s: float, t: float) -> np.ndarray:
    k = np.array([kp, kv])
    return (1.0 + r) * ((1.0 + s) * c**2 * np.diag([1.0 + t, 1.0 + 1.0 / t]) + (1.0 + 1.0 / s) * gamma**2
                        * np.outer(k, k))  # fmt: skip


def _block(P: np.ndarray, A: np.ndarray, alpha: float, sig: np.ndarray) -> np.ndarray:
    b = np.array([[0.0], [1.0]])
    top = A.T @ P + P @ A + alpha * P + sig
    M = np.block([[top, P @ b], [b.T @ P, -np.ones((1, 1))]])
    return 0.5 * (M + M.T)


def _definite(M: np.ndarray, sign: float) -> float:
    """The relative margin by which ``sign * M`` is positive definite (<= 0: it is not), in float64.

    Checked on the Jacobi-scaled D M D, D = diag(|M_ii|^-1/2): a congruence (same inertia), whose rounding is a
    relative error of a few eps per entry, so that a margin above :data:`STRICTNESS` survives it and eigvalsh's
    own error whatever the scale of the gains.
    """
    M = sign * 0.5 * (M + M.T)
    if not np.all(np.isfinite(M)) or np.any(np.diag(M) <= 0):
        return -math.inf
    d = 1.0 / np.sqrt(np.diag(M))
    N = M * np.outer(d, d)
    ev = np.linalg.eigvalsh(N)
    return float(ev[0] / np.abs(ev).max())


def _checked(P: np.ndarray, kp: float, kv: float, alpha: float, sig: np.ndarray, rho: tuple[float, float]) -> float:
    """The smallest relative margin of joint j's float64 checks (P > 0, both vertex blocks < 0); <= 0: fails."""
    margins = [_definite(P, 1.0)]
    margins += [_definite(_block(P, _loop(kp, kv, r), alpha, sig), -1.0) for r in rho]
    return float(min(margins))


class _Joint:
    """Joint j's SDP, with the multipliers as parameters (one canonicalisation for the whole grid).

    Solved in normalised coordinates: with w0 = sqrt(kp), S = diag(w0, 1) and time in units of 1/w0, the block is
    congruent (up to the factor w0^2) to [[At^T Q + Q At + (alpha / w0) Q + St, Q b], [b^T Q, -1]] with
    At = [[0, 1], [-rho, -rho kv / w0]], St = S^-1 Sigma S^-1 / w0^2 and P = w0 S Q S: every entry of order one
    whatever the gains. The answer is checked in the original coordinates (:func:`_checked`).
    """

    def __init__(self, kp: float, kv: float, rho: tuple[float, float]) -> None:
        import cvxpy as cp

        self.w0 = math.sqrt(kp)
        self.S = np.diag([self.w0, 1.0])
        self.Q = cp.Variable((2, 2), symmetric=True)
        self.tau = cp.Variable()
        self.alpha = cp.Parameter(nonneg=True)
        self.sig = cp.Parameter((2, 2), symmetric=True)
        b = np.array([[0.0], [1.0]])
        e1 = np.array([[1.0], [0.0]])
        pad = _SDP_PAD * np.eye(3)
        cons = [self.Q >> _SDP_PAD * np.eye(2),
                cp.bmat([[self.Q, e1], [e1.T, cp.reshape(self.tau, (1, 1), order="C")]]) >> 0]  # fmt: skip
        for r in rho:
            At = np.array([[0.0, 1.0], [-r, -r * kv / self.w0]])
            top = At.T @ self.Q + self.Q @ At + self.alpha * self.Q + self.sig
            M = cp.bmat([[top, self.Q @ b], [b.T @ self.Q, -np.ones((1, 1))]])
            cons.append(0.5 * (M + M.T) << -pad)
        self.problem = cp.Problem(cp.Minimize(self.tau), cons)

    def solve(self, alpha: float, sig: np.ndarray) -> np.ndarray | None:
        """P_j in the original coordinates, or None when the solver gives nothing."""
        from .lmi.solver import solve_quietly

        Si = np.linalg.inv(self.S)
        self.alpha.value = alpha / self.w0
        self.sig.value = 0.5 * (Si @ sig @ Si + (Si @ sig @ Si).T) / self.w0**2
        solve_quietly(self.problem)
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.Q.value is None:
            return None
        return self.w0 * self.S @ np.array(self.Q.value, dtype=float) @ self.S


def _bounds(Ps: list[np.ndarray], alpha: float, r: float, b0: float, x1_0: float) -> dict[str, float]:
    inv = [np.linalg.inv(P) for P in Ps]
    v_inf = (1.0 + 1.0 / r) * b0**2 / alpha
    v0 = max(float(P[0, 0]) for P in Ps) * x1_0**2
    v_max = max(v0, v_inf)
    t11, t22 = max(float(m[0, 0]) for m in inv), max(float(m[1, 1]) for m in inv)
    return {"V_inf": v_inf, "V_0": v0, "x1_bound": math.sqrt(v_max * t11), "x1_ultimate": math.sqrt(v_inf * t11),
            "x2_bound": math.sqrt(v_max * t22)}  # fmt: skip


def _search(kp: np.ndarray, kv: np.ndarray, c: float, gamma: float, b0: float, rho: tuple[float, float],
            x1_0: float) -> dict[str, Any] | None:  # fmt: skip
    """The grid's best verified point (smallest x1_bound), or None when no point verifies."""
    slowest = min(min(-np.linalg.eigvals(_loop(p, d, r)).real) for p, d in zip(kp, kv, strict=True) for r in rho)
    alphas = np.geomspace(2.0 * slowest * 1e-3, 2.0 * slowest * 0.95, ALPHA_POINTS)
    joints = [_Joint(float(p), float(d), rho) for p, d in zip(kp, kv, strict=True)]
    best: dict[str, Any] | None = None
    for alpha, r, s, t in itertools.product(alphas, R_GRID, S_GRID, T_GRID):
        Ps, margin = [], math.inf
        for j, J in enumerate(joints):
            sig = _sigma(c, gamma, float(kp[j]), float(kv[j]), r, s, t)
            P = J.solve(float(alpha), sig)
            m = -math.inf if P is None else _checked(P, float(kp[j]), float(kv[j]), float(alpha), sig, rho)
            if m <= STRICTNESS:
                break
            Ps.append(P)
            margin = min(margin, m)
        else:
            bd = _bounds(Ps, float(alpha), r, b0, x1_0)
            if best is None or bd["x1_bound"] < best["bounds"]["x1_bound"]:
                best = {"alpha": float(alpha), "r": r, "s": s, "t": t, "P": [P.tolist() for P in Ps],
                        "margin": margin, "bounds": bd}  # fmt: skip
    return best


def not_covered(reason: str) -> dict[str, Any]:
    """A claim theory does not cover, and why."""
    return {"verdict": NOT_COVERED, "bound": None, "unit": "", "reason": reason, "rests_on": []}


TORQUE = ("theory gives nothing once the drives clip: the torque limits are a premise of the tracking claim "
           "(a run that reaches a limit leaves it), never a claim")  # fmt: skip
SAMPLED = ("the bound is the continuous-time loop's; the device's sample-and-hold and delay are not in it")


NO_ROUTE = {
    "pd-gravity": "PD with gravity compensation has no result for a moving reference: its claims are the "
                  "equilibrium's offset and the set-point's convergence (below), which speak of holds",
}  # fmt: skip
#: states at which Slotine-Li's identity and skew-symmetry are checked (uniform in +-2 rad, rad/s, rad/s^2)
CHECK_STATES = 64


def slotine_li(design: Any) -> Route:
    """Slotine and Li's claims: the regressor's identity and M' - 2C's skew-symmetry, checked on the controller's
    model at :data:`CHECK_STATES` random states; asymptotic tracking for the exact structure, which needs both,
    the plant in the regressor's structure (its model form the controller's) and the measured rate."""
    import casadi as ca

    from ..model import build_model
    from ..model.regressor import regressor

    if design.premises_kind != "derived":
        claims = {"tracking": {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": [],
                               "reason": "assumed premises name no plant: the exact structure cannot be checked "
                                         "([premises] kind = \"derived\" names the plant's and the controller's "
                                         "forms)"}}  # fmt: skip
        return claims, None, None
    pset = design.plant_set
    model = build_model(pset.controller)
    f, pi = regressor(model)
    n = model.n_joints
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    mdot = ca.Function("Mdot", [q, qd], [ca.jtimes(model.function("inertia")(q, ca.DM(model.p)), q, qd)])
    rng = np.random.default_rng(0)
    identity = skew = 0.0
    for _ in range(CHECK_STATES):
        q0, qd0, qd_r, qdd_r = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        Y, k = (np.asarray(x) for x in f(q0, qd0, qd_r, qdd_r))
        ref = model.inertia(q0) @ qdd_r + model.coriolis(q0, qd0) @ qd_r + model.gravload(q0)
        identity = max(identity, float(np.abs(Y @ pi + k.ravel() - ref).max() / max(1.0, np.abs(ref).max())))
        N = np.asarray(mdot(q0, qd0)) - 2.0 * model.coriolis(q0, qd0)
        skew = max(skew, float(np.abs(N + N.T).max() / max(1.0, np.abs(N).max())))
    tol = 1e-9
    checks = {"identity": identity <= tol, "skew": skew <= tol, "structure": pset.plant == pset.controller,
              "measured_rate": design.law.velocity.source == "measured"}  # fmt: skip
    why = {"identity": f"Y pi + k = M qdd_r + C qd_r + G of the controller's form {pset.controller!r} fails (relative "
                       f"{identity:.3g})",
           "skew": f"M' - 2C of the controller's form {pset.controller!r} is not skew-symmetric (relative {skew:.3g}: "
                   "its C is not M's Christoffel matrix)",
           "structure": f"the plant's form {pset.plant!r} is not the regressor's ({pset.controller!r}): no pi makes "
                        "Y pi the plant's dynamics",
           "measured_rate": f"the law takes its rates from its {design.law.velocity.source!r}, not the measured "
                            "rate the proof differentiates"}  # fmt: skip
    failed = [why[k] for k, ok in checks.items() if not ok]
    rests = ["the plant in the regressor's structure (the controller's form, any constants)", "the measured rate",
             "no disturbance, friction or wearer's torque outside the structure", "the continuous-time loop"]
    track = ({"verdict": "certified", "bound": None, "unit": "rad", "rests_on": rests,
              "reason": "s and e tend to zero (V = s^T M s / 2 + pi~^T Gamma^-1 pi~ / 2, V' = -s^T K_D s); no rate "
                        "is claimed"} if not failed else
             {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": rests,
              "reason": "; ".join(failed)})  # fmt: skip
    disturbed = not_covered("with a disturbance d the projection keeps pi^ in its box and s ultimately within "
                             "||d|| / lambda_min(K_D), but no premise bounds d for this law yet")  # fmt: skip
    evidence = {"form": pset.controller, "plant": pset.plant, "states": CHECK_STATES, "identity": identity,
                "skew": skew, "checks": checks}  # fmt: skip
    claims = {"tracking": track, "disturbed": disturbed}
    return claims, evidence, None


def _sup_norm(grid: Any, tab: Any, w: np.ndarray) -> float:
    """sup over the q box of ||F(q)||_F, F the table with weights w: at each cell the node's value, the gradient's
    reach h_k ||d_k F|| and the second-order remainder (1/2) sum_kl B2_kl h_k h_l (:meth:`~.premises.grid._Grid.
    taylor_entries`)."""
    idx, F, dF, B2, _ = grid.taylor_entries(tab, w)
    if idx.size == 0:
        return 0.0
    node = np.sqrt((F**2).sum(axis=1))
    if grid.active:
        node = node + np.tensordot(grid.h, np.sqrt((dF**2).sum(axis=2)), axes=1) + 0.5 * grid.h @ B2 @ grid.h
    return float(node.max())


def gravity_error_bounds(region: Any, pset: Any) -> dict[str, float]:
    """Sound suprema over the region's q box, the constants' box and both ends of rho of the gravity error
    G~ = G(q) - rho Gh(q) (N m) and of its Jacobian dG~/dq (N m/rad; Frobenius, so above the spectral norm):
    the nominal difference's table, plus each constant's half-width times its own part (a sum of suprema), each
    inflated by the premises' SAFETY. G~ is affine in rho, so each norm is largest at an end."""
    from .premises.derive import _setup
    from .premises.region import GRID_NODES, SAFETY
    from .premises.tables import _combine, _derivative

    st = _setup(region, pset, GRID_NODES)
    n, T, Th, grid, w0, wh, dK = (st[k] for k in ("n", "T", "Th", "grid", "w0", "wh", "dK"))
    dG = _derivative(T["G"], n)
    one = np.ones(1)
    out = {"G": 0.0, "dG": 0.0}
    for rho in (pset.rho_min, pset.rho_max):
        nominal = _combine(Th["G"], rho * wh, T["G"], w0)
        out["G"] = max(out["G"], _sup_norm(grid, nominal, one))
        out["dG"] = max(out["dG"], _sup_norm(grid, _derivative(nominal, n), one))
    for j in np.nonzero(dK)[0]:
        e = np.zeros(1 + dK.size)
        e[1 + j] = dK[j]
        out["G_box"] = out.get("G_box", 0.0) + _sup_norm(grid, T["G"], e)
        out["dG_box"] = out.get("dG_box", 0.0) + _sup_norm(grid, dG, e)
    G = (out["G"] + out.get("G_box", 0.0)) * (1.0 + SAFETY)
    J = (out["dG"] + out.get("dG_box", 0.0)) * (1.0 + SAFETY)
    if not (math.isfinite(G) and math.isfinite(J)):
        raise ComputationError("the gravity error's bounds are not finite")
    return {"G": G, "dG": J, "nominal_G": out["G"], "nominal_dG": out["dG"]}


def pd_gravity(design: Any) -> Route:
    """PD with gravity compensation on a hold (Takegaki and Arimoto 1981; Kelly, Santibanez and Loria, ch. 7-8).

    At rest on a constant reference, rho (Kp e + Gh(q)) = G(q): every equilibrium has rho Kp e = G~(q), so
    ||e|| <= sup ||G~|| / (rho_min lambda_min(Kp)) wherever q lies in the box (the equilibrium's claim, whatever the
    rates' source: at rest the filter reads zero). With lambda_min(rho_min Kp) > sup ||dG~/dq|| the equilibrium is
    unique and the loop with the measured rate converges to it (the set-point claim); a filtered rate leaves that
    proof, and the claim is then not covered."""
    claims: dict[str, dict[str, Any]] = {"tracking": not_covered(NO_ROUTE["pd-gravity"])}
    if design.premises_kind != "derived":
        claims["equilibrium"] = {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": [],
                                 "reason": "assumed premises name no plant set: the gravity error is not bounded"}
        return claims, None, None
    region, pset = design.region, design.plant_set
    g = gravity_error_bounds(region, pset)
    kp = np.broadcast_to(np.asarray(design.law.kp, dtype=float), (design.joints,))
    k_min = float(kp.min())
    bound = g["G"] / (pset.rho_min * k_min)
    rests = ["the plant's constants within the plant set, rho constant in [rho_min, rho_max]",
             "the equilibrium's q inside the region's q box", "no friction, wearer's torque or clipping at rest"]
    claims["equilibrium"] = {"verdict": "certified", "bound": bound, "unit": "rad", "rests_on": rests,
                             "reason": f"at rest on a hold, ||q_d - q|| <= sup ||G~|| / (rho_min min kp) = "
                                       f"{g['G']:.4g} / ({pset.rho_min:g} x {k_min:.4g})"}  # fmt: skip
    margin = pset.rho_min * k_min - g["dG"]
    if margin <= 0:
        conv = {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": rests,
                "reason": f"the gain condition fails: rho_min min kp = {pset.rho_min * k_min:.4g} <= sup ||dG~/dq|| "
                          f"= {g['dG']:.4g} N m/rad"}  # fmt: skip
    elif design.law.velocity.source != "measured":
        conv = not_covered(f"the gain condition holds ({pset.rho_min * k_min:.4g} > {g['dG']:.4g} N m/rad), but the "
                            f"convergence proof takes the measured rate, and this law's is its "
                            f"{design.law.velocity.source!r}")  # fmt: skip
    else:
        conv = {"verdict": "certified", "bound": bound, "unit": "rad", "rests_on": [*rests, "the measured rate"],
                "reason": f"the gain condition holds ({pset.rho_min * k_min:.4g} > {g['dG']:.4g} N m/rad): the "
                          "equilibrium is unique and attracts every start in the box"}  # fmt: skip
    claims["set_point"] = conv
    evidence = {"kp": kp.tolist(), "gravity": g, "rho_min": pset.rho_min, "kp_min": k_min}
    return claims, evidence, None


def _evidence(law: Any, n: int, c: float, v: float, gamma: float, rho: tuple[float, float],
              region: Any) -> dict[str, Any]:  # fmt: skip
    kp, kv = _gains(law, n)
    b0 = v + (gamma + rho[1]) * float(kv.max()) * region.e2_max
    best = _search(kp, kv, c, gamma, b0, rho, region.initial_x1)
    return {"kp": kp.tolist(), "kv": kv.tolist(), "c": c, "v": v, "gamma": gamma, "rho": list(rho),
            "e2_max": region.e2_max, "initial_x1": region.initial_x1, "b0": b0, "lmi": best}  # fmt: skip


def _tracking_claim(ev: Mapping[str, Any], region: Any) -> dict[str, Any]:
    rests = ["the derived premises (c, v, gamma) for the plant set over the region",
             f"the velocity source's error ||x2 - x2_hat|| <= e2_max = {region.e2_max:g} rad/s at every instant",
             "the torque inside the drives' limits at every instant (no clipping)",
             "the continuous-time loop", f"||x1(0)|| <= {region.initial_x1:g} rad and x2(0) = 0"]  # fmt: skip
    best = ev["lmi"]
    if best is None:
        return {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": rests,
                "reason": "no point of the multipliers' grid gives a verified solution of the LMI"}  # fmt: skip
    bd = best["bounds"]
    if bd["x1_bound"] > region.x1_max or bd["x2_bound"] > region.x2_max:
        return {"verdict": "not certified", "bound": bd["x1_bound"], "unit": "rad", "rests_on": rests,
                "reason": f"the invariant set leaves the premises' region (||x1|| <= {bd['x1_bound']:.3g} against "
                          f"x1_max {region.x1_max:g}, ||x2|| <= {bd['x2_bound']:.3g} against x2_max "
                          f"{region.x2_max:g})"}  # fmt: skip
    return {"verdict": "certified", "bound": bd["x1_bound"], "ultimate": bd["x1_ultimate"], "unit": "rad",
            "rests_on": rests,
            "reason": f"||x1(t)|| <= {bd['x1_bound']:.3g} rad for every t (ultimately {bd['x1_ultimate']:.3g}), every "
                      "plant of the plant set and every rho(t) in the interval"}  # fmt: skip



def computed_torque(design: Any) -> Route:
    """Computed torque's tracking claim (module docstring): on derived premises, the LMI's bound."""
    if design.premises_kind != "derived":
        return {"tracking": {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": [],
                             "reason": "assumed premises bound no velocity error: the route needs premises derived "
                                       "for a region ([premises] kind = \"derived\"), whose e2_max bounds the "
                                       "velocity source's error"}}, None, None  # fmt: skip
    from .premises import derived_cached
    from .premises.section import premises_section

    region, pset = design.region, design.plant_set
    dp = derived_cached(region, pset)
    premises = premises_section("derived", c=dp.c, v=dp.v, region=region, pset=pset, derived=dp)
    evidence = _evidence(design.law, design.joints, dp.c, dp.v, dp.gamma, (design.rho_min, design.rho_max), region)
    return {"tracking": _tracking_claim(evidence, region)}, evidence, premises
