"""The model's entries as trig polynomials, exactly, in numeric tables (M, G and the tensors H_i)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ComputationError


@dataclass(frozen=True)
class _Table:
    """Entries e of a function of q: sum_m coef[j, e, m] phi_m(q) for constant j (0: the constant-free part,
    j >= 1: the coefficient of constant j - 1), phi_m = prod s_k^a c_k^b."""

    exps: np.ndarray  # (n_mono, 2n): exponents of (s_1, c_1, ..., s_n, c_n)
    coef: np.ndarray  # (1 + n_const, n_entries, n_mono)


def _weighted(tab: _Table, w: np.ndarray) -> np.ndarray:
    """sum_j w_j coef[j] (n_entries, n_mono), over the non-zero weights only: a piece of the constants' box has one
    (a weight vector e_j dK_j), and reading the whole table for it cost what every constant's part costs. The value
    of ``np.tensordot(w, tab.coef, axes=1)`` (exactly for one weight; else up to the order of the sum's roundings)."""
    nz = np.flatnonzero(w)
    if nz.size == 0:
        return np.zeros(tab.coef.shape[1:])
    out = w[nz[0]] * tab.coef[nz[0]]
    for j in nz[1:]:
        out += w[j] * tab.coef[j]
    return out


def _combine(t1: _Table, w1: np.ndarray, t2: _Table, w2: np.ndarray) -> _Table:
    """The table of sum_j w1_j part_j(t1) - sum_j w2_j part_j(t2) on the union of monomials, exactly cancelled."""
    c1, c2 = np.tensordot(w1, t1.coef, axes=1), np.tensordot(w2, t2.coef, axes=1)
    keys = {tuple(r) for r in t1.exps} | {tuple(r) for r in t2.exps}
    monos = sorted(keys)
    index = {m: i for i, m in enumerate(monos)}
    coef = np.zeros((1, c1.shape[0], len(monos)))
    for tab, c, sgn in ((t1, c1, 1.0), (t2, c2, -1.0)):
        for m_i, row in enumerate(tab.exps):
            coef[0, :, index[tuple(row)]] += sgn * c[:, m_i]
    return _Table(exps=np.array(monos, dtype=float), coef=coef)


def _tables(form: str, n: int, *, bilinear: bool = False) -> dict[str, _Table]:
    """M (n x n entries), G (n) and H (n^3: h_i(w) = w^T H_i w) of a form, in its constants, exactly; with
    ``bilinear`` also B (n^3: (C(q, a) b)_i = a^T B_i b, the matrix C's own bilinear form, not symmetrised).

    For a form whose C is M's Christoffel matrix, C(q, a) b = C(q, b) a (the Christoffel symbols of the first kind
    are symmetric in their last two indices), so B is H; a form with its own factorisation C gives B from it."""
    import sympy as sp

    from ...model.core import build_model
    from ...model.trigpoly import TrigRing, fraction

    sym = build_model(form).sym
    ring = TrigRing(["revolute"] * n, sym.constants)
    nk = ring.n_kin
    n_const = len(sym.constants)
    M = [[ring.from_expr(sym.M[i, j]) for j in range(n)] for i in range(n)]
    if sym.christoffel:
        h = ring.velocity_torque(M)
    else:
        qd = sp.Matrix(sym.qd)
        Cq = sym.C * qd
        h = tuple(ring.from_expr(sp.expand(Cq[i])) for i in range(n))
    G = [ring.from_expr(sym.G[i]) for i in range(n)]
    v_gens = [ring._v[k] for k in range(n)]

    def build(entries: list[dict[tuple[int, ...], dict[int, float]]]) -> _Table:
        monos = sorted({m for e in entries for m in e})
        index = {m: i for i, m in enumerate(monos)}
        coef = np.zeros((1 + n_const, len(entries), max(1, len(monos))))
        for ei, e in enumerate(entries):
            for m, parts in e.items():
                for j, cf in parts.items():
                    coef[j, ei, index[m]] += cf
        exps = np.array([[m[ring._s[k]] if t == 0 else m[ring._c[k]] for k in range(n) for t in (0, 1)]
                         for m in monos] or [[0] * (2 * n)], dtype=float)  # fmt: skip
        return _Table(exps=exps, coef=coef)

    def entry(p: Any, what: str, quad: tuple[int, int] | None = None,
              rate: int | None = None) -> dict[tuple[int, ...], dict[int, float]]:  # fmt: skip
        """The entry's table: q only; with ``quad`` its coefficient of qd_a qd_b; with ``rate`` that of qd_rate."""
        out: dict[tuple[int, ...], dict[int, float]] = {}
        for monom, cf in p.items():
            kin, con = monom[:nk], monom[nk:]
            if sum(con) > 1:
                raise ComputationError(f"cannot bound the term {what}: it is not linear in the model's constants")
            j = 0 if sum(con) == 0 else 1 + int(np.argmax(con))
            vpart = tuple(kin[g] for g in v_gens)
            if quad is None and rate is None and any(vpart):
                raise ComputationError(f"cannot bound the term {what}: it depends on the rates")
            if rate is not None:
                if sum(vpart) != 1:
                    raise ComputationError(f"cannot bound the term {what}: it is not linear in the rates")
                if vpart[rate] != 1:
                    continue
            if quad is not None:
                a, b = quad
                want = [0] * n
                want[a] += 1
                want[b] += 1
                if list(vpart) != want:
                    continue
            q_only = tuple(0 if g in v_gens else e for g, e in enumerate(kin))
            w = 1.0 if quad is None or quad[0] == quad[1] else 0.5  # w^T H w: an off-diagonal term splits in two
            out.setdefault(q_only, {})
            out[q_only][j] = out[q_only].get(j, 0.0) + w * float(fraction(cf))
        return out

    for i, hi in enumerate(h):
        for monom in hi.keys():
            if sum(monom[g] for g in v_gens) != 2:
                raise ComputationError(f"cannot bound the term C(q, qd) qd (row {i + 1}): not quadratic in the rates")
    Hent = [entry(h[i], f"C(q, qd) qd (row {i + 1})", (min(a, b), max(a, b)))
            for i in range(n) for a in range(n) for b in range(n)]  # fmt: skip
    out = {"M": build([entry(M[i][j], f"M[{i + 1},{j + 1}]") for i in range(n) for j in range(n)]),
           "G": build([entry(G[i], f"G[{i + 1}]") for i in range(n)]),
           "H": build(Hent)}  # fmt: skip
    if bilinear:
        if sym.christoffel:
            out["B"] = out["H"]
        else:
            Cp = [[ring.from_expr(sp.expand(sym.C[i, b])) for b in range(n)] for i in range(n)]
            out["B"] = build([entry(Cp[i][b], f"C[{i + 1},{b + 1}]", rate=a)  # B_i[a, b]: qd_a's part of C_ib
                              for i in range(n) for a in range(n) for b in range(n)])  # fmt: skip
    return out


def _derivative(tab: _Table, n: int) -> _Table:
    """The table of the Jacobian [d F_e / d q_k], entries ordered (e, k) (so a matrix's rows stay leading), exactly:
    d/dq_k s_k^a c_k^b = a s_k^(a-1) c_k^(b+1) - b s_k^(a+1) c_k^(b-1)."""
    n_mono = tab.exps.shape[0]
    rows: dict[tuple[float, ...], int] = {}
    terms: list[tuple[int, int, int, float]] = []  # (source monomial, joint, target monomial, factor)
    for m in range(n_mono):
        for k in range(n):
            a, b = tab.exps[m, 2 * k], tab.exps[m, 2 * k + 1]
            for da, db, f in ((-1.0, 1.0, a), (1.0, -1.0, -b)):
                if f == 0:
                    continue
                e = tab.exps[m].copy()
                e[2 * k] += da
                e[2 * k + 1] += db
                key = tuple(e)
                terms.append((m, k, rows.setdefault(key, len(rows)), float(f)))
    n_const, n_ent = tab.coef.shape[0], tab.coef.shape[1]
    coef = np.zeros((n_const, n_ent * n, max(1, len(rows))))
    for m, k, t, f in terms:
        coef[:, k::n, t] += f * tab.coef[:, :, m]
    exps = np.array(list(rows) or [[0.0] * (2 * n)], dtype=float)
    return _Table(exps=exps, coef=coef)


def _stack(t1: _Table, w1: np.ndarray, t2: _Table, w2: np.ndarray) -> _Table:
    """The two weighted parts on the union of monomials as one table of two "constants": weights (a, b) give
    a sum_j w1_j part_j(t1) + b sum_j w2_j part_j(t2) (one basis at the nodes for every (a, b), exactly as
    :func:`_combine` for (1, -1))."""
    c1, c2 = np.tensordot(w1, t1.coef, axes=1), np.tensordot(w2, t2.coef, axes=1)
    monos = sorted({tuple(r) for r in t1.exps} | {tuple(r) for r in t2.exps})
    index = {m: i for i, m in enumerate(monos)}
    coef = np.zeros((2, c1.shape[0], len(monos)))
    for j, (tab, c) in enumerate(((t1, c1), (t2, c2))):
        for m_i, row in enumerate(tab.exps):
            coef[j, :, index[tuple(row)]] += c[:, m_i]
    return _Table(exps=np.array(monos, dtype=float), coef=coef)
