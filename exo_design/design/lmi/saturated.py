"""The saturated loop: a region of attraction of the moving equilibrium by the generalised sector condition.

The design's command saturation ``[controller] saturation = {u = [U_1, ..., U_n]}`` clips u per joint before the
computed torque, and the observer reads the clipped command: u_sat = sat(u) = u - psi(u), psi the dead zone. About
the moving equilibrium of :mod:`.shifted` (xi~ = xi - zeta kron s, u~ = u + s, u* = -s) the loop of one joint is

    xi~' = A_cl(rho) xi~ - B_u(rho) psi + b d1 - zeta d2,     B_u(rho) = (0, rho, 0, rho - 1),

    d1 = (delta - delta_0) + rho (Gamma - I)(u~ - psi),   |d1| <= c_x ||x2|| + c_e ||e2|| + gamma ||u~ - psi|| + v_r,

(A_cl = A_bar + B_u kappa^T, the plant and the observer both receive u_sat = u~ - s - psi, and u_sat + s = u~ - psi
carries the gain error), with d2 = s' as in :mod:`.shifted`.

The generalised sector condition (Tarbouriech, Garcia, Gomes da Silva and Queinnec 2011, Lemma 1.6; Gomes da Silva
and Tarbouriech 2005), shifted to the equilibrium: with U'_j = U_j - sup |s_j| > 0 (the per-joint premise of
:mod:`exo_design.design.premises.shifted`), for every w with |u~_j - w| <= U'_j,

    psi_j (psi_j - w) <= 0.

(If psi_j > 0 then u_j > U_j, psi_j = u~_j - s_j - U_j <= u~_j - U'_j <= w: so psi_j - w <= 0; the other side by
symmetry.) With w = g . xi~_j it holds on the slab |(kappa - g) . xi~_j| <= U' = min_j U'_j. If, at both rho
vertices, with alpha, T > 0, mu >= 0 and lambda_j >= 0 of the grid (t_j, s_j, tau_j) of :mod:`.shifted`, in the
variables (xi~, psi, d1, d2)::

    [A_cl^T P + P A_cl + alpha P + D_xx,   -P B_u + T g - G kappa,   P b,       -P zeta]
    [.,                                    -2 T + G,                  0,         0      ]  < 0,
    [.,                                    .,                         -sum lam,  0      ]
    [.,                                    .,                         .,         -mu    ]

    D_xx = sum_j lambda_j (1 + tau_j)(1 + s_j)((1 + t_j) c_x^2 e_2 e_2^T + (1 + 1/t_j) c_e^2 e_4 e_4^T)
           + G kappa kappa^T,
    G = gamma^2 sum_j lambda_j (1 + tau_j)(1 + 1/s_j)

(the S-procedure of :mod:`.shifted` with the gain error's argument u~ - psi, plus 2 T psi (g . xi~ - psi) >= 0), and
the level c0 of the set {V <= c0}, V = xi~^T P xi~, lies in the slab,

    c0 (kappa - g)^T P^-1 (kappa - g) <= U'^2,
    ell = (v_r^2 sum_j lambda_j (1 + 1/tau_j) + mu sigma^2) / alpha <= c0,

then V' <= -alpha (V - ell) wherever V <= c0: the set {V <= c0} is invariant and every trajectory in it enters
{V <= ell}. For five joints V = sum_j xi~_j^T P xi~_j: the bounds are sums of per-joint quadratic forms (the norms
of joint space and the sum over joints of the sector terms), so the five-joint inequality is the sum of the
per-joint ones, and V <= c0 puts every joint in its slab.

The set is the loop's region of attraction where the command is clipped: the initial set (the donning offsets) must
lie in it, which is what :func:`solve_saturated` asks; a switch of eps and a step of rho are charged by the
guarantee's chain as in :mod:`.shifted`.

The SDP. In z = S xi~ / nz (S = diag(1, eps, 1, eps), nz a size of the initial set) and the time t / eps the loop is
A_cl(rho, 1); psi^ = eps^2 psi / nz, g^ = eps^2 g S^-1, the slab |(kappa_1 - g^) . z| <= eps^2 U' / nz; P = S Q S / nz^2
with the level c0 = 1, alpha = alpha~ / eps, T = T~ eps^3 / nz^2, lambda = lambda~ eps^3 / nz^2, mu = mu~ eps^5 / nz^2.
The slab's condition [Q, T~ (kappa_1 - g^)^T; ., T~^2 (eps^2 U' / nz)^2] >= 0 is linear in (Q, T~, T~ g^) but for T~^2,
which is replaced by its tangent 2 T~ T_0 - T_0^2 <= T~^2 (a stronger condition, so every solution is one of the
exact problem), with T_0 from a short scan and then the last solution's T~ (a convex-concave iteration whose values
do not increase). Nothing the solver says is trusted: :func:`check_saturated` re-checks every condition in float64.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from .blocks import EvidenceJSON, Margins, deviation_form, inputs_problem, sdp_block, sdp_diagonal, vertex_block
from .blocks import level as ultimate_level
from .problem import B_DELTA, R_GRID, S_GRID, closed_loop, command_row
from .solver import solve_quietly
from .tight import SLACK, TAU_GRID, scan_alpha

__all__ = ["SaturatedEvidence", "check_saturated", "solve_saturated", "saturated_extents", "command_input",
           "slab_level", "start_level", "contained_level"]  # fmt: skip

#: The tangent points T_0 tried first (normalised), then :data:`CCP_STEPS` steps from the best.
T0_GRID: tuple[float, ...] = (1e-2, 1e-1, 1.0)
CCP_STEPS = 2
#: The share of the start's budget given to the equilibrium's jump in the SDP's objective (the check is exact).
THETA = 0.1
#: The start's bound may take at most this share of the set's level (the rest is the check's room).
START_BUDGET = 0.999
#: The tight problem is tried at these multiples of the deepest start's alpha~.
TIGHT_ALPHAS: tuple[float, ...] = (1.0, 0.3, 3.0, 0.1)


def command_input(rho: float) -> np.ndarray:
    """B_u(rho) = (0, rho, 0, rho - 1): where the clipped command enters the loop (x2' and e2')."""
    return np.array([0.0, rho, 0.0, rho - 1.0])


@dataclass(frozen=True)
class SaturatedEvidence(EvidenceJSON):
    """A verified region {xi~^T P xi~ <= level} of the clipped loop at one eps (per joint), and its ultimate level."""

    eps: float
    P: np.ndarray
    alpha: float
    T: float
    g: np.ndarray
    t: tuple[float, ...]
    s: tuple[float, ...]
    tau: tuple[float, ...]
    lam: tuple[float, ...]
    mu: float
    level: float
    ell: float
    margin: float


def slab_level(P: np.ndarray, kappa: np.ndarray, g: np.ndarray, u_level: float) -> float:
    """The largest c0 with {xi^T P xi <= c0} inside |(kappa - g) . xi| <= u_level: u_level^2 / (w^T P^-1 w)."""
    w = kappa - g
    q = float(w @ np.linalg.solve(P, w))
    return u_level**2 / q if q > 0 else math.inf


def check_saturated(P: Any, alpha: float, T: float, g: Any, t: Sequence[float], s: Sequence[float],
                    tau: Sequence[float], lam: Sequence[float], mu: float, level: float, *, k: Sequence[float],
                    l: Sequence[float], c_x: float, c_e: float, gamma: float, v_r: float, sigma: float,
                    u_level: float, rho_min: float, rho_max: float,
                    eps: float) -> tuple[bool, float, float, str]:  # fmt: skip
    """Check a claimed region of the clipped loop in float64, without a solver (module docstring).

    ``u_level`` is U' = min_j (U_j - sup |s_j|) (rad/s^2), ``level`` the claimed c0.

    Returns
    -------
    ok : bool
    ell : float
        The ultimate level (v_r^2 sum_j lambda_j (1 + 1/tau_j) + mu sigma^2) / alpha, rounded up (inf when not ok).
    margin : float
        The smallest relative margin of P > 0, the two vertex blocks < 0 and the slab's Schur complement > 0.
    why : str
        What failed ("" when ok).
    """
    from .shifted import zeta

    P = np.asarray(P, dtype=float)
    g = np.asarray(g, dtype=float)
    t, s, tau, lam = (np.asarray(x, dtype=float) for x in (t, s, tau, lam))
    problem = inputs_problem(P, {"t": t, "s": s, "tau": tau, "lambda": lam},
                             {"alpha": alpha, "T": T, "mu": mu, "level": level, "eps": eps, "c_x": c_x, "c_e": c_e,
                              "gamma": gamma, "v_r": v_r, "sigma": sigma, "u_level": u_level},
                             vectors={"g": g}, positive=("t", "s", "tau", "alpha", "eps", "T", "level"),
                             nonneg=("lambda", "mu"), premises=("c_x", "c_e", "gamma", "v_r", "sigma"),
                             sign_words="expected t, s, tau, alpha, T, level, eps > 0 and lambda, mu >= 0")  # fmt: skip
    if problem is None and not u_level > 0:
        problem = "the saturation level does not exceed the equilibrium's command (U' <= 0)"
    if problem:
        return False, math.inf, -math.inf, problem
    P = 0.5 * (P + P.T)
    claim = Margins()
    claim.positive(P)
    kap = command_row(k, eps)
    D, (w22, w44, G) = deviation_form(t, s, tau, lam, kap, c_x, c_e, gamma)
    L = float(lam.sum())
    z = zeta(k, l, eps)
    aP = np.abs(P)
    for rho in (rho_min, rho_max):
        Bu = command_input(rho)
        # the clipped command's column, with its corner -2 T + G (the sector condition's multiplier T)
        claim.negative_at(rho, *vertex_block(
            P, closed_loop(k, l, rho, eps), alpha, D, [-P @ Bu + T * g - G * kap, P @ B_DELTA, -(P @ z)],
            [-2.0 * T + G, -L, -mu], D_abs=np.abs(D) + w22 + w44,
            columns_abs=[aP @ np.abs(Bu) + T * np.abs(g) + G * np.abs(kap), aP @ np.abs(B_DELTA), aP @ np.abs(z)],
            corner_abs=[2.0 * T + G, L, mu]))  # fmt: skip
    # the slab: [P, w; w^T, U'^2 / c0] > 0 (Schur: c0 w^T P^-1 w < U'^2)
    wv = kap - g
    Sl = np.zeros((5, 5))
    Sl[:4, :4], Sl[:4, 4], Sl[4, :4], Sl[4, 4] = P, wv, wv, u_level**2 / level
    El = np.abs(Sl)
    El[:4, 4] = El[4, :4] = np.abs(kap) + np.abs(g)
    claim.check(Sl, El, 1.0, "the set reaches beyond the slab where the sector condition holds")
    if not claim.ok:
        return False, math.inf, claim.margin, claim.why
    ell = ultimate_level(v_r, lam, tau, alpha, 6, mu=mu, sigma=sigma)
    if not (math.isfinite(ell) and ell > 0):
        return False, math.inf, claim.margin, "the ultimate level is not a positive finite number"
    if not ell < level * (1.0 - 1e-9):
        return False, ell, claim.margin, f"the ultimate level {ell:.4g} is not inside the set's level {level:.4g}"
    return True, ell, claim.margin, ""


@cache
def _problem(m: int, tight: bool, contain: bool = False) -> tuple[Any, ...]:
    """The normalised SDP (module docstring) with alpha~, the tangent point and the design as parameters (DPP).

    ``tight``: the smallest ultimate level ell with the start inside (its bound at most :data:`START_BUDGET` of the
    level); otherwise the start as deep inside as the conditions allow (how far it is, when it is not inside).
    ``contain``: the start is a given ellipsoid {z^T R z <= 1} (Q <= t R, t the start's bound) instead of the
    initial box."""
    import cvxpy as cp

    Q = cp.Variable((4, 4), symmetric=True)
    W = cp.Variable((4, 4), symmetric=True)  # W >= |Q| entrywise: the start's bound over the initial box
    lam = cp.Variable(m, nonneg=True)
    mu = cp.Variable(nonneg=True)
    T = cp.Variable(nonneg=True)
    h = cp.Variable(4)  # T~ g^
    G = cp.Variable(nonneg=True)
    alpha = cp.Parameter(nonneg=True)
    A_lo, A_hi = cp.Parameter((4, 4)), cp.Parameter((4, 4))
    B_lo, B_hi = cp.Parameter(4), cp.Parameter(4)
    d22, d44, dk, const = (cp.Parameter(m, nonneg=True) for _ in range(4))
    sig2 = cp.Parameter(nonneg=True)
    kk = cp.Parameter((4, 4), PSD=True)
    k1 = cp.Parameter(4)
    zt = cp.Parameter(4)
    tan1, tan0 = cp.Parameter(nonneg=True), cp.Parameter(nonneg=True)  # 2 T_0 Ue^2 and T_0^2 Ue^2
    radii = cp.Parameter(3, nonneg=True)  # the region's x1, x2, e2 extents, squared and normalised
    init = cp.Parameter((4, 4), PSD=True)  # the initial box's outer product (normalised)
    jump = cp.Parameter((4, 4), PSD=True)  # S^2 zeta_z zeta_z^T / theta
    wi = cp.Parameter(nonneg=True)  # 1 / (1 - theta): (a + b)^2 <= a^2 / (1 - theta) + b^2 / theta
    b = B_DELTA
    unit = np.eye(4)
    cons = [Q >> SLACK * np.eye(4), W >= Q, W >= -Q, G >= dk @ lam, alpha >= const @ lam + sig2 * mu]
    for i, j in enumerate((0, 1, 3)):
        cons.append(cp.bmat([[Q, unit[:, j : j + 1]], [unit[j : j + 1, :], cp.reshape(radii[i], (1, 1), order="C")]])
                    >> 0)  # fmt: skip
    col = cp.reshape(T * k1 - h, (4, 1), order="C")
    cons.append(cp.bmat([[Q, col], [col.T, cp.reshape(tan1 * T - tan0, (1, 1), order="C")]]) >> 0)
    for A, Bu in ((A_lo, B_lo), (A_hi, B_hi)):
        D = sdp_diagonal([None, d22 @ lam, None, d44 @ lam])
        xp = cp.reshape(-(Q @ Bu) + h - G * k1, (4, 1), order="C")  # the clipped command's column (sector, T)
        qb = cp.reshape(Q @ b, (4, 1), order="C")
        qz = cp.reshape(-(Q @ zt), (4, 1), order="C")
        cons.append(sdp_block([A.T @ Q, Q @ A, alpha * Q, D, G * kk], [xp, qb, qz], [G - 2 * T, -cp.sum(lam), -mu])
                    << -SLACK * np.eye(7))  # fmt: skip
    Rz = cp.Parameter((4, 4), PSD=True)
    if contain:
        start = cp.Variable(nonneg=True)
        cons.append(Q << start * Rz)
    else:
        start = wi * cp.sum(cp.multiply(init, W)) + cp.sum(cp.multiply(jump, Q))
    if tight:
        cons.append(start <= START_BUDGET)
        prob = cp.Problem(cp.Minimize(const @ lam + sig2 * mu), cons)  # alpha ell
    else:
        prob = cp.Problem(cp.Minimize(start), cons)
    params = {"alpha": alpha, "A_lo": A_lo, "A_hi": A_hi, "B_lo": B_lo, "B_hi": B_hi, "d22": d22, "d44": d44,
              "dk": dk, "const": const, "sig2": sig2, "kk": kk, "k1": k1, "zt": zt, "tan1": tan1, "tan0": tan0,
              "radii": radii, "init": init, "jump": jump, "wi": wi, "Rz": Rz}  # fmt: skip
    return prob, {"Q": Q, "lam": lam, "mu": mu, "T": T, "h": h}, params


def solve_saturated(k: Sequence[float], l: Sequence[float], *, c_x: float, c_e: float, gamma: float, v_r: float,
                    sigma: float, S: float, u_level: float, init: Sequence[float], x1_max: float, x2_max: float,
                    e2_max: float, rho_min: float, rho_max: float, eps: float, s_moves: float = 0.0,
                    contain: np.ndarray | None = None) -> tuple[SaturatedEvidence | None, list[str]]:  # fmt: skip
    """A verified region of the clipped loop at ``eps`` that holds the initial set as deep inside as it can.

    ``init`` bounds the initial state per component (||x1||, ||x2||, ||e1||, ||e2||); ``S`` = sup ||s||. The set is
    asked to stay inside the region (x1_max, x2_max, e2_max, with the equilibrium's shares |zeta_1| S and
    |zeta_4| S); ``v_r`` should already hold the e2 equilibrium's share (as for :func:`.shifted.solve_shifted`).
    ``s_moves`` (rad/s^2) is how far s may move at once on the interval (the steps of rho: the guarantee's chain
    charges sqrt(zeta^T P zeta) per unit of it), asked of the start's room with the equilibrium's own S.
    ``contain`` (4 x 4, > 0): the start is the ellipsoid {xi~^T R xi~ <= 1} instead (a set the state has reached, in
    the deviation's coordinates: a nested stage of the guarantee's hand-over), ``init`` and ``s_moves`` unused.
    Returns the evidence (or None) and the failures met.
    """
    from .shifted import zeta

    failures: list[str] = []
    init = np.asarray(init, dtype=float)
    R = None if contain is None else 0.5 * (np.asarray(contain, dtype=float) + np.asarray(contain, dtype=float).T)
    if R is not None and not (R.shape == (4, 4) and np.isfinite(R).all() and np.linalg.eigvalsh(R)[0] > 0):
        return None, ["expected a positive definite 4 x 4 ellipsoid to contain"]
    nz = (max(float(np.max(init)), 1e-3 * x1_max) if R is None
          else max(math.sqrt(float(np.linalg.inv(R)[0, 0])), 1e-6 * x1_max))  # fmt: skip
    z = zeta(k, l, eps)
    rad = np.array([x1_max - abs(z[0]) * S, eps * x2_max, eps * (e2_max - abs(z[3]) * S)])
    if not (u_level > 0 and (rad > 0).all() and eps > 0 and math.isfinite(nz)):
        return None, ["expected U' > 0 and a region wider than the equilibrium's offsets"]
    grid = [(r, s_, ta) for r in R_GRID for s_ in (S_GRID if gamma > 0 else (1.0,)) for ta in TAU_GRID]
    r = np.array([x[0] for x in grid])
    sp = np.array([x[1] for x in grid])
    ta = np.array([x[2] for x in grid])
    problems = {True: _problem(len(grid), True, R is not None), False: _problem(len(grid), False, R is not None)}
    A1, A2 = closed_loop(k, l, rho_min, 1.0), closed_loop(k, l, rho_max, 1.0)
    t = r / eps
    k1 = np.array([k[0], k[1], -k[0], -k[1]], dtype=float)
    Sm = np.diag([1.0, eps, 1.0, eps])
    iz, jz = Sm @ init / nz, Sm @ z / nz
    values = {"A_lo": A1, "A_hi": A2, "B_lo": command_input(rho_min), "B_hi": command_input(rho_max),
              "d22": (1.0 + ta) * (1.0 + sp) * (1.0 + t) * (eps * c_x) ** 2,
              "d44": (1.0 + ta) * (1.0 + sp) * (1.0 + 1.0 / t) * (eps * c_e) ** 2,
              "dk": (1.0 + ta) * gamma**2 * (1.0 + 1.0 / sp) if gamma > 0 else np.zeros_like(sp),
              "const": (1.0 + 1.0 / ta) * (eps**2 * v_r / nz) ** 2, "sig2": (eps**3 * sigma / nz) ** 2,
              "k1": k1, "kk": np.outer(k1, k1), "zt": Sm @ z / eps**2, "radii": (rad * (1.0 - 1e-6) / nz) ** 2,
              "init": np.outer(iz, iz),
              "Rz": np.eye(4) if R is None else nz**2 * (R / np.diag(Sm)[:, None]) / np.diag(Sm)[None, :]}  # fmt: skip
    for _, _, par in problems.values():
        for key, val in values.items():
            par[key].value = val
    ue = eps**2 * u_level / nz
    slow = min(-float(np.linalg.eigvals(A).real.max()) for A in (A1, A2))
    if not slow > 0:
        return None, ["the loop is not stable at a rho vertex"]
    found: dict[bool, list[tuple[float, SaturatedEvidence]]] = {True: [], False: []}
    prem = {"k": k, "l": l, "c_x": c_x, "c_e": c_e, "gamma": gamma, "v_r": v_r, "sigma": sigma, "u_level": u_level,
            "rho_min": rho_min, "rho_max": rho_max, "eps": eps}  # fmt: skip
    kap = command_row(k, eps)

    def once(a: float, T0: float, tight: bool, theta: float = THETA) -> tuple[float, float | None]:
        prob, var, par = problems[tight]
        par["alpha"].value = a
        par["wi"].value, par["jump"].value = 1.0 / (1.0 - theta), (S + s_moves) ** 2 * np.outer(jz, jz) / theta
        par["tan1"].value, par["tan0"].value = 2.0 * T0 * ue**2, T0**2 * ue**2
        err = solve_quietly(prob)
        if err is not None:
            failures.append(f"alpha~ = {a:.3g}, T0 = {T0:.3g}: {err}")
            return math.inf, None
        if var["Q"].value is None or prob.status not in ("optimal", "optimal_inaccurate"):
            return math.inf, None
        Tn = float(var["T"].value)
        if not Tn > 0:
            return math.inf, None
        P = Sm @ np.asarray(var["Q"].value) @ Sm / nz**2
        P = 0.5 * (P + P.T)
        g = np.asarray(var["h"].value).ravel() / Tn * np.diag(Sm) / eps**2  # g^ = eps^2 g S^-1
        lam_o = np.maximum(np.asarray(var["lam"].value).ravel(), 0.0) * eps**3 / nz**2
        mu_o = max(float(var["mu"].value), 0.0) * eps**5 / nz**2
        level = min(slab_level(P, kap, g, u_level) * (1.0 - 1e-7), 1.0)
        ok, ell, margin, why = check_saturated(P, a / eps, Tn * eps**3 / nz**2, g, t, sp, ta, lam_o, mu_o, level,
                                               **prem)  # fmt: skip
        if not ok:
            failures.append(f"alpha~ = {a:.3g}, T0 = {T0:.3g}: {prob.status}, not verified: {why}")
            return math.inf, Tn
        ev = SaturatedEvidence(eps=float(eps), P=P, alpha=a / eps, T=Tn * eps**3 / nz**2, g=g, t=tuple(map(float, t)),
                               s=tuple(map(float, sp)), tau=tuple(map(float, ta)), lam=tuple(map(float, lam_o)),
                               mu=mu_o, level=level, ell=ell, margin=margin)  # fmt: skip
        inside = (start_level(ev, init, k, l, S + s_moves) if R is None else contained_level(ev.P, R)) / level
        if tight and not inside < 1.0:
            return math.inf, Tn
        cost = saturated_extents(ev, k, l, S, level=ell)["x1"] if tight else inside
        found[tight].append((cost, ev))
        return cost, Tn

    def at(a: float, tight: bool = False, starts: Sequence[float] = T0_GRID, theta: float = THETA) -> float:
        best, T_best = math.inf, None
        for T0 in starts:
            c, Tn = once(a, T0, tight, theta)
            if c < best or (T_best is None and Tn is not None):
                best, T_best = min(c, best), Tn
        for _ in range(CCP_STEPS):
            if T_best is None:
                break
            c, Tn = once(a, T_best, tight, theta)
            if not c < best:
                break
            best, T_best = c, Tn
        return best

    # the start as deep inside as it goes (alpha~ scanned); then, where it is inside, the tightest ultimate set
    scan_alpha(at, slow)
    deep = sorted(found[False], key=lambda x: x[0])
    if deep and deep[0][0] < START_BUDGET:
        inside, ev = deep[0]
        jump = math.sqrt(max(float(z @ ev.P @ z), 0.0)) * (S + s_moves)
        theta = min(max(jump / math.sqrt(inside * ev.level), 1e-6), 0.5)  # the split that is exact at this P
        for f in TIGHT_ALPHAS:
            at(ev.alpha * eps * f, True, (ev.T * nz**2 / eps**3,), theta)
    if found[True]:
        return min(found[True], key=lambda x: x[0])[1], failures
    return (deep[0][1] if deep else None), failures


def contained_level(P: np.ndarray, R: np.ndarray) -> float:
    """The largest xi^T P xi over {xi^T R xi <= 1}: lambda_max(R^-1/2 P R^-1/2)."""
    w, U = np.linalg.eigh(0.5 * (R + R.T))
    Rh = U @ np.diag(w**-0.5) @ U.T
    return float(np.linalg.eigvalsh(Rh @ P @ Rh)[-1])


def start_level(ev: SaturatedEvidence, init: Sequence[float], k: Sequence[float], l: Sequence[float],
                S: float) -> float:  # fmt: skip
    """An upper bound of V at the start: (sqrt(max of V over the initial box) + sqrt(zeta^T P zeta) S)^2 (the
    deviation's start xi(0) - zeta kron s(0), by the triangle inequality in the norm of P)."""
    from .shifted import zeta

    init = np.asarray(init, dtype=float)
    z = zeta(k, l, ev.eps)
    return (math.sqrt(float(init @ np.abs(ev.P) @ init)) + math.sqrt(max(float(z @ ev.P @ z), 0.0)) * S) ** 2


def saturated_extents(ev: SaturatedEvidence, k: Sequence[float], l: Sequence[float], S: float,
                      level: float | None = None) -> dict[str, float]:  # fmt: skip
    """What {V <= level} (default: the region's level) bounds: as :func:`.shifted.deviation_extents` for the set."""
    from .shifted import ShiftedEvidence, deviation_extents

    sh = ShiftedEvidence(eps=ev.eps, P=ev.P, alpha=ev.alpha, t=ev.t, s=ev.s, tau=ev.tau, lam=ev.lam, mu=ev.mu,
                         ell=ev.ell, margin=ev.margin)  # fmt: skip
    return deviation_extents(sh, k, l, S, level=ev.level if level is None else level)
