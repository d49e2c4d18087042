"""Sound suprema over a q box: cells around grid nodes, Taylor remainders, and terms through M(q)^-1."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ...errors import ComputationError
from .tables import _Table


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
            f = (nodes / np.prod(np.maximum(scale, 1e-300))) ** (1.0 / len(self.active))
            for k, s in zip(self.active, scale, strict=True):
                counts[k] = max(2, int(s * f) + 1)
            while np.prod(counts) > nodes and counts.max() > 2:
                counts[int(np.argmax(counts))] -= 1
        axes, self.half = [], np.zeros(n)
        for k in range(n):
            if counts[k] > 1:
                axes.append(np.linspace(q_min[k], q_max[k], counts[k]))
                self.half[k] = 0.5 * width[k] / (counts[k] - 1)
            else:
                axes.append(np.array([0.5 * (q_min[k] + q_max[k])]))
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
        """phi (P, n_mono) and d phi / d q_k (n_active, P, n_mono) at the nodes."""
        hit = self._cache.get(id(tab.exps))
        if hit is not None and hit[0] is tab.exps:
            return hit[1], hit[2]
        ex = tab.exps
        P, nm = self.P, ex.shape[0]
        factors = []  # per joint: s^a c^b at the nodes, and its derivative
        for k in range(self.S.shape[1]):
            a, b = ex[:, 2 * k], ex[:, 2 * k + 1]
            s, c = self.S[:, k : k + 1], self.C[:, k : k + 1]
            val = s**a * c**b
            der = (a * s ** np.maximum(a - 1, 0) * c ** (b + 1) - b * s ** (a + 1) * c ** np.maximum(b - 1, 0))
            factors.append((val, der))
        phi = np.ones((P, nm))
        for val, _ in factors:
            phi *= val
        dphi = np.empty((len(self.active), P, nm))
        for i, k in enumerate(self.active):
            acc = np.ones((P, nm))
            for j, (val, der) in enumerate(factors):
                acc *= der if j == k else val
            dphi[i] = acc
        self._cache[id(tab.exps)] = (tab.exps, phi, dphi)
        return phi, dphi

    def taylor(self, tab: _Table, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Values F (P, E), gradients dF (n_active, P, E), and the global bounds: B2 (n_active x n_active) on
        ||d_k d_l F||_F and L1 (n_active) on ||d_k F||_F."""
        coef = np.tensordot(w, tab.coef, axes=1)  # (E, n_mono)
        phi, dphi = self.basis(tab)
        used = np.nonzero(np.abs(coef).max(axis=0) > 0)[0]  # the monomials these weights touch (exact zeros skipped)
        coef, phi, dphi = coef[:, used], phi[:, used], dphi[:, :, used]
        deg = (tab.exps[used][:, 0::2] + tab.exps[used][:, 1::2])[:, self.active]  # (n_mono, n_active)
        L2 = np.einsum("em,mk,ml->ekl", np.abs(coef), deg, deg, optimize=True)
        B2 = np.sqrt((L2**2).sum(axis=0))
        dF = dphi @ coef.T
        # sup over the box of ||d_k F||_F: its largest node value plus the second derivatives over a cell
        # (tighter than the global coefficient bound ||(|coef| deg)_e|| by the box's smallness; the smaller is kept)
        L1_global = np.linalg.norm(np.abs(coef) @ deg, axis=0)
        L1_local = np.sqrt((dF**2).sum(axis=2)).max(axis=1) + B2 @ self.h if self.active else L1_global
        return phi @ coef.T, dF, B2, np.minimum(L1_global, L1_local)

    def second(self, B2: np.ndarray) -> float:
        """(1/2) sum_kl B2_kl h_k h_l: the cell's second-order remainder."""
        return 0.5 * float(self.h @ B2 @ self.h) if self.active and B2.size else 0.0

    def vertices(self, F: np.ndarray, dF: np.ndarray) -> np.ndarray:
        """The linearisation at every vertex of every cell: (P, n_vertices, E)."""
        if not self.active:
            return F[:, None, :]
        step = np.einsum("vk,k,kpe->pve", self.signs, self.h, dF)
        return F[:, None, :] + step

    def sup_norm(self, F: np.ndarray, dF: np.ndarray, B2: np.ndarray, shape: tuple[int, ...], norm: str) -> float:
        """sup over the box of ||F(q)|| ("2": spectral norm of a matrix; "F": Frobenius / Euclidean)."""
        Vx = self.vertices(F, dF)
        if norm == "2":
            vals = np.linalg.norm(Vx.reshape(*Vx.shape[:2], *shape), 2, axis=(-2, -1))
        else:
            vals = np.sqrt((Vx**2).sum(axis=-1))
        return float(vals.max()) + self.second(B2)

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
    P = grid.P
    Wm = W.reshape(P, n, -1)
    f = np.einsum("pab,pbe->pae", Minv, Wm)
    df = np.empty((len(grid.active), P, n, Wm.shape[2]))
    for i in range(len(grid.active)):
        dMi = dM[i].reshape(P, n, n)
        df[i] = np.einsum("pab,pbe->pae", Minv, dW[i].reshape(P, n, -1) - np.einsum("pab,pbe->pae", dMi, f))
    alpha = m0 * (B2W + m0 * (np.outer(L1M, L1W) + np.outer(L1W, L1M)))
    beta = m0 * (B2M + 2.0 * m0 * np.outer(L1M, L1M))
    s_a, s_b = grid.second(alpha), grid.second(beta)
    if not s_b < 0.5:
        raise ComputationError(f"cannot bound a term through M(q)^-1 on this grid (second-order factor {s_b:.3g}); "
                               "shrink the box")  # fmt: skip
    return f, df, s_a, s_b


