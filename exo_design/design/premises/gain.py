"""The command's gain as a positive definite matrix: a sound interval of the eigenvalues of M^-1 Mh.

The loop's command reaches the joints through rho M(q, K)^-1 Mh(q) (the plant's inertia with its constants K in
their box, the controller's nominal one). M^-1 Mh is similar to the symmetric M^(-1/2) Mh M^(-1/2), so its
eigenvalues are real and positive, and they lie in [a, b] exactly when

    Mh - a M >= 0   and   b M - Mh >= 0        (for every q of the box and K of the constants' box).

Both are affine in K: with M = M0 + sum_j s_j dK_j dM/dK_j (|s_j| <= 1), Weyl's inequality gives
lambda_min(Mh - a M) >= lambda_min(Mh - a M0) - a || sum_j |dK_j dM/dK_j| ||_2 (entrywise absolute values, the
constants' signs chosen independently per entry). On each cell of the grid the first is bounded below by the
smallest eigenvalue of the linearisation at the cell's vertices less the second-order remainder of the table
Mh - a M0 (its coefficients combined exactly, so that the near-equal inertias cancel), and the second above by the
entrywise sum of the pieces' node values and first-order steps plus one remainder. The certificate of a is the
check on every cell; a bisection finds the largest a (and the smallest b) that passes it.
"""

from __future__ import annotations

import math

import numpy as np

from .grid import _Grid, _unit_pieces
from .tables import _combine, _Table

__all__ = ["gain_interval", "GAIN_STEPS"]

#: Bisection steps of each end (the interval is sound at every step; this sets how close to the best it gets).
GAIN_STEPS = 8


def _pair(Th: _Table, wh: np.ndarray, T: _Table, w0: np.ndarray) -> _Table:
    """One table on the union of the two inertias' monomials with two layers, Mh and M0: weights (x, y) give
    x Mh + y M0 with every coefficient combined exactly."""
    first = _combine(Th, wh, T, 0.0 * w0)
    second = _combine(Th, 0.0 * wh, T, -w0)  # the same monomials in the same order (the sorted union)
    return _Table(exps=first.exps, coef=np.concatenate([first.coef, second.coef], axis=0))


def _box(grid: _Grid, T: _Table, dK: np.ndarray, n: int, d: np.ndarray) -> np.ndarray:
    """Per node, an upper bound over its cell of || D sum_j |dK_j dM/dK_j| D ||_2, D = diag(d) the node's scaling."""
    P = grid.P
    pieces = _unit_pieces(T, dK)
    if not pieces:  # no constants' box: nothing to charge
        return np.zeros(P)
    acc, rem, _ = grid.abs_pieces(pieces)
    scaled = acc.reshape(P, n, n) * d[:, :, None] * d[:, None, :]
    return np.linalg.norm(scaled, 2, axis=(1, 2)) + rem * (d**2).max(axis=1)


def _holds(grid: _Grid, pair: _Table, F: tuple[np.ndarray, np.ndarray], dF: tuple[np.ndarray, np.ndarray],
           w: np.ndarray, n: int, d: np.ndarray, box: np.ndarray) -> bool:  # fmt: skip
    """Whether D (w0 Mh + w1 M0) D - |w1| box_D > 0 on every cell, D = diag(d) the node's scaling.

    A cell passes by a lower bound of lambda_min over it: the node's smallest eigenvalue less the first-order steps'
    norm (Weyl) or, where that is not enough, the linearisation's smallest eigenvalue at the cell's vertices; less
    the second-order remainder of the exactly combined table (||D R D||_2 <= max d^2 ||R||_F).
    """
    P = grid.P
    L2, _ = grid.entry_bounds(pair, w)
    rem = grid.second(np.sqrt((L2**2).sum(axis=0))) if L2.size else 0.0
    need = rem * (d**2).max(axis=1) + abs(w[1]) * box  # what the lower bound of lambda_min must exceed
    scale = d[:, :, None] * d[:, None, :]
    Fw = (w[0] * F[0] + w[1] * F[1]).reshape(P, n, n) * scale
    low = np.linalg.eigvalsh(0.5 * (Fw + np.swapaxes(Fw, 1, 2)))[:, 0]
    dFw = w[0] * dF[0] + w[1] * dF[1]
    if grid.active:
        step = np.tensordot(grid.h, np.abs(dFw), axes=1).reshape(P, n, n) * scale
        low = low - np.linalg.norm(step, 2, axis=(1, 2))
    rest = np.nonzero(low <= need)[0]
    if rest.size == 0:
        return True
    if not grid.active:
        return False
    Fr = (w[0] * F[0] + w[1] * F[1])[rest]
    Vx = grid.vertices(Fr, dFw[:, rest]).reshape(rest.size, -1, n, n) * scale[rest][:, None]
    Vx = 0.5 * (Vx + np.swapaxes(Vx, -1, -2))
    return bool((np.linalg.eigvalsh(Vx)[..., 0].min(axis=1) > need[rest]).all())


