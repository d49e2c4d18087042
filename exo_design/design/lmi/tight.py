"""Evidence for the guarantee: the invariant ellipsoid of smallest x1 extent at one eps (a second SDP).

The decay-margin LMI (:mod:`exo_design.design.lmi`) proves quadratic stability; its P is chosen for the
margin, not for the set it leaves the state in, and the ultimate bound drawn from it
(:func:`~exo_design.design.lmi.bounds.tracking_bound`) is 25 to 325 times the simulated worst case. This
module computes P for the bound itself. With the premise ||delta|| <= a + v, a = c (||x1|| + ||x2||) +
gamma ||u|| (u = kappa . xi), and for every tau > 0 (Young) delta^2 <= (1 + tau) a^2 + (1 + 1/tau) v^2,
where a^2 <= xi^T D(t, s) xi (:func:`~exo_design.design.lmi.problem._s_procedure`, one multiplier). If, at both
rho vertices, with alpha > 0 and multipliers lambda_j >= 0 of the grid (t_j, s_j, tau_j)::

    [A_cl^T P + P A_cl + alpha P + sum_j lambda_j (1 + tau_j) D(t_j, s_j),   P b          ]
    [b^T P,                                                                  -sum_j lambda_j] < 0,

then, for every admissible delta, V' + alpha V < Lambda delta^2 - sum_j lambda_j (1 + tau_j) a^2 <=
sum_j lambda_j (1 + 1/tau_j) v^2, so V' <= -alpha (V - ell) with ell = v^2 sum_j lambda_j (1 + 1/tau_j) /
alpha: the set V <= ell is invariant and attracts every trajectory (V <= max(V(0), ell) at all times).
Its extents are sqrt(ell (P^-1)_ii). A convex combination of the vertices keeps the inequality, so a
time-varying rho in the interval is covered; for n joints P = I_n kron P holds with the joint-space norms,
as for the decay LMI.

The SDP. In the coordinates z_hat = S xi / (eps^2 v), S = diag(1, eps, 1, eps), and the time eps t, the
loop is A_cl(rho, 1), delta / v enters through b, and the bias is 1: with Q = (eps^2 v)^2 S^-1 P S^-1,
alpha~ = eps alpha and lambda~_j = eps v^2 lambda_j the conditions read (d11_j, d22_j, dk_j as in
:func:`~exo_design.design.lmi.problem._problem_gamma`)::

    [A~^T Q + Q A~ + alpha~ Q + sum_j lambda~_j (1 + tau_j) (diag(d11_j, d22_j, 0, 0) + dk_j k~ k~^T),  Q b ]
    [b^T Q,                                                                                  -sum lambda~_j] < 0,
    alpha~ >= sum_j lambda~_j (1 + 1/tau_j),      minimise beta with [[Q, e_1], [e_1^T, beta]] >= 0,

so that the x1 extent of {V <= ell} is at most eps^2 v sqrt(beta). alpha~ multiplies Q: it is a parameter,
scanned over a geometric grid (the SDP is convex for each); the best verified point is kept. Nothing the
solver says is trusted: P, alpha and the multipliers are mapped back to the original coordinates and the
block is checked in float64 by :func:`~exo_design.design.lmi.blocks._definite`, and ell is recomputed from them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from .blocks import EvidenceJSON, Margins, inputs_problem, level, sdp_block, sdp_diagonal, vertex_block
from .problem import B_DELTA, R_GRID, S_GRID, _s_procedure, closed_loop
from .solver import solve_quietly

#: The splits tau_j of (a + v)^2 <= (1 + tau) a^2 + (1 + 1/tau) v^2 (each paired with every t and s of the grids).
TAU_GRID: tuple[float, ...] = (0.03, 0.3, 3.0)
#: Scan points of alpha~ = eps alpha over (1e-3, 2) times the slowest rate of the loop A_cl(rho, 1), then
#: golden-section steps around the best of them (the x1 extent is a smooth function of alpha~ where feasible).
ALPHA_POINTS = 4
REFINE = 4
#: The strictness asked of the solver, relative to the normalised problem's unit scale (the float64 check is
#: the proof; this only keeps the solver's answer off the boundary).
SLACK = 1e-5


@dataclass(frozen=True)
class TightEvidence(EvidenceJSON):
    """A verified invariant ellipsoid {xi^T P xi <= ell} at one eps (original coordinates, per joint).

    Attributes
    ----------
    eps : float
    P : numpy.ndarray
        4 x 4, state order (x1, x2, e1, e2).
    alpha : float
        Decay rate of V - ell outside the set (1/s).
    t, s, tau, lam : tuple of float
        The multipliers and their Young parameters.
    ell : float
        The level, v^2 sum_j lambda_j (1 + 1/tau_j) / alpha (recomputed by :func:`check_tight`).
    margin : float
        The smallest relative margin of the float64 checks (> STRICTNESS).
    """

    eps: float
    P: np.ndarray
    alpha: float
    t: tuple[float, ...]
    s: tuple[float, ...]
    tau: tuple[float, ...]
    lam: tuple[float, ...]
    ell: float
    margin: float

    def extents(self) -> tuple[float, float, float, float]:
        """sqrt(ell (P^-1)_ii): the set's extents in |x1| (rad), |x2| (rad/s), |e1| (rad), |e2| (rad/s)."""
        Pinv = np.linalg.inv(self.P)
        return tuple(math.sqrt(self.ell * max(float(Pinv[i, i]), 0.0)) for i in range(4))  # type: ignore[return-value]