def _composite(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
               W: np.ndarray, dW: np.ndarray, L1W: np.ndarray, B2W: np.ndarray, shape: tuple[int, ...], norm: str,
               n: int) -> float:  # fmt: skip
    """sup over the box of ||f||, f = M^-1 W (W: n rows, trailing entries flattened).

    With the node values, gradients and the remainder s_a + s_b F of :func:`_through`, the cell bound
    reads F <= lin + s_a + s_b F, whence F <= (lin + s_a) / (1 - s_b) (s_b < 1/2).
    """
    P = grid.P
    f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, W, dW, L1W, B2W, n)
    f = f.reshape(P, -1)
    df = df.reshape(len(grid.active), P, f.shape[1])  # no joint varies: no gradients, and the bound is the node's
    lin = grid.sup_norm(f, df, np.zeros((0, 0)), shape, norm)
    lin_F = lin if norm == "F" else grid.sup_norm(f, df, np.zeros((0, 0)), shape, "F")
    F = (lin_F + s_a) / (1.0 - s_b)
    return lin + s_a + s_b * F


def _abs_sum(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
             pieces: Sequence[tuple[_Table, np.ndarray]], shape: tuple[int, ...], norm: str,
             n: int) -> float:  # fmt: skip
    """sup over the q box of || sum_i |M0^-1 F_i(q)| || (entrywise absolute values; F_i = tab_i with weights w_i).

    This bounds ||M0^-1 sum_i s_i F_i|| for every |s_i| <= 1: both norms used here (spectral and Frobenius) are
    monotone on entrywise non-negative matrices. With s_i = +-1 on the constants' pieces (F_j = dK_j dF/dK_j), it
    is the constants' box, whose signs thus never meet a triangle inequality over separate suprema. On a cell,
    |f_i(q)| <= |f_i(q_g)| + sum_k h_k |d_k f_i(q_g)| + R_i entrywise, R_i the cell's Frobenius remainder
    (:func:`_through`), and ||N_lin + E||_2 <= ||N_lin||_2 + ||E||_F.
    """
    P = grid.P
    acc = None
    rem = 0.0
    for tab, w in pieces:
        F, dF, B2, L1 = grid.taylor(tab, w)
        if not (F.any() or dF.any()):
            continue
        f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, F, dF, L1, B2, n)
        node = np.abs(f).reshape(P, -1)
        if grid.active:
            node = node + np.einsum("k,kpe->pe", grid.h, np.abs(df).reshape(len(grid.active), P, node.shape[1]))
        F_sup = (float(np.sqrt((node**2).sum(axis=1)).max()) + s_a) / (1.0 - s_b)
        acc = node if acc is None else acc + node
        rem += s_a + s_b * F_sup
    if acc is None:
        return 0.0
    if norm == "2":
        vals = np.linalg.norm(acc.reshape(P, *shape), 2, axis=(-2, -1))
    else:
        vals = np.sqrt((acc**2).sum(axis=1))
    return float(vals.max()) + rem


def _unit_pieces(tab: _Table, dK: np.ndarray) -> list[tuple[_Table, np.ndarray]]:
    """The constants' box of a table: one piece dK_j dF/dK_j per constant with a non-zero half-width."""
    out = []
    for j in np.nonzero(dK)[0]:
        e = np.zeros(1 + dK.size)
        e[1 + j] = dK[j]
        out.append((tab, e))
    return out