def gain_interval(grid: _Grid, T: _Table, Th: _Table, w0: np.ndarray, wh: np.ndarray, dK: np.ndarray, *,
                  steps: int = GAIN_STEPS) -> tuple[float, float]:  # fmt: skip
    """[a, b] containing every eigenvalue of M(q, K)^-1 Mh(q) over the grid's box and the constants' box.

    Parameters
    ----------
    grid : _Grid
        The cells over the region's q box.
    T, Th : _Table
        The plant's and the controller's inertia tables (``M`` of :func:`~.tables._tables`).
    w0, wh : ndarray
        Their weights (1, nominal constants).
    dK : ndarray
        The constants' half-widths (the box).
    steps : int
        Bisection steps per end.

    Returns
    -------
    (float, float)
        a > 0 and b, each certified by the check on every cell (module docstring); (0, inf) when no positive a
        passes.
    """
    n = math.isqrt(T.coef.shape[1])
    pair = _pair(Th, wh, T, w0)
    Fh, dFh, _, _ = grid.taylor(pair, np.array([1.0, 0.0]))
    F0, dF0, _, _ = grid.taylor(pair, np.array([0.0, 1.0]))
    F, dF = (Fh, F0), (dFh, dF0)
    P = grid.P
    Mh, M0 = Fh.reshape(P, n, n), F0.reshape(P, n, n)
    # a congruence per cell (Jacobi scaling by the node's diagonal of M0) leaves the semidefiniteness unchanged and
    # puts the arm's and the wrist's entries on one scale, so that the box's norm is not charged to the wrist
    d = 1.0 / np.sqrt(np.einsum("pii->pi", M0))
    box = _box(grid, T, dK, n, d)
    # starting points: the generalised eigenvalues of (Mh, M0) at the nodes
    L = np.linalg.cholesky(0.5 * (M0 + np.swapaxes(M0, 1, 2)))
    Li = np.linalg.inv(L)
    S = Li @ Mh @ np.swapaxes(Li, 1, 2)
    ev = np.linalg.eigvalsh(0.5 * (S + np.swapaxes(S, 1, 2)))
    top, bottom = float(ev[:, 0].min()), float(ev[:, -1].max())

    def a_holds(a: float) -> bool:  # Mh - a M >= 0 on every cell and plant
        return _holds(grid, pair, F, dF, np.array([1.0, -a]), n, d, box)

    def b_holds(b: float) -> bool:  # b M - Mh >= 0 on every cell and plant
        return _holds(grid, pair, F, dF, np.array([-1.0, b]), n, d, box)

    # each end bracketed within a quarter of the nodes' value first (one check), then bisected
    lo, hi = 0.75 * top, top
    if not a_holds(lo):
        lo, hi = 0.0, lo
        if not a_holds(1e-12):
            return 0.0, float("inf")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if a_holds(mid) else (lo, mid)
    a = lo
    lo, hi = bottom, 1.25 * bottom
    while not b_holds(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 1e6:
            return a, float("inf")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if b_holds(mid) else (mid, hi)
    return a, hi