def check_tight(P: Any, alpha: float, t: Sequence[float], s: Sequence[float], tau: Sequence[float],
                lam: Sequence[float], *, k: Sequence[float], l: Sequence[float], c: float, gamma: float, v: float,
                rho_min: float, rho_max: float, eps: float) -> tuple[bool, float, float, str]:  # fmt: skip
    """Check a claimed invariant ellipsoid in float64, without a solver (module docstring).

    Returns
    -------
    ok : bool
    ell : float
        The level v^2 sum_j lambda_j (1 + 1/tau_j) / alpha, rounded up (inf when not ok).
    margin : float
        The smallest relative margin of P > 0 and of the two vertex blocks < 0.
    why : str
        What failed ("" when ok).
    """
    P = np.asarray(P, dtype=float)
    t, s, tau, lam = (np.asarray(x, dtype=float) for x in (t, s, tau, lam))
    problem = inputs_problem(P, {"t": t, "s": s, "tau": tau, "lambda": lam},
                             {"alpha": alpha, "eps": eps, "v": v, "c": c, "gamma": gamma},
                             positive=("t", "s", "tau", "alpha", "eps"), nonneg=("lambda",),
                             sign_words="expected t, s, tau, alpha, eps > 0 and lambda >= 0")  # fmt: skip
    if problem:
        return False, math.inf, -math.inf, problem
    P = 0.5 * (P + P.T)
    claim = Margins()
    claim.positive(P)
    D = _s_procedure(t, lam * (1.0 + tau), s if gamma > 0 else None, k, c, gamma, eps)
    Pb = P @ B_DELTA
    for rho in (rho_min, rho_max):
        claim.negative_at(rho, *vertex_block(P, closed_loop(k, l, rho, eps), alpha, D, [Pb], [-float(lam.sum())],
                                             columns_abs=[np.abs(P) @ np.abs(B_DELTA)]))  # fmt: skip
    if not claim.ok:
        return False, math.inf, claim.margin, claim.why
    ell = level(v, lam, tau, alpha, 4)
    if not (math.isfinite(ell) and ell > 0):
        return False, math.inf, claim.margin, "the level is not a positive finite number"
    return True, ell, claim.margin, ""


