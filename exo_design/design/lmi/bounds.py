"""What the verified LMI evidence bounds: the ultimate sets of V for a bias v (and gamma ||u||), and the
simulated worst case of admissible deltas to compare them with.

The evidence comes from :mod:`exo_design.design.lmi` (and is checked again here before any bound is
drawn from it); :mod:`exo_design.design.guarantee` and the certificate's ``lmi`` section
(:mod:`exo_design.design.lmi.section`) use these bounds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from .blocks import STRICTNESS, _definite
from .problem import B_DELTA, LmiEvidence, _lmi_blocks, check_evidence, closed_loop, command_row


def tracking_bound(ev: LmiEvidence, *, k: Sequence[float], l: Sequence[float], c: float,
                   rho_min: float, rho_max: float, v: float, coordinate: int = 0,
                   gamma: float = 0.0) -> float:  # fmt: skip
    """The eventual bound on |xi_coordinate| (rad for x1), the smallest over the weightings of :func:`ultimate_set`."""
    sets = _ultimate_sets(ev, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, v=v, gamma=gamma)
    return min((x[coordinate] for x in sets), default=math.inf)


def ultimate_set(ev: LmiEvidence, *, k: Sequence[float], l: Sequence[float], c: float, rho_min: float,
                 rho_max: float, v: float, gamma: float = 0.0) -> tuple[float, float, float, float, float]:  # fmt: skip
    """The ultimate sublevel set of V (of the weighting with the smallest |x1| extent): see :func:`_ultimate_sets`."""
    sets = _ultimate_sets(ev, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, v=v, gamma=gamma)
    return min(sets, key=lambda x: x[0], default=(math.inf,) * 5)  # type: ignore[return-value]


def _ultimate_sets(ev: LmiEvidence, *, k: Sequence[float], l: Sequence[float], c: float, rho_min: float,
                   rho_max: float, v: float, gamma: float = 0.0) -> list[tuple[float, ...]]:  # fmt: skip
    """The eventual bound on |x1| (rad) for the bias v > 0 of Assumption 1, from the same P.

    The verified LMI at a rho vertex gives, for every (xi, delta), with L = sum_j lambda_j and
    a = c (|x1| + |x2|) (the S-procedure's term is >= L a^2 by Young's inequality),
    V' <= -kappa sum_i w_i xi_i^2 + L (delta^2 - a^2), for any weights w > 0 and kappa > 0 with
    M <= -kappa diag(w, .) (a convex combination of the vertices keeps it, so it holds for a
    time-varying rho). With |delta| <= a + v, delta^2 - a^2 <= 2 a v + v^2, and with
    y = diag(w)^(1/2) xi, a <= c alpha |y|, alpha = sqrt(1/w_1 + 1/w_2)::

        V' <= -kappa |y|^2 + 2 L c alpha v |y| + L v^2 < 0   for |y| > r = v (L c alpha + sqrt(L^2 c^2 alpha^2
                                                                               + kappa L)) / kappa.

    So every trajectory ends in the sublevel set V <= lambda_max(P~) r^2, P~ = W^(-1/2) P W^(-1/2)
    (the smallest holding the ball), where |x1| <= r sqrt(lambda_max(P~) (P~^-1)_11 / w_1). Two
    weightings are tried and the smaller bound is kept: w = 1 (kappa: a float64 lower bound on
    -lambda_max(M)) and the Jacobi weights w_i = -M_ii of :func:`_definite` (kappa: its margin less
    the rounding allowance), whose bound shrinks with eps like the loop's response (the
    equilibrated coordinates are the high-gain ones). That is the certified form of the paper's
    "tunable bound", linear in v. For five joints the same holds for ||x1|| with the joint-space
    norms (P = I_5 kron P1).

    With a gamma ||u|| term (derived premises, ``gamma`` > 0; the evidence then carries the splits
    s_j), a = c |x1| + c |x2| + gamma |u| and u = kappa . xi give a <= ||g / sqrt(w)|| |y| with
    g = (c + gamma |kappa_1|, c + gamma |kappa_2|, gamma |kappa_3|, gamma |kappa_4|), which replaces
    c alpha above; the rest is unchanged.

    Returns
    -------
    list of tuple of float
        Per weighting: the sublevel set's extents in |x1| (rad), |x2| (rad/s), |e1|, |e2|, and its
        level lambda_max(P~) r^2 of V.

    Raises
    ------
    ValueError
        When the evidence does not verify (a bound from unverified evidence is no bound).
    """
    ok, _, why = check_evidence(ev.P, ev.t, ev.lam, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, eps=ev.eps,
                                gamma=gamma, s=ev.s or None)  # fmt: skip
    if not ok:
        raise ValueError(f"the evidence at eps = {ev.eps:g} does not verify: {why}")
    P, t, lam = ev.P, np.asarray(ev.t), np.asarray(ev.lam)
    sv = np.asarray(ev.s) if gamma > 0 else None
    blocks = [_lmi_blocks(P, t, lam, k, l, c, rho, ev.eps, sv, gamma) for rho in (rho_min, rho_max)]
    # a = c |x1| + c |x2| + gamma |u| <= g . |xi| (u = kappa . xi)
    g = np.array([c, c, 0.0, 0.0]) + gamma * np.abs(command_row(k, ev.eps))
    L = float(lam.sum())
    candidates = [(np.ones(4), min(_definite(M, E, -1.0)[1] for M, E in blocks))]
    kappa, w = math.inf, np.full(4, math.inf)
    for M, E in blocks:
        A = -0.5 * (M + M.T)
        d = np.diag(A).copy()
        wd = 1.0 / np.sqrt(d)
        As, Es = wd[:, None] * A * wd[None, :], wd[:, None] * E * wd[None, :]
        scale = float(np.linalg.norm(Es, 2) + np.linalg.norm(As, 2))
        kappa = min(kappa, float(np.linalg.eigvalsh(As)[0]) - STRICTNESS * scale)
        w = np.minimum(w, d[:4])
    candidates.append((w, kappa))
    out: list[tuple[float, ...]] = []
    Pinv = np.linalg.inv(P)
    for w, kap in candidates:
        if not kap > 0:
            continue
        ga = float(np.linalg.norm(g / np.sqrt(w)))  # a <= ga |y|, y = diag(w)^(1/2) xi
        r = v * (L * ga + math.sqrt(L**2 * ga**2 + kap * L)) / kap
        iw = 1.0 / np.sqrt(w)
        level = r**2 * float(np.linalg.eigvalsh(iw[:, None] * P * iw[None, :])[-1])  # V on the ball |y| <= r
        out.append((*(math.sqrt(level * float(Pinv[i, i])) for i in range(4)), level))
    return out


def worst_case_response(k: Sequence[float], l: Sequence[float], *, c: float, rho_min: float, rho_max: float,
                        v: float, eps: float, samples: int = 400, gamma: float = 0.0) -> float:  # fmt: skip
    """The largest |x1| (rad) of the simulated linear loop under the worst constant admissible deltas.

    The deltas delta = c (s1 x1 + s2 x2) + gamma s3 u + s0 v with s0, ..., s3 = +-1 are admissible
    (|delta| <= c (|x1| + |x2|) + gamma |u| + v, u = kappa . xi). From xi = 0, at each rho vertex and each
    sign pattern for which the loop is stable, the run xi(t) = (A^-1 (e^{A t} - I)) b s0 v (A = A_cl +
    b (c (s1, s2, 0, 0) + gamma s3 kappa)) is simulated exactly (matrix exponential of the augmented
    system, ``samples`` steps over 30 time constants of the slowest pole), and the largest |x1(t)| is
    kept: what an admissible delta actually reaches, a lower bound on the class's worst case, to compare
    a certified bound with.
    """
    from scipy.linalg import expm

    worst = 0.0
    kap = command_row(k, eps)
    signs = itertools.product((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0) if gamma > 0 else (0.0,))
    for s1, s2, s3 in signs:
        for rho in (rho_min, rho_max):
            A = closed_loop(k, l, rho, eps) + np.outer(B_DELTA, c * np.array([s1, s2, 0.0, 0.0]) + gamma * s3 * kap)
            slow = -float(np.linalg.eigvals(A).real.max())
            if not slow > 0:
                continue
            h = 30.0 / slow / samples
            aug = np.zeros((5, 5))
            aug[:4, :4], aug[:4, 4] = A, B_DELTA * v
            step = expm(aug * h)
            z = np.zeros(5)
            z[4] = 1.0
            for _ in range(samples):
                z = step @ z
                worst = max(worst, abs(float(z[0])))  # s0 = -1 mirrors the run: the same |x1|
    return worst
