"""Coriolis matrices from the Christoffel symbols of an inertia matrix, and Mdot.

For M(q) symmetric, the Christoffel symbols of the first kind

    Gamma_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)

give C_ij = sum_k Gamma_ijk qd_k, the factorisation of the velocity torque of eq. (1) for which
Mdot - 2C is skew-symmetric (C + C^T = Mdot holds term by term, without trig identities).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

__all__ = ["christoffel_matrix", "inertia_rate"]


def _derivatives(M: sp.MatrixBase, q: Sequence[sp.Symbol]) -> dict[tuple[int, int, int], sp.Expr]:
    """dM_ij/dq_k for i <= j (M is symmetric), each derivative taken once."""
    n = M.shape[0]
    out: dict[tuple[int, int, int], sp.Expr] = {}
    for i in range(n):
        for j in range(i, n):
            entry = M[i, j]
            for k in range(n):
                out[i, j, k] = sp.diff(entry, q[k]) if entry != 0 else sp.S.Zero
    return out


def christoffel_matrix(M: sp.MatrixBase, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol]) -> sp.ImmutableMatrix:
    """The Christoffel-form Coriolis/centrifugal matrix C(q, qd) of a symmetric inertia matrix.

    Parameters
    ----------
    M : sympy.Matrix
        Symmetric n x n inertia matrix in the joint angles ``q`` (kg m^2).
    q, qd : sequence of sympy.Symbol
        Joint angles (rad) and rates (rad/s).

    Returns
    -------
    sympy.ImmutableMatrix
        C with C_ij = sum_k Gamma_ijk qd_k (kg m^2/s), so that C qd is the velocity torque (N m).
    """
    n = M.shape[0]
    d = _derivatives(M, q)

    def dm(i: int, j: int, k: int) -> sp.Expr:
        return d[(i, j, k)] if i <= j else d[(j, i, k)]

    C = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sp.Add(
                *[sp.Rational(1, 2) * (dm(i, j, k) + dm(i, k, j) - dm(j, k, i)) * qd[k] for k in range(n)]
            )
    return sp.ImmutableMatrix(C)


def inertia_rate(M: sp.MatrixBase, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol]) -> sp.ImmutableMatrix:
    """Mdot = sum_k dM/dq_k qd_k along a motion with rates ``qd`` (kg m^2/s)."""
    n = M.shape[0]
    d = _derivatives(M, q)
    out = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            out[i, j] = sp.Add(*[d[(i, j, k)] * qd[k] for k in range(n)])
            out[j, i] = out[i, j]
    return sp.ImmutableMatrix(out)
