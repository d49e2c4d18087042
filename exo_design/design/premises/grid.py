"""Sound suprema over a q box: cells around grid nodes, Taylor remainders, and terms through M(q)^-1."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...errors import ComputationError
from .tables import _Table, _weighted

#: The fewest nodes per varying joint (when the budget allows it on every joint).
MIN_NODES = 3


class _Values:
    """A piece's values at the grid's nodes on the entries it touches (the others are zero): ``at(p)`` is the whole
    entry vector at node p."""

    def __init__(self, idx: np.ndarray, F: np.ndarray, size: int) -> None:
        self.idx, self.F, self.size = idx, F, size

    def at(self, p: int) -> np.ndarray:
        out = np.zeros(self.size)
        out[self.idx] = self.F[p]
        return out


class _Grid:
    """Nodes over the q box and, per table, the monomials and their first derivatives at the nodes.

    A cell is the box of half-widths ``half`` around a node (the cells cover the box). On a cell,
    F(q_g + dq) = F_g + sum_k dq_k dF_k(q_g) + R with ||R||_F <= (1/2) sum_kl B2_kl h_k h_l, B2_kl the
    global bound of ||d_k d_l F||_F; a convex function of F (a norm) is largest, and a concave one
    (lambda_min) smallest, at a vertex of the linearisation's box.
    """

    def __init__(self, q_min: Sequence[float], q_max: Sequence[float], weights: np.ndarray, nodes: int) -> None:
        n = len(q_min)
        width = np.array(q_max, dtype=float) - np.array(q_min, dtype=float)
        self.active = [k for k in range(n) if weights[k] > 0 and width[k] > 0]
        scale = np.array([width[k] * math.sqrt(weights[k]) for k in self.active])
        counts = np.ones(n, dtype=int)
        if self.active:
            # nodes per joint in proportion to width x sqrt(curvature), their product within the budget
            # and at least MIN_NODES per joint when the budget allows: the remainder grows with h^2, and a joint
            # of small curvature left at two nodes (h = half the box) dominated the terms through M^-1
            f = (nodes / np.prod(np.maximum(scale, 1e-300))) ** (1.0 / len(self.active))
            least = MIN_NODES if MIN_NODES ** len(self.active) <= nodes else 2
            for k, s in zip(self.active, scale, strict=True):
                counts[k] = max(least, int(s * f) + 1)
            while np.prod(counts) > nodes and counts.max() > least:
                counts[int(np.argmax(counts))] -= 1
        axes, self.half = [], np.zeros(n)
        for k in range(n):
            if counts[k] > 1:
                axes.append(np.linspace(q_min[k], q_max[k], counts[k]))
                self.half[k] = 0.5 * width[k] / (counts[k] - 1)
            else:
                axes.append(np.array([0.5 * (q_min[k] + q_max[k])]))
        self.axes = axes
        self.Q = np.array(list(itertools.product(*axes)))
        self.counts = counts
        self.S, self.C = np.sin(self.Q), np.cos(self.Q)
        self.h = self.half[self.active]
        self.signs = np.array(list(itertools.product((-1.0, 1.0), repeat=len(self.active))) or [[]])
        # keyed by the monomials' array, which the entry holds: a freed table's id is never met again
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def P(self) -> int:
        return int(self.Q.shape[0])

    def basis(self, tab: _Table) -> tuple[np.ndarray, np.ndarray]:
        """phi^T (n_mono, P) and d phi^T / d q_k (n_active, n_mono, P) at the nodes (a monomial's values contiguous:
        a weighted sum reads only the monomials it uses)."""
        hit = self._cache.get(id(tab.exps))
        if hit is not None and hit[0] is tab.exps:
            return hit[1], hit[2]
        ex = tab.exps
        P, nm, n = self.P, ex.shape[0], len(self.axes)
        # The nodes are the product of the joints' axes, so each monomial's values are an outer product of one short
        # vector per joint: s^a c^b (and its derivative) on each axis, multiplied out by broadcasting in the nodes'
        # order (the first joint slowest, as itertools.product). The same factors, in the same order, as a product
        # over (P, n_mono) arrays, at a fraction of the memory traffic.
        vals, ders = [], []
        for k, axis in enumerate(self.axes):
            a, b = ex[:, 2 * k], ex[:, 2 * k + 1]
            s, c = np.sin(axis)[:, None], np.cos(axis)[:, None]
            shape = [nm] + [1] * n
            shape[1 + k] = axis.size
            vals.append((s**a * c**b).T.reshape(shape))
            ders.append((a * s ** np.maximum(a - 1, 0) * c ** (b + 1)
                         - b * s ** (a + 1) * c ** np.maximum(b - 1, 0)).T.reshape(shape))  # fmt: skip

        def multiplied(factors: list[np.ndarray]) -> np.ndarray:
            out = np.ones([nm] + [1] * n)
            for f in factors:
                out = out * f
            return np.broadcast_to(out, (nm, *self.counts)).reshape(nm, P)

        phi = multiplied(vals)
        dphi = np.empty((len(self.active), nm, P))
        for i, k in enumerate(self.active):
            dphi[i] = multiplied([ders[j] if j == k else v for j, v in enumerate(vals)])
        self._cache[id(tab.exps)] = (tab.exps, phi, dphi)
        return phi, dphi

    def taylor(self, tab: _Table, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Values F (P, E), gradients dF (n_active, P, E), and the global bounds: B2 (n_active x n_active) on
        ||d_k d_l F||_F and L1 (n_active) on ||d_k F||_F (:meth:`taylor_entries`, its entries scattered into the
        whole table's)."""
        idx, F, dF, B2, L1 = self.taylor_entries(tab, w)
        E = tab.coef.shape[1]
        if idx.size == E:
            return F, dF, B2, L1
        full, dfull = np.zeros((self.P, E)), np.zeros((len(self.active), self.P, E))
        full[:, idx], dfull[:, :, idx] = F, dF
        return full, dfull, B2, L1

    def taylor_entries(self, tab: _Table,
                       w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:meth:`taylor` on the entries the weights touch: their indices ``idx`` (r,), values F (P, r), gradients
        dF (n_active, P, r), and B2, L1 (the other entries are exactly zero, and add nothing to either norm).

        A piece of one constant touches few entries (a tenth of H's, for most), so the constants' box costs what its
        non-zero entries cost, not the whole table's."""
        coef = _weighted(tab, w)  # (E, n_mono)
        phi, dphi = self.basis(tab)
        mag = np.abs(coef)
        idx = np.nonzero(mag.max(axis=1) > 0)[0]  # the entries and monomials these weights touch (exact zeros out)
        used = np.nonzero(mag.max(axis=0) > 0)[0]
        coef = coef[np.ix_(idx, used)]
        deg = (tab.exps[used][:, 0::2] + tab.exps[used][:, 1::2])[:, self.active]  # (n_mono, n_active)
        L2 = np.einsum("em,mk,ml->ekl", np.abs(coef), deg, deg, optimize=True)
        B2 = np.sqrt((L2**2).sum(axis=0))
        dFt = coef @ dphi[:, used, :]  # (n_active, r, P)
        # sup over the box of ||d_k F||_F: its largest node value plus the second derivatives over a cell
        # (tighter than the global coefficient bound ||(|coef| deg)_e|| by the box's smallness; the smaller is kept)
        L1_global = np.linalg.norm(np.abs(coef) @ deg, axis=0)
        L1_local = np.sqrt((dFt**2).sum(axis=1)).max(axis=1) + B2 @ self.h if self.active else L1_global
        F = np.ascontiguousarray((coef @ phi[used]).T)
        return idx, F, np.ascontiguousarray(dFt.transpose(0, 2, 1)), B2, np.minimum(L1_global, L1_local)

    def entry_bounds(self, tab: _Table, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per entry, global bounds of the derivatives' magnitudes over all q: |d_k d_l F_e| <= L2[e, k, l] and
        |d_k F_e| <= Lv[e, k] (from |coef| and the monomials' degrees, as :meth:`taylor`'s B2 and L1 before the
        norm over the entries). For a signed sum of tables, the sums of these bound the sum's derivatives."""
        coef = _weighted(tab, w)
        used = np.nonzero(np.abs(coef).max(axis=0) > 0)[0]
        coef = np.abs(coef[:, used])
        deg = (tab.exps[used][:, 0::2] + tab.exps[used][:, 1::2])[:, self.active]
        return np.einsum("em,mk,ml->ekl", coef, deg, deg, optimize=True), coef @ deg

    def abs_pieces(self, pieces: Sequence[tuple[_Table, np.ndarray]]) -> tuple[np.ndarray, float, list[_Values]]:
        """For W = sum_i s_i F_i with every |s_i| <= 1 (F_i = tab_i with weights w_i): per node, the entrywise
        bound sum_i (|F_i| + sum_k h_k |d_k F_i|) of W's linearisation over the cell (P, E); one second-order
        remainder of the signed sum (a Frobenius bound, from the pieces' entry bounds summed); and each piece's
        values at the nodes (:class:`_Values`: the entries it touches)."""
        acc, L2, values = None, None, []
        for tab, w in pieces:
            idx, F, dF, _, _ = self.taylor_entries(tab, w)
            values.append(_Values(idx, F, tab.coef.shape[1]))
            node = np.abs(F)
            if self.active:
                node = node + np.tensordot(self.h, np.abs(dF), axes=1)
            if acc is None:
                acc = np.zeros((self.P, tab.coef.shape[1]))
            acc[:, idx] += node
            l2, _ = self.entry_bounds(tab, w)
            L2 = l2 if L2 is None else L2 + l2
        if acc is None or L2 is None:
            raise ValueError("no pieces")
        return acc, self.second(np.sqrt((L2**2).sum(axis=0))) if L2.size else 0.0, values

    def second(self, B2: np.ndarray) -> float:
        """(1/2) sum_kl B2_kl h_k h_l: the cell's second-order remainder."""
        return 0.5 * float(self.h @ B2 @ self.h) if self.active and B2.size else 0.0

    def vertices(self, F: np.ndarray, dF: np.ndarray) -> np.ndarray:
        """The linearisation at every vertex of every cell: (P, n_vertices, E)."""
        if not self.active:
            return F[:, None, :]
        step = np.tensordot(self.signs * self.h, dF, axes=1).transpose(1, 0, 2)  # (P, n_vertices, E)
        return F[:, None, :] + step

    def sup_norm(self, F: np.ndarray, dF: np.ndarray, B2: np.ndarray, shape: tuple[int, ...], norm: str) -> float:
        """sup over the box of ||F(q)|| ("2": spectral norm of a matrix; "F": Frobenius / Euclidean)."""
        Vx = self.vertices(F, dF)
        if norm == "2":
            vals = np.linalg.norm(Vx.reshape(*Vx.shape[:2], *shape), 2, axis=(-2, -1))
        else:
            vals = np.sqrt((Vx**2).sum(axis=-1))
        return float(vals.max()) + self.second(B2)

    def sup_rows(self, F: np.ndarray, dF: np.ndarray, rows: int) -> np.ndarray:
        """Per row of F's n rows (its entries row-major), the largest Euclidean norm over the linearisation's
        vertices (no remainder): (rows,)."""
        Vx = self.vertices(F, dF)
        return np.sqrt((Vx.reshape(*Vx.shape[:2], rows, -1) ** 2).sum(axis=-1)).max(axis=(0, 1))

    def inf_eig(self, F: np.ndarray, dF: np.ndarray, B2: np.ndarray, n: int) -> float:
        """inf over the box of lambda_min(F(q)) of a symmetric matrix field (Weyl on the remainder)."""
        Vx = self.vertices(F, dF).reshape(self.P, -1, n, n)
        Vx = 0.5 * (Vx + np.swapaxes(Vx, -1, -2))
        return float(np.linalg.eigvalsh(Vx)[..., 0].min()) - self.second(B2)


def _through(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
             W: np.ndarray, dW: np.ndarray, L1W: np.ndarray, B2W: np.ndarray,
             n: int) -> tuple[np.ndarray, np.ndarray, float, float]:  # fmt: skip
    """f = M^-1 W at the nodes (P, n, e), its gradients (n_active, P, n, e), and the second-order factors.

    At the nodes f and d_k f = M^-1 (d_k W - d_k M f) are exact; its second derivatives,
    d_kl f = M^-1 (d_kl W - d_kl M f - d_k M d_l f - d_l M d_k f), are bounded from ||M^-1|| <= m0,
    ||d_k M|| <= L1M_k, ||d_kl M|| <= B2M_kl, the same of W, and F = sup ||f||_F itself
    (||d_k f|| <= m0 (L1W_k + L1M_k F)): the cell's remainder is at most s_a + s_b F.
    """
    f, df = _mix(grid, Minv, dM, W, dW, n)
    s_a, s_b = _second_factors(grid, L1M, B2M, m0, L1W, B2W)
    return f, df, s_a, s_b


def _mix(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, W: np.ndarray, dW: np.ndarray,
         n: int) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """f = M^-1 W (P, n, e) and d_k f = M^-1 (d_k W - d_k M f) (n_active, P, n, e) at the nodes, exactly."""
    P = grid.P
    Wm = W.reshape(P, n, -1)
    f = Minv @ Wm
    df = np.empty((len(grid.active), P, n, Wm.shape[2]))
    for i in range(len(grid.active)):
        dMi = dM[i].reshape(P, n, n)
        df[i] = Minv @ (dW[i].reshape(P, n, -1) - dMi @ f)
    return f, df


def _second_factors(grid: _Grid, L1M: np.ndarray, B2M: np.ndarray, m0: float, L1W: np.ndarray,
                    B2W: np.ndarray) -> tuple[float, float]:  # fmt: skip
    """The cell's remainder of f = M^-1 W is at most s_a + s_b F (:func:`_through`), from the bounds of W's and M's
    first and second derivatives."""
    alpha = m0 * (B2W + m0 * (np.outer(L1M, L1W) + np.outer(L1W, L1M)))
    beta = m0 * (B2M + 2.0 * m0 * np.outer(L1M, L1M))
    s_a, s_b = grid.second(alpha), grid.second(beta)
    if not s_b < 0.5:
        raise ComputationError(f"cannot bound a term through M(q)^-1 on this grid (second-order factor {s_b:.3g}); "
                               "shrink the box")  # fmt: skip
    return s_a, s_b


def _composite(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
               W: np.ndarray, dW: np.ndarray, L1W: np.ndarray, B2W: np.ndarray, shape: tuple[int, ...], norm: str,
               n: int, rows: bool = False) -> Any:  # fmt: skip
    """sup over the box of ||f||, f = M^-1 W (W: n rows, trailing entries flattened).

    With the node values, gradients and the remainder s_a + s_b F of :func:`_through`, the cell bound
    reads F <= lin + s_a + s_b F, whence F <= (lin + s_a) / (1 - s_b) (s_b < 1/2). With ``rows``, also the
    supremum of each row's Euclidean norm (the same remainder bounds every row): (float, (n,) array).
    """
    P = grid.P
    f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, W, dW, L1W, B2W, n)
    f = f.reshape(P, -1)
    df = df.reshape(len(grid.active), P, f.shape[1])  # no joint varies: no gradients, and the bound is the node's
    lin = grid.sup_norm(f, df, np.zeros((0, 0)), shape, norm)
    lin_F = lin if norm == "F" else grid.sup_norm(f, df, np.zeros((0, 0)), shape, "F")
    F = (lin_F + s_a) / (1.0 - s_b)
    if rows:
        return lin + s_a + s_b * F, grid.sup_rows(f, df, n) + s_a + s_b * F
    return lin + s_a + s_b * F


def _abs_sum(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
             pieces: Sequence[tuple[_Table, np.ndarray]], shape: tuple[int, ...], norm: str,
             n: int, rows: bool = False) -> Any:  # fmt: skip
    """sup over the q box of || sum_i |M0^-1 F_i(q)| || (entrywise absolute values; F_i = tab_i with weights w_i).

    This bounds ||M0^-1 sum_i s_i F_i|| for every |s_i| <= 1: both norms used here (spectral and Frobenius) are
    monotone on entrywise non-negative matrices. With s_i = +-1 on the constants' pieces (F_j = dK_j dF/dK_j), it
    is the constants' box, whose signs thus never meet a triangle inequality over separate suprema. On a cell,
    f = M0^-1 W, W = sum_i s_i F_i, is its linearisation at the node plus a remainder R: the linear part is
    bounded entrywise by sum_i (|f_i(q_g)| + sum_k h_k |d_k f_i(q_g)|), and ||R||_F <= s_a + s_b F
    (:func:`_through`) from bounds of W's derivatives that hold for every sign: entry by entry, the sums of the
    pieces' bounds (:meth:`_Grid.entry_bounds`). Then ||N_lin + R||_2 <= ||N_lin||_2 + ||R||_F.
    """
    P = grid.P
    acc = None
    L2 = Lv = None
    L1_sum = 0.0
    for tab, w in pieces:
        idx, F, dF, _, L1 = grid.taylor_entries(tab, w)
        if not (F.any() or dF.any()):
            continue
        cols, W, dW = _columns(idx, F, dF, tab.coef.shape[1], n)  # M^-1 mixes rows: the columns it touches
        f, df = _mix(grid, Minv, dM, W, dW, n)
        node = np.abs(f)
        if grid.active:
            node = node + np.tensordot(grid.h, np.abs(df), axes=1)
        if acc is None:
            acc = np.zeros((P, n, tab.coef.shape[1] // n))
        acc[:, :, cols] += node
        l2, lv = grid.entry_bounds(tab, w)
        L2, Lv = (l2, lv) if L2 is None else (L2 + l2, Lv + lv)
        L1_sum = L1_sum + L1
    if acc is None:
        return (0.0, np.zeros(n)) if rows else 0.0
    acc = acc.reshape(P, -1)
    # One remainder for the signed sum W = sum_i s_i F_i (|s_i| <= 1): its derivatives are bounded entry by entry by
    # the sums of the pieces' bounds, and sup ||M0^-1 W||_F by the accumulated node bound (the fixed point F below).
    B2W = np.sqrt((L2**2).sum(axis=0)) if L2.size else np.zeros((0, 0))
    L1W = np.minimum(np.linalg.norm(Lv, axis=0), L1_sum)
    s_a, s_b = _second_factors(grid, L1M, B2M, m0, L1W, B2W)
    F_sup = (float(np.sqrt((acc**2).sum(axis=1)).max()) + s_a) / (1.0 - s_b)
    rem = s_a + s_b * F_sup
    if norm == "2":
        vals = np.linalg.norm(acc.reshape(P, *shape), 2, axis=(-2, -1))
    else:
        vals = np.sqrt((acc**2).sum(axis=1))
    if rows:  # each row of the entrywise bound, with the same remainder (it bounds every row's Frobenius norm)
        return float(vals.max()) + rem, np.sqrt((acc.reshape(P, n, -1) ** 2).sum(axis=-1)).max(axis=0) + rem
    return float(vals.max()) + rem


def _columns(idx: np.ndarray, F: np.ndarray, dF: np.ndarray, size: int,
             n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """A table of n rows (``size`` entries, row-major) given on its entries ``idx`` (:meth:`_Grid.taylor_entries`) as
    the columns those entries touch, every row of them: (cols, W (P, n |cols|), dW (n_active, P, n |cols|)), zero
    where untouched. M^-1 W mixes the rows of each column, and leaves a zero column zero."""
    e = size // n
    cols = np.unique(idx % e)
    flat = (idx // e) * cols.size + np.searchsorted(cols, idx % e)
    W = np.zeros((F.shape[0], n * cols.size))
    dW = np.zeros((dF.shape[0], F.shape[0], n * cols.size))
    W[:, flat], dW[:, :, flat] = F, dF
    return cols, W, dW


def _unit_pieces(tab: _Table, dK: np.ndarray) -> list[tuple[_Table, np.ndarray]]:
    """The constants' box of a table: one piece dK_j dF/dK_j per constant with a non-zero half-width."""
    out = []
    for j in np.nonzero(dK)[0]:
        e = np.zeros(1 + dK.size)
        e[1 + j] = dK[j]
        out.append((tab, e))
    return out
