"""A certificate for the loop that runs: quadratic stability by an LMI, beside Lemma 1.

The closed loop of the paper's proof, per joint, in the state xi = (x1, x2, e1, e2) with the
observer error e = x - x_hat, the output y = x1 and the law u = K(eps) x_hat (eq. 3)::

    x' = A x + rho B u + B delta,        e' = (A + L(eps) C) e + (rho - 1) B u + B delta,

    A_cl(rho, eps) = [[0,               1,               0,                         0              ],
                      [rho k1/eps^2,    rho k2/eps,      -rho k1/eps^2,             -rho k2/eps     ],
                      [0,               0,               l1/eps,                    1              ],
                      [(rho-1) k1/eps^2, (rho-1) k2/eps, l2/eps^2 - (rho-1) k1/eps^2, -(rho-1) k2/eps]]

with delta entering through b = (0, 1, 0, 1). Assumption 1 with v = 0, |delta| <= c (|x1| + |x2|),
gives for every t > 0 the quadratic bound delta^2 <= c^2 ((1 + t) x1^2 + (1 + 1/t) x2^2)
(Young's inequality on 2 |x1| |x2|). The S-procedure with multipliers (t_j, lambda_j >= 0)
turns "V = xi^T P xi decreases for every admissible delta" into the LMI, for each rho vertex::

    [A_cl^T P + P A_cl + sum_j lambda_j c^2 diag(1 + t_j, 1 + 1/t_j, 0, 0),   P b          ]
    [b^T P,                                                                    -sum_j lambda_j] < 0,   P > 0.

One P for both vertices rho_min and rho_max covers every time-varying rho(t) in the interval
(A_cl is affine in rho, so the LMI holds on the segment between the vertices), and every rate
c' <= c (the constraint for c' is implied by the one for c).

Why one 4 x 4 P per joint loses nothing. The five-joint loop is I_5 kron A_cl in joint-major
order, Assumption 1 reads ||delta|| <= c (||x1|| + ||x2||) in the joint-space norms, and the
bound above becomes ||delta||^2 <= c^2 ((1 + t) ||x1||^2 + (1 + 1/t) ||x2||^2): every matrix of
the five-joint LMI is invariant under x -> (Q kron I_4) x for every orthogonal 5 x 5 Q (a
rotation of joint space maps admissible deltas to admissible ones). The LMI is convex in P, so
if some P works, so does its average over the orthogonal group, and by Schur's lemma that
average is I_5 kron P1 for a 4 x 4 P1. The five-joint LMI with P = I_5 kron P1 is then I_5 kron
(the per-joint LMI) after a permutation: the 4 x 4 problem is exactly as strong. (A rho that
differs between joints keeps the loop block diagonal; each block then needs its own rho in the
interval, which the vertices cover.)

Numerics. In the high-gain coordinates z = S xi, S = diag(1, eps, 1, eps), the loop is
A_cl(rho, 1) / eps; with P = S Q S, lambda_j = eps mu_j and t_j = r_j / eps the LMI is congruent
(up to the positive factor eps) to::

    [A_cl(rho,1)^T Q + Q A_cl(rho,1) + c^2 sum_j mu_j diag(eps^2 + eps r_j, 1 + eps/r_j, 0, 0),  eps Q b]
    [eps b^T Q,                                                                         -sum_j mu_j] < 0,

which is well conditioned for every eps; cvxpy solves it with Clarabel (SCS as a fallback)
with eps a parameter, so one canonicalisation serves every eps. A solver's status is never
trusted: P and the lambda_j are mapped back to the original coordinates and every block is
checked in float64 by its eigenvalues, with the strictness margin :data:`STRICTNESS`.

With derived premises (:mod:`exo_design.design.premises`) delta also carries gamma ||u||, u = kappa . xi:
:func:`_problem_gamma` adds it with a split of each multiplier. What the evidence bounds is in
:mod:`exo_design.design.lmi.bounds`, the certificate's section in :mod:`exo_design.design.lmi.section`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from .blocks import Margins, inputs_problem, sdp_block, sdp_diagonal, vertex_block
from .solver import solve_quietly

#: The multipliers' t_j = r_j / eps (eps * t_j is what the high-gain coordinates see).
R_GRID: tuple[float, ...] = (1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3)
B_DELTA = np.array([0.0, 1.0, 0.0, 1.0])
SCS_MAX_ITERS = 5000  # the fallback solver's cap (SCS is slow and often inaccurate here; its answer is checked)


def closed_loop(k: Sequence[float], l: Sequence[float], rho: float, eps: float) -> np.ndarray:
    """A_cl(rho, eps) of the module docstring (4 x 4, 1/s), state (x1, x2, e1, e2) of one joint."""
    k1, k2 = k[0] / eps**2, k[1] / eps
    l1, l2 = l[0] / eps, l[1] / eps**2
    r1 = rho - 1.0
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [rho * k1, rho * k2, -rho * k1, -rho * k2],
        [0.0, 0.0, l1, 1.0],
        [r1 * k1, r1 * k2, l2 - r1 * k1, -r1 * k2],
    ])  # fmt: skip


@dataclass(frozen=True)
class LmiEvidence:
    """A verified solution of the LMI at one eps: P (original coordinates) and the multipliers.

    Attributes
    ----------
    eps : float
    P : numpy.ndarray
        4 x 4, state order (x1, x2, e1, e2) of one joint.
    t, lam : tuple of float
        The multipliers (t_j, lambda_j).
    margin : float
        The smallest relative margin of the float64 eigenvalue checks (> STRICTNESS).
    """

    eps: float
    P: np.ndarray
    t: tuple[float, ...]
    lam: tuple[float, ...]
    margin: float
    s: tuple[float, ...] = ()  # with a gamma ||u|| term: the split (1 + s_j) / (1 + 1/s_j) of each multiplier

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LmiEvidence:
        """The inverse of :meth:`to_dict` (for entries already checked: a certificate's own)."""
        mult = d["multipliers"]
        return cls(eps=float(d["eps"]), P=np.asarray(d["P"], dtype=float), t=tuple(float(m["t"]) for m in mult),
                   lam=tuple(float(m["lambda"]) for m in mult), margin=float(d["margin"]),
                   s=tuple(float(m["s"]) for m in mult if "s" in m))  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: ``{"eps", "P", "multipliers": [{"t", "lambda"(, "s")}], "margin"}``."""
        mult = [{"t": t, "lambda": lam} for t, lam in zip(self.t, self.lam, strict=True)]
        for m, x in zip(mult, self.s, strict=False):
            m["s"] = x
        return {"eps": self.eps, "P": self.P.tolist(), "multipliers": mult, "margin": self.margin}


def command_row(k: Sequence[float], eps: float) -> np.ndarray:
    """kappa with u = kappa . xi (u = K(eps) x_hat, x_hat = x - e): (k1/eps^2, k2/eps, -k1/eps^2, -k2/eps)."""
    return np.array([k[0] / eps**2, k[1] / eps, -k[0] / eps**2, -k[1] / eps])


def _s_procedure(t: np.ndarray, lam: np.ndarray, s: np.ndarray | None, k: Sequence[float], c: float, gamma: float,
                 eps: float) -> np.ndarray:  # fmt: skip
    """The S-procedure's quadratic form in xi: sum_j lambda_j bounds of (c |x1| + c |x2| + gamma |u|)^2.

    (a + b + g)^2 <= (1 + s)((1 + t) a^2 + (1 + 1/t) b^2) + (1 + 1/s) g^2 for every t, s > 0; without
    a gamma term the factor (1 + s) is 1 (s = infinity).
    """
    fs = np.ones_like(t) if s is None else 1.0 + s
    D = np.zeros((4, 4))
    D[0, 0] = c**2 * float(np.sum(lam * fs * (1.0 + t)))
    D[1, 1] = c**2 * float(np.sum(lam * fs * (1.0 + 1.0 / t)))
    if s is not None and gamma > 0:
        kap = command_row(k, eps)
        D += gamma**2 * float(np.sum(lam * (1.0 + 1.0 / s))) * np.outer(kap, kap)
    return D


def _lmi_blocks(P: np.ndarray, t: np.ndarray, lam: np.ndarray, k: Sequence[float], l: Sequence[float], c: float,
                rho: float, eps: float, s: np.ndarray | None = None,
                gamma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The LMI's 5 x 5 matrix at one rho vertex (original coordinates), and the magnitudes of its terms."""
    D = _s_procedure(t, lam, s, k, c, gamma, eps)
    return vertex_block(P, closed_loop(k, l, rho, eps), 0.0, D, [P @ B_DELTA], [-float(lam.sum())],
                        columns_abs=[np.abs(P) @ np.abs(B_DELTA)])  # fmt: skip


def check_evidence(P: Any, t: Sequence[float], lam: Sequence[float], *, k: Sequence[float], l: Sequence[float],
                   c: float, rho_min: float, rho_max: float, eps: float, gamma: float = 0.0,
                   s: Sequence[float] | None = None) -> tuple[bool, float, str]:  # fmt: skip
    """Check a claimed solution of the LMI in float64 by eigenvalues, without a solver.

    P > 0 and, at both rho vertices, the 5 x 5 block of the module docstring < 0, each decided by
    :func:`~.blocks._definite`: the relative margin of the equilibrated matrix must exceed
    :data:`STRICTNESS` (1e-9, some 10^6 units of roundoff: far above the rounding of the 4 x 4
    products and of the eigenvalue solver, so a passed check is not an artefact of rounding).

    Returns
    -------
    ok : bool
    margin : float
        The smallest relative margin over P and the two vertex blocks (ok: above STRICTNESS).
    why : str
        What failed ("" when ok).
    """
    P = np.asarray(P, dtype=float)
    t, lam = np.asarray(t, dtype=float), np.asarray(lam, dtype=float)
    if P.shape != (4, 4) or t.shape != lam.shape or t.ndim != 1 or t.size == 0:
        return False, -math.inf, "expected P 4 x 4 and matching lists of t and lambda"
    sv = None
    if gamma > 0:  # a gamma ||u|| term needs the split s_j of every multiplier
        if s is None or len(s) != t.size:
            return False, -math.inf, "expected a multiplier split s for every multiplier (the premise has gamma > 0)"
        sv = np.asarray(s, dtype=float)
        if not (np.isfinite(sv).all() and (sv > 0).all()):
            return False, -math.inf, "expected finite s > 0"
    problem = inputs_problem(P, {"t": t, "lambda": lam}, {"eps": eps}, positive=("t", "eps"), nonneg=("lambda",),
                             sign_words="expected t > 0, lambda >= 0 and eps > 0")  # fmt: skip
    if problem:
        return False, -math.inf, problem
    P = 0.5 * (P + P.T)
    claim = Margins()
    claim.positive(P)
    for rho in (rho_min, rho_max):
        claim.negative_at(rho, *_lmi_blocks(P, t, lam, k, l, c, rho, eps, sv, gamma), what="the LMI block")
    return claim.ok, claim.margin, claim.why


@cache
def _problem(n_mult: int, solver_form: int) -> tuple[Any, ...]:
    """The cvxpy problem in the high-gain coordinates, with eps and the design as parameters (built once)."""
    import cvxpy as cp

    Q = cp.Variable((4, 4), symmetric=True)
    mu = cp.Variable(n_mult, nonneg=True)
    s = cp.Variable()
    A_lo, A_hi = cp.Parameter((4, 4)), cp.Parameter((4, 4))
    e1 = cp.Parameter(nonneg=True)  # eps
    d11 = cp.Parameter(n_mult, nonneg=True)  # c^2 (eps^2 + eps r_j)
    d22 = cp.Parameter(n_mult, nonneg=True)  # c^2 (1 + eps / r_j)
    b = B_DELTA.reshape(4, 1)
    cons = [mu >= 0]
    for A in (A_lo, A_hi):
        N = sdp_block([A.T @ Q, Q @ A, sdp_diagonal([d11 @ mu, d22 @ mu, None, None])], [e1 * (Q @ b)],
                      [-cp.sum(mu)])  # fmt: skip
        # form 0: trace(Q) = 1, maximise the common margin s; form 1: Q >= I, minimise the largest eigenvalue bound
        # s of the blocks (s < 0: feasible)
        cons.append(N << (-s if solver_form == 0 else s) * np.eye(5))
    if solver_form == 0:
        cons += [Q >> s * np.eye(4), cp.trace(Q) == 1, cp.sum(mu) <= 1e6]
        prob = cp.Problem(cp.Maximize(s), cons)
    else:
        cons += [Q >> np.eye(4), cp.trace(Q) <= 1e6, cp.sum(mu) <= 1e8]
        prob = cp.Problem(cp.Minimize(s), cons)
    return prob, Q, mu, s, A_lo, A_hi, e1, d11, d22


#: The splits s_j of the multipliers when the premise has a gamma ||u|| term (each paired with every r of R_GRID).
S_GRID: tuple[float, ...] = (0.1, 1.0, 10.0)


@cache
def _problem_gamma(n_r: int, n_s: int, solver_form: int) -> tuple[Any, ...]:
    """The LMI with a gamma ||u|| term, in the high-gain coordinates z = S xi with delta scaled by 1 / eps^2.

    With P = S Q S, lambda_j = eps^3 nu_j and t_j = r_j / eps the block times eps is::

        [A~^T Q + Q A~ + c^2 diag(sum nu (1 + s)(eps^4 + eps^3 r), sum nu (1 + s)(eps^2 + eps^3 / r), 0, 0)
                       + gamma^2 sum nu (1 + 1/s) k~ k~^T,                                     Q b]
        [b^T Q,                                                                               -sum nu] < 0,

    A~ = A_cl(rho, 1), k~ = (k1, k2, -k1, -k2): the gamma term, like rho, does not fade with eps.
    """
    import cvxpy as cp

    m = n_r * n_s
    Q = cp.Variable((4, 4), symmetric=True)
    nu = cp.Variable(m, nonneg=True)
    s = cp.Variable()
    A_lo, A_hi = cp.Parameter((4, 4)), cp.Parameter((4, 4))
    d11, d22 = cp.Parameter(m, nonneg=True), cp.Parameter(m, nonneg=True)
    dk = cp.Parameter(m, nonneg=True)  # gamma^2 (1 + 1/s_j)
    kk = cp.Parameter((4, 4), PSD=True)  # k~ k~^T
    b = B_DELTA.reshape(4, 1)
    w = cp.Variable(nonneg=True)  # gamma^2 sum nu (1 + 1/s): a variable of its own keeps the problem DPP
    cons = [w == dk @ nu]
    for A in (A_lo, A_hi):
        N = sdp_block([A.T @ Q, Q @ A, w * kk, sdp_diagonal([d11 @ nu, d22 @ nu, None, None])], [Q @ b],
                      [-cp.sum(nu)])  # fmt: skip
        cons.append(N << (-s if solver_form == 0 else s) * np.eye(5))
    if solver_form == 0:
        cons += [Q >> s * np.eye(4), cp.trace(Q) == 1, cp.sum(nu) <= 1e6]
        prob = cp.Problem(cp.Maximize(s), cons)
    else:
        cons += [Q >> np.eye(4), cp.trace(Q) <= 1e6, cp.sum(nu) <= 1e8]
        prob = cp.Problem(cp.Minimize(s), cons)
    return prob, Q, nu, s, A_lo, A_hi, d11, d22, dk, kk


def _solve_gamma(k: Sequence[float], l: Sequence[float], c: float, rho_min: float, rho_max: float, eps: float,
                 gamma: float) -> LmiAttempt:  # fmt: skip
    """:func:`solve_lmi` for a premise with a gamma ||u|| term (:func:`_problem_gamma`), verified the same way."""
    r = np.repeat(np.asarray(R_GRID), len(S_GRID))
    sp_ = np.tile(np.asarray(S_GRID), len(R_GRID))
    t = r / eps
    kt = np.array([k[0], k[1], -k[0], -k[1]])
    def setup(form: int) -> tuple[Any, Any, Any, Any]:
        prob, Q, nu, s, A_lo, A_hi, d11, d22, dk, kk = _problem_gamma(len(R_GRID), len(S_GRID), form)
        A_lo.value, A_hi.value = closed_loop(k, l, rho_min, 1.0), closed_loop(k, l, rho_max, 1.0)
        d11.value = c**2 * (1.0 + sp_) * (eps**4 + eps**3 * r)
        d22.value = c**2 * (1.0 + sp_) * (eps**2 + eps**3 / r)
        dk.value = gamma**2 * (1.0 + 1.0 / sp_)
        kk.value = np.outer(kt, kt)
        return prob, Q, nu, s

    return _attempts(setup, eps**3, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, eps=eps, t=t, gamma=gamma,
                     s_split=sp_)


def _attempts(setup: Any, lam_scale: float, *, k: Sequence[float], l: Sequence[float], c: float, rho_min: float,
              rho_max: float, eps: float, t: np.ndarray, gamma: float = 0.0,
              s_split: np.ndarray | None = None) -> LmiAttempt:  # fmt: skip
    """The solvers in turn (Clarabel with the trace normalisation, Clarabel with Q >= I, SCS capped at
    :data:`SCS_MAX_ITERS`) on the problem ``setup(form)`` returns (problem, Q, multipliers, s): the first
    solution that :func:`check_evidence` verifies in the original coordinates (P = S Q S, lambda = lam_scale
    times the multipliers) is the evidence, and every failure is recorded. A solver that reports no strictly
    feasible point (an optimal margin s <= 0) ends the attempt: a negative answer can only withhold a
    certificate, never make one."""
    failures: list[str] = []
    for form, solver, opts in ((0, "CLARABEL", {}), (1, "CLARABEL", {}), (0, "SCS", {"max_iters": SCS_MAX_ITERS})):
        prob, Q, mult, s = setup(form)
        err = solve_quietly(prob, solver, **opts)
        if err is not None:
            failures.append(f"{solver} (form {form}): {err}")
            continue
        if Q.value is None or mult.value is None or s.value is None:
            failures.append(f"{solver} (form {form}): {prob.status}")
            continue
        infeasible = s.value <= 0 if form == 0 else s.value >= 0
        if prob.status == "optimal" and infeasible:  # a negative answer: it can only withhold a certificate
            return LmiAttempt(eps=float(eps), evidence=None, failures=tuple(failures), infeasible=True)
        S = np.diag([1.0, eps, 1.0, eps])
        P = S @ np.asarray(Q.value) @ S
        lam = lam_scale * np.maximum(np.asarray(mult.value).ravel(), 0.0)
        ok, margin, why = check_evidence(P, t, lam, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, eps=eps,
                                         gamma=gamma, s=s_split)  # fmt: skip
        if ok:
            split = () if s_split is None else tuple(float(x) for x in s_split)
            ev = LmiEvidence(eps=float(eps), P=0.5 * (P + P.T), t=tuple(float(x) for x in t),
                             lam=tuple(float(x) for x in lam), margin=margin, s=split)  # fmt: skip
            return LmiAttempt(eps=float(eps), evidence=ev, failures=tuple(failures))
        failures.append(f"{solver} (form {form}): {prob.status}, not verified: {why}")
    return LmiAttempt(eps=float(eps), evidence=None, failures=tuple(failures))


@dataclass(frozen=True)
class LmiAttempt:
    """One solve at one eps: the evidence when it verified, else why not."""

    eps: float
    evidence: LmiEvidence | None
    failures: tuple[str, ...] = field(default=())
    infeasible: bool = False  # the solver found no strictly feasible point (an answer, not a failure)

    @property
    def status(self) -> str:
        """"verified", "infeasible" (the solver's negative answer) or "failed" (no usable answer)."""
        return "verified" if self.evidence is not None else ("infeasible" if self.infeasible else "failed")


def solve_lmi(k: Sequence[float], l: Sequence[float], c: float, rho_min: float, rho_max: float,
              eps: float, gamma: float = 0.0) -> LmiAttempt:  # fmt: skip
    """Solve the LMI at ``eps`` and verify the solution in float64; never trusts a solver's status.

    Tries Clarabel with the trace normalisation, then Clarabel with Q >= I, then SCS (capped at
    :data:`SCS_MAX_ITERS` iterations); the first solution that passes :func:`check_evidence` is
    returned, and every failure is recorded. A solver that reports no strictly feasible point (an
    optimal margin s <= 0) ends the attempt: a negative answer can only withhold a certificate,
    never make one.
    """
    if gamma > 0:
        return _solve_gamma(k, l, c, rho_min, rho_max, eps, gamma)
    r = np.asarray(R_GRID)

    def setup(form: int) -> tuple[Any, Any, Any, Any]:
        prob, Q, mu, s, A_lo, A_hi, e1, d11, d22 = _problem(r.size, form)
        A_lo.value, A_hi.value = closed_loop(k, l, rho_min, 1.0), closed_loop(k, l, rho_max, 1.0)
        e1.value = eps
        d11.value = c**2 * (eps**2 + eps * r)
        d22.value = c**2 * (1.0 + eps / r)
        return prob, Q, mu, s

    return _attempts(setup, eps, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, eps=eps, t=r / eps)


@dataclass(frozen=True)
class LmiScan:
    """eps*_LMI and how it was found.

    Attributes
    ----------
    eps_star : float
        The largest eps of the scan below which every tried eps verified (0: none did).
    resolution : float
        Relative resolution of the bisection: the first failure lies within eps_star (1, 1 + resolution].
    scanned : tuple of (float, str)
        Every eps tried and its :attr:`LmiAttempt.status` ("verified", "infeasible", "failed").
    failures : tuple of (float, str)
        Every solver failure met (eps, what), including those a retry mended (a solver's answer
        "no strictly feasible point" is not a failure: it is the scan's "infeasible").
    evidence : LmiEvidence or None
        The verified solution at eps_star.
    """

    eps_star: float
    resolution: float
    scanned: tuple[tuple[float, str], ...]
    failures: tuple[tuple[float, str], ...]
    evidence: LmiEvidence | None


def eps_star_lmi(k: Sequence[float], l: Sequence[float], c: float, rho_min: float, rho_max: float,
                 eps_max: float, *, points: int = 12, resolution: float = 1e-3,
                 gamma: float = 0.0) -> LmiScan:  # fmt: skip
    """The first eps at which the verified LMI fails: a log scan up to ``eps_max``, then bisection.

    Parameters
    ----------
    eps_max : float
        The top of the scan (the linear-loop limit: no certificate for the class passes it).
    points : int
        Scan points over [eps_max / 1e3, eps_max], geometric.
    resolution : float
        Relative width at which the bisection stops.
    """
    grid = np.geomspace(eps_max * 1e-3, eps_max, points)
    scanned: list[tuple[float, str]] = []
    failures: list[tuple[float, str]] = []
    last_ok: LmiAttempt | None = None
    first_bad: float | None = None

    def attempt(e: float) -> LmiAttempt:
        a = solve_lmi(k, l, c, rho_min, rho_max, e, gamma)
        scanned.append((e, a.status))
        failures.extend((e, f) for f in a.failures)
        return a

    for e in grid:
        a = attempt(float(e))
        if a.evidence is not None:
            last_ok = a
        elif last_ok is not None:
            first_bad = float(e)
            break
    if last_ok is None:
        return LmiScan(0.0, resolution, tuple(scanned), tuple(failures), None)
    if first_bad is None:
        return LmiScan(last_ok.eps, resolution, tuple(scanned), tuple(failures), last_ok.evidence)
    lo, hi = last_ok, first_bad
    while hi / lo.eps - 1.0 > resolution:
        mid = math.sqrt(lo.eps * hi)
        a = attempt(mid)
        if a.evidence is not None:
            lo = a
        else:
            hi = mid
    return LmiScan(lo.eps, resolution, tuple(scanned), tuple(failures), lo.evidence)