@cache
def _problem(m: int, capped: tuple[bool, bool, bool]) -> tuple[Any, ...]:
    """The normalised SDP (module docstring) with alpha~ and the design as parameters (built once; DPP)."""
    import cvxpy as cp

    Q = cp.Variable((4, 4), symmetric=True)
    lam = cp.Variable(m, nonneg=True)
    beta = cp.Variable()
    wk = cp.Variable(nonneg=True)  # sum lambda (1 + tau) dk: a variable of its own keeps the problem DPP
    alpha = cp.Parameter(nonneg=True)
    A_lo, A_hi = cp.Parameter((4, 4)), cp.Parameter((4, 4))
    d11, d22, dk = (cp.Parameter(m, nonneg=True) for _ in range(3))  # (1 + tau) times the gamma LMI's
    const = cp.Parameter(m, nonneg=True)  # 1 + 1/tau
    kk = cp.Parameter((4, 4), PSD=True)
    kt = cp.Parameter((4, 1))  # k~ (the command row in the normalised coordinates)
    caps = cp.Parameter(3, nonneg=True)  # squared caps on the x2, e2 and u extents (normalised; huge: none)
    b = B_DELTA.reshape(4, 1)
    unit = np.eye(4)
    cons = [wk == dk @ lam, alpha >= const @ lam, Q >> SLACK * np.eye(4),
            cp.bmat([[Q, unit[:, :1]], [unit[:1, :], cp.reshape(beta, (1, 1), order="C")]]) >> 0]  # fmt: skip
    for j, col in enumerate((unit[:, 1:2], unit[:, 3:4], kt)):  # extent_j^2 = col^T Q^-1 col <= caps_j
        if capped[j]:  # an absent cap is no constraint (a huge number would spoil the conditioning)
            cons.append(cp.bmat([[Q, col], [col.T, cp.reshape(caps[j], (1, 1), order="C")]]) >> 0)
    for A in (A_lo, A_hi):
        D = sdp_diagonal([d11 @ lam, d22 @ lam, None, None])
        cons.append(sdp_block([A.T @ Q, Q @ A, alpha * Q, wk * kk, D], [(Q @ b, b.T @ Q)], [-cp.sum(lam)])
                    << -SLACK * np.eye(5))  # fmt: skip
    prob = cp.Problem(cp.Minimize(beta), cons)
    return prob, Q, lam, beta, alpha, A_lo, A_hi, d11, d22, dk, const, kk, kt, caps


#: A squared cap above this (normalised units; the set's extents there are of order 1) cannot bind.
_LOOSE = 1e8


def solve_tight(k: Sequence[float], l: Sequence[float], *, c: float, gamma: float, v: float, rho_min: float,
                rho_max: float, eps: float, x2_max: float | None = None, e2_max: float | None = None,
                u_max: float | None = None) -> tuple[TightEvidence | None, list[str]]:  # fmt: skip
    """The verified invariant ellipsoid of smallest x1 extent at ``eps`` (module docstring), and the failures met.

    ``x2_max`` (rad/s), ``e2_max`` (rad/s) and ``u_max`` (rad/s^2), when given, cap the set's extents in
    ||x2||, ||x2 - x2_hat|| and ||u|| (the region of derived premises, and the command the actuators can
    deliver): [[Q, e_j], [e_j^T, cap_j^2]] >= 0 in the normalised coordinates. Returns (None, failures) when no
    alpha of the scan gives evidence that verifies (v <= 0 has no such set: the decay LMI's stability is the
    claim then).
    """

    failures: list[str] = []
    if not (v > 0 and math.isfinite(v) and eps > 0):
        return None, ["expected a finite bias v > 0"]
    splits = S_GRID if gamma > 0 else (1.0,)  # without a gamma term the split s plays no part
    grid = [(r, s_, ta) for r in R_GRID for s_ in splits for ta in TAU_GRID]
    r = np.array([g[0] for g in grid])
    sp = np.array([g[1] for g in grid])
    ta = np.array([g[2] for g in grid])
    sigma = eps**2 * v
    scale = (eps / sigma, eps / sigma, eps**2 / sigma)  # x2, e2 and u in the normalised coordinates
    if any(x is not None and not (x > 0 and math.isfinite(x)) for x in (x2_max, e2_max, u_max)):
        return None, ["a cap on the set's extents is not positive: no set can meet it"]
    # a cap far above the normalised unit cannot bind and would only spoil the conditioning: left out (dropping a
    # constraint only widens the search; whatever the set reaches is checked against the region afterwards)
    given = tuple(None if x is None or (x * f) ** 2 > _LOOSE else x
                  for x, f in zip((x2_max, e2_max, u_max), scale, strict=True))  # fmt: skip
    prob, Q, lam, _beta, alpha, A_lo, A_hi, d11, d22, dk, const, kk, ktp, caps = _problem(
        len(grid), tuple(x is not None for x in given))  # type: ignore[arg-type]
    A1, A2 = closed_loop(k, l, rho_min, 1.0), closed_loop(k, l, rho_max, 1.0)
    A_lo.value, A_hi.value = A1, A2
    fs = 1.0 + sp if gamma > 0 else np.ones_like(sp)
    d11.value = (1.0 + ta) * c**2 * fs * (eps**4 + eps**3 * r)
    d22.value = (1.0 + ta) * c**2 * fs * (eps**2 + eps**3 / r)
    dk.value = (1.0 + ta) * gamma**2 * (1.0 + 1.0 / sp) if gamma > 0 else np.zeros_like(sp)
    const.value = 1.0 + 1.0 / ta
    kt = np.array([k[0], k[1], -k[0], -k[1]])
    kk.value = np.outer(kt, kt)
    ktp.value = kt.reshape(4, 1)
    caps.value = np.array([1.0 if x is None else (x * f) ** 2 for x, f in zip(given, scale, strict=True)])
    slow = min(-float(np.linalg.eigvals(A).real.max()) for A in (A1, A2))
    if not slow > 0:
        return None, ["the loop is not stable at a rho vertex"]
    S = np.diag([1.0, eps, 1.0, eps])
    tried: dict[float, TightEvidence | None] = {}

    def at(a: float) -> float:
        """The verified x1 extent at alpha~ = a (inf: infeasible or not verified); the evidence kept in ``tried``."""
        alpha.value = a
        tried[a] = None
        err = solve_quietly(prob)
        if err is not None:
            failures.append(f"alpha~ = {a:.3g}: {err}")
            return math.inf
        if Q.value is None or lam.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
            return math.inf  # infeasible at this alpha: an answer, not a failure
        P = S @ np.asarray(Q.value) @ S / sigma**2
        P = 0.5 * (P + P.T)
        lam_o = np.maximum(np.asarray(lam.value).ravel(), 0.0) / (eps * v**2)
        t = r / eps
        ok, ell, margin, why = check_tight(P, a / eps, t, sp, ta, lam_o, k=k, l=l, c=c, gamma=gamma, v=v,
                                           rho_min=rho_min, rho_max=rho_max, eps=eps)  # fmt: skip
        if not ok:
            failures.append(f"alpha~ = {a:.3g}: {prob.status}, not verified: {why}")
            return math.inf
        ev = TightEvidence(eps=float(eps), P=P, alpha=a / eps, t=tuple(map(float, t)), s=tuple(map(float, sp)),
                           tau=tuple(map(float, ta)), lam=tuple(map(float, lam_o)), ell=ell, margin=margin)  # fmt: skip
        tried[a] = ev
        return ev.extents()[0]

    # a coarse geometric scan of alpha~, then golden-section steps in log alpha~ around its best point
    scan_alpha(at, slow)
    found = [ev for ev in tried.values() if ev is not None]
    return (min(found, key=lambda ev: ev.extents()[0]) if found else None), failures


