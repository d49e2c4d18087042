"""The loop about its moving equilibrium: an invariant ellipsoid for the deviation from xi* = zeta kron s.

Per joint the loop of :mod:`exo_design.design.lmi.problem` is xi' = A_cl(rho, eps) xi + b delta, affine in rho:
A_cl(g) = A_bar + g b kappa^T with kappa the command row (u = kappa . xi). Its equilibrium for a constant delta_0
is xi* = zeta delta_0 / g with

    zeta = -g A_cl(g)^-1 b,   independent of g:   A_bar zeta = 0,  kappa . zeta = -1,

(so u* = -delta_0 / g). For five joints with the matrix gain G = rho Gamma (Gamma = M^-1 Mh), the same identities
give the equilibrium xi* = zeta kron s, s = G^-1 delta_0 (:mod:`exo_design.design.premises.shifted`): whatever G,
(A_bar kron I + b kappa^T kron G)(zeta kron s) = -b kron delta_0. The deviation xi~ = xi - zeta kron s(t) obeys

    xi~' = (A_cl(rho) kron I) xi~ + (b kron I) d1 - (zeta kron I) d2,

    d1 = (delta - delta_0) + rho (Gamma - I) u~,   ||d1|| <= c_x ||x2|| + c_e ||e2|| + gamma ||u~|| + v_r,
    d2 = s',                                    ||d2|| <= sigma        (while rho is constant),

with u~ = kappa . xi~ = u + s, x2 = x2~ (zeta_2 = 0) and ||e2|| <= ||e2~|| + |zeta_4| S (S = sup ||s||, which
this module takes into v_r). If, at both rho vertices, with alpha > 0, mu >= 0 and multipliers lambda_j >= 0 of
the grid (t_j, s_j, tau_j)::

    [A_cl^T P + P A_cl + alpha P + sum_j lambda_j D_j,   P b,        -P zeta ]
    [b^T P,                                              -sum lambda,  0      ]  < 0,
    [-zeta^T P,                                          0,           -mu     ]

    D_j = (1 + tau_j) ((1 + s_j) ((1 + t_j) c_x^2 e_2 e_2^T + (1 + 1/t_j) c_e^2 e_4 e_4^T)
                       + (1 + 1/s_j) gamma^2 kappa kappa^T),

then V = xi~^T P xi~ obeys V' <= -alpha (V - ell), ell = (v_r^2 sum_j lambda_j (1 + 1/tau_j) + mu sigma^2) / alpha
(the S-procedure with (a + v_r)^2 <= (1 + tau) a^2 + (1 + 1/tau) v_r^2 and Young's inequality in s and t). The
block is affine in rho, so the vertices cover a rho(t) in the interval; the five-joint loop is I_5 kron the block
(the bounds are on joint-space norms, invariant under rotations of joint space), so P kron I_5 serves it.

What the set gives (:func:`deviation_extents`): ||x1|| <= sqrt(ell (P^-1)_11) + |zeta_1| S, the command
u = u~ - s, and the computed torque tau = tau_ff0 / rho - Mh u~ + Hh(qd_hat) - Hh(qd_d), joint by joint.

The SDP. In z^ = S xi~ / nrm (S = diag(1, eps, 1, eps), nrm = eps^2 v_r + eps^3 sigma) and the time t / eps the
loop is A_cl(rho, 1), the inputs b and zeta~ = S zeta / eps^2 (independent of eps), with bounds of unit sum;
P = S Q S / nrm^2, alpha = alpha~ / eps, lambda = lambda~ eps^3 / nrm^2 and mu = mu~ eps^5 / nrm^2. alpha~ is
scanned as in :mod:`.tight`. Nothing the solver says is trusted: the block is checked in float64 by
:func:`~exo_design.design.lmi.blocks._definite` in the original coordinates, and ell is recomputed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from .blocks import (
    EvidenceJSON,
    Margins,
    deviation_form,
    inputs_problem,
    level,
    sdp_block,
    sdp_diagonal,
    vertex_block,
)
from .problem import B_DELTA, R_GRID, S_GRID, closed_loop, command_row
from .solver import solve_quietly
from .tight import SLACK, TAU_GRID, scan_alpha

__all__ = ["zeta", "ShiftedEvidence", "check_shifted", "solve_shifted", "deviation_extents"]


def zeta(k: Sequence[float], l: Sequence[float], eps: float) -> np.ndarray:
    """zeta = -A_cl(1, eps)^-1 b (module docstring): the equilibrium per unit s, state (x1, x2, e1, e2).

    In closed form (solving A_cl zeta = -b row by row): zeta = (eps^2 (l1 k2 - l2 - k1) / (k1 l2), 0,
    -eps^2 / l2, eps l1 / l2). Raises ValueError when A_cl is singular (k1 = 0 or l2 = 0).
    """
    A = closed_loop(k, l, 1.0, eps)
    try:
        return -np.linalg.solve(A, B_DELTA)
    except np.linalg.LinAlgError:
        raise ValueError("the loop has no equilibrium (k1 = 0 or l2 = 0)") from None


@dataclass(frozen=True)
class ShiftedEvidence(EvidenceJSON):
    """A verified invariant ellipsoid {xi~^T P xi~ <= ell} of the deviation at one eps (per joint)."""

    eps: float
    P: np.ndarray
    alpha: float
    t: tuple[float, ...]
    s: tuple[float, ...]
    tau: tuple[float, ...]
    lam: tuple[float, ...]
    mu: float
    ell: float
    margin: float


def check_shifted(P: Any, alpha: float, t: Sequence[float], s: Sequence[float], tau: Sequence[float],
                  lam: Sequence[float], mu: float, *, k: Sequence[float], l: Sequence[float], c_x: float, c_e: float,
                  gamma: float, v_r: float, sigma: float, rho_min: float, rho_max: float, eps: float,
                  drift: float = 0.0) -> tuple[bool, float, float, str]:  # fmt: skip
    """Check a claimed invariant ellipsoid of the deviation in float64, without a solver (module docstring).

    ``drift`` (1/s, >= 0) is added to alpha in the block only: V' <= drift V + (the loop's V'), as the M-weighted
    coordinates' own rate (:mod:`exo_design.design.lmi.weighted`) asks; ell keeps alpha.

    Returns
    -------
    ok : bool
    ell : float
        The level (v_r^2 sum_j lambda_j (1 + 1/tau_j) + mu sigma^2) / alpha, rounded up (inf when not ok).
    margin : float
        The smallest relative margin of P > 0 and the two vertex blocks < 0.
    why : str
        What failed ("" when ok).
    """
    P = np.asarray(P, dtype=float)
    t, s, tau, lam = (np.asarray(x, dtype=float) for x in (t, s, tau, lam))
    problem = inputs_problem(P, {"t": t, "s": s, "tau": tau, "lambda": lam},
                             {"alpha": alpha, "mu": mu, "eps": eps, "c_x": c_x, "c_e": c_e, "gamma": gamma, "v_r": v_r,
                              "sigma": sigma, "drift": drift},
                             positive=("t", "s", "tau", "alpha", "eps"), nonneg=("lambda", "mu"),
                             premises=("c_x", "c_e", "gamma", "v_r", "sigma", "drift"),
                             sign_words="expected t, s, tau, alpha, eps > 0 and lambda, mu >= 0")  # fmt: skip
    if problem:
        return False, math.inf, -math.inf, problem
    P = 0.5 * (P + P.T)
    claim = Margins()
    claim.positive(P)
    kap = command_row(k, eps)
    D, _ = deviation_form(t, s, tau, lam, kap, c_x, c_e, gamma)
    z = zeta(k, l, eps)
    aP = np.abs(P)
    for rho in (rho_min, rho_max):
        claim.negative_at(rho, *vertex_block(P, closed_loop(k, l, rho, eps), alpha + drift, D,
                                             [P @ B_DELTA, -(P @ z)], [-float(lam.sum()), -mu],
                                             columns_abs=[aP @ np.abs(B_DELTA), aP @ np.abs(z)]))  # fmt: skip
    if not claim.ok:
        return False, math.inf, claim.margin, claim.why
    ell = level(v_r, lam, tau, alpha, 6, mu=mu, sigma=sigma)
    if not (math.isfinite(ell) and ell > 0):
        return False, math.inf, claim.margin, "the level is not a positive finite number"
    return True, ell, claim.margin, ""


@cache
def _problem(m: int) -> tuple[Any, ...]:
    """The normalised SDP (module docstring) with alpha~ and the design as parameters (built once; DPP)."""
    import cvxpy as cp

    Q = cp.Variable((4, 4), symmetric=True)
    lam = cp.Variable(m, nonneg=True)
    mu = cp.Variable(nonneg=True)
    beta = cp.Variable()
    wk = cp.Variable(nonneg=True)
    alpha = cp.Parameter(nonneg=True)
    drift = cp.Parameter(nonneg=True)  # eps times the block's extra rate
    A_lo, A_hi = cp.Parameter((4, 4)), cp.Parameter((4, 4))
    d22, d44, dk, const = (cp.Parameter(m, nonneg=True) for _ in range(4))
    sig2 = cp.Parameter(nonneg=True)  # sigma^2 (normalised)
    kk = cp.Parameter((4, 4), PSD=True)
    zt = cp.Parameter((4, 1))
    b = B_DELTA.reshape(4, 1)
    unit = np.eye(4)
    cons = [wk >= dk @ lam, alpha >= const @ lam + sig2 * mu, Q >> SLACK * np.eye(4),
            cp.bmat([[Q, unit[:, :1]], [unit[:1, :], cp.reshape(beta, (1, 1), order="C")]]) >> 0]  # fmt: skip
    for A in (A_lo, A_hi):
        D = sdp_diagonal([None, d22 @ lam, None, d44 @ lam])
        cons.append(sdp_block([A.T @ Q, Q @ A, alpha * Q, drift * Q, wk * kk, D],
                              [(Q @ b, b.T @ Q), (-(Q @ zt), -(zt.T @ Q))], [-cp.sum(lam), -mu])
                    << -SLACK * np.eye(6))  # fmt: skip
    prob = cp.Problem(cp.Minimize(beta), cons)
    return prob, Q, lam, mu, alpha, A_lo, A_hi, d22, d44, dk, const, sig2, kk, zt, drift


def solve_shifted(k: Sequence[float], l: Sequence[float], *, c_x: float, c_e: float, gamma: float, v_r: float,
                  sigma: float, rho_min: float, rho_max: float, eps: float,
                  drift: float = 0.0) -> tuple[ShiftedEvidence | None, list[str]]:  # fmt: skip
    """The verified invariant ellipsoid of the deviation with the smallest x1 extent at ``eps``, and the failures.

    ``v_r`` should already hold the e2 equilibrium's share c_e |zeta_4| S (module docstring).
    """

    failures: list[str] = []
    nrm = eps**2 * v_r + eps**3 * sigma
    if not (math.isfinite(nrm) and nrm > 0 and eps > 0):
        return None, ["expected finite bounds with v_r + sigma > 0"]
    grid = [(r, s_, ta) for r in R_GRID for s_ in (S_GRID if gamma > 0 else (1.0,)) for ta in TAU_GRID]
    r = np.array([g[0] for g in grid])
    sp = np.array([g[1] for g in grid])
    ta = np.array([g[2] for g in grid])
    prob, Q, lam, mu, alpha, A_lo, A_hi, d22, d44, dk, const, sig2, kk, zt, drift_p = _problem(len(grid))
    drift_p.value = eps * drift
    A1, A2 = closed_loop(k, l, rho_min, 1.0), closed_loop(k, l, rho_max, 1.0)
    A_lo.value, A_hi.value = A1, A2
    # the normalised S-procedure: t = r / eps as in the decay LMI, the rates scaled by eps (module docstring)
    t = r / eps
    d22.value = (1.0 + ta) * (1.0 + sp) * (1.0 + t) * (eps * c_x) ** 2
    d44.value = (1.0 + ta) * (1.0 + sp) * (1.0 + 1.0 / t) * (eps * c_e) ** 2
    dk.value = (1.0 + ta) * gamma**2 * (1.0 + 1.0 / sp) if gamma > 0 else np.zeros_like(sp)
    vr_hat, sig_hat = eps**2 * v_r / nrm, eps**3 * sigma / nrm
    const.value = (1.0 + 1.0 / ta) * vr_hat**2
    sig2.value = sig_hat**2
    kt = np.array([k[0], k[1], -k[0], -k[1]])
    kk.value = np.outer(kt, kt)
    S = np.diag([1.0, eps, 1.0, eps])
    z = zeta(k, l, eps)
    zt.value = (S @ z / eps**2).reshape(4, 1)
    slow = min(-float(np.linalg.eigvals(A).real.max()) for A in (A1, A2))
    if not slow > 0:
        return None, ["the loop is not stable at a rho vertex"]
    tried: dict[float, ShiftedEvidence | None] = {}

    def at(a: float) -> float:
        alpha.value = a
        tried[a] = None
        err = solve_quietly(prob)
        if err is not None:
            failures.append(f"alpha~ = {a:.3g}: {err}")
            return math.inf
        if Q.value is None or lam.value is None or mu.value is None or prob.status not in ("optimal",
                                                                                          "optimal_inaccurate"):
            return math.inf  # infeasible at this alpha: an answer, not a failure
        P = S @ np.asarray(Q.value) @ S / nrm**2
        P = 0.5 * (P + P.T)
        lam_o = np.maximum(np.asarray(lam.value).ravel(), 0.0) * eps**3 / nrm**2
        mu_o = max(float(mu.value), 0.0) * eps**5 / nrm**2
        ok, ell, margin, why = check_shifted(P, a / eps, t, sp, ta, lam_o, mu_o, k=k, l=l, c_x=c_x, c_e=c_e,
                                             gamma=gamma, v_r=v_r, sigma=sigma, rho_min=rho_min, rho_max=rho_max,
                                             eps=eps, drift=drift)  # fmt: skip
        if not ok:
            failures.append(f"alpha~ = {a:.3g}: {prob.status}, not verified: {why}")
            return math.inf
        ev = ShiftedEvidence(eps=float(eps), P=P, alpha=a / eps, t=tuple(map(float, t)), s=tuple(map(float, sp)),
                             tau=tuple(map(float, ta)), lam=tuple(map(float, lam_o)), mu=mu_o, ell=ell,
                             margin=margin)  # fmt: skip
        tried[a] = ev
        return math.sqrt(ell * float(np.linalg.inv(P)[0, 0]))

    scan_alpha(at, slow)
    found = [ev for ev in tried.values() if ev is not None]
    best = min(found, key=lambda ev: ev.ell * float(np.linalg.inv(ev.P)[0, 0])) if found else None
    return best, failures


def deviation_extents(ev: ShiftedEvidence, k: Sequence[float], l: Sequence[float], S: float,
                      level: float | None = None) -> dict[str, float]:  # fmt: skip
    """What the set {V <= level} (default: its ell) bounds, with the equilibrium's share (module docstring).

    Returns ``x1`` (rad, ||x1|| <= the deviation's extent + |zeta_1| S), ``x2``, ``e2``, ``x2_hat`` (rad/s: ||x2||,
    ||x2 - x2_hat|| and ||x2_hat|| with the equilibrium's e2 = zeta_4 s), ``u_dev`` (rad/s^2, ||u - u*||) and the
    deviation's own ``x1_dev`` (rad).
    """
    L = ev.ell if level is None else level
    Pinv = np.linalg.inv(ev.P)
    z = zeta(k, l, ev.eps)
    kap = command_row(k, ev.eps)

    def ext(c: np.ndarray) -> float:
        return math.sqrt(max(L * float(c @ Pinv @ c), 0.0))

    e = np.eye(4)
    x1_dev = ext(e[0])
    return {"x1": x1_dev + abs(z[0]) * S, "x1_dev": x1_dev, "x2": ext(e[1]), "e2": ext(e[3]) + abs(z[3]) * S,
            "x2_hat": ext(e[1] - e[3]) + abs(z[3]) * S, "u_dev": ext(kap)}