def scan_alpha(at: Callable[[float], float], slow: float) -> None:
    """Minimise ``at(alpha~)`` (inf where infeasible): a geometric scan of :data:`ALPHA_POINTS` points over
    (1e-3, 2) times ``slow`` (the loop's slowest rate in the normalised time), then golden-section steps in
    log alpha~ around its best point (:data:`REFINE` evaluations in all). ``at`` keeps what it finds."""
    coarse = [float(x) for x in np.geomspace(1e-3 * slow, 2.0 * slow, ALPHA_POINTS)]
    vals = [at(x) for x in coarse]
    i = int(np.argmin(vals))
    if not math.isfinite(vals[i]):
        return
    lo, hi = math.log(coarse[max(i - 1, 0)]), math.log(coarse[min(i + 1, len(coarse) - 1)])
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = at(math.exp(x1)), at(math.exp(x2))
    for _ in range(REFINE - 2):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = at(math.exp(x1))
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = at(math.exp(x2))


def verify_tight(ev: TightEvidence, *, k: Sequence[float], l: Sequence[float], c: float, gamma: float, v: float,
                 rho_min: float, rho_max: float) -> TightEvidence | None:  # fmt: skip
    """``ev`` with its level and margin recomputed in float64, or None when it does not verify."""
    ok, ell, margin, _ = check_tight(ev.P, ev.alpha, ev.t, ev.s, ev.tau, ev.lam, k=k, l=l, c=c, gamma=gamma, v=v,
                                     rho_min=rho_min, rho_max=rho_max, eps=ev.eps)  # fmt: skip
    if not ok:
        return None
    return TightEvidence(eps=ev.eps, P=0.5 * (ev.P + ev.P.T), alpha=ev.alpha, t=ev.t, s=ev.s, tau=ev.tau, lam=ev.lam,
                         ell=ell, margin=margin)  # fmt: skip
