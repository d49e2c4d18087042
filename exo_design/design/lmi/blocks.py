"""A route's blocks, built for the solver and checked in float64: one builder and one checker for every route (the
decay LMI, the tight, shifted and clipped sets).

Each route proves its claim by a few symmetric matrices of fixed sign: P > 0 and, at each rho vertex, a block

    [A_cl^T P + P A_cl + r P + D,   c_1, ..., c_m]
    [c_1^T, ..., c_m^T,             C            ]  < 0,

bordered by the columns of its inputs (delta through P b, the equilibrium's drift through P zeta, the clipped
command's direction) and their corner C. What differs between the routes is only D, the columns and the corner;
what is the same is here: the inputs' checks (shapes, finite numbers, signs, symmetry), the assembly of a block
and of the magnitudes of its terms (the rounding allowance of :func:`_definite`), the decision of each
sign with its relative margin, the first failure's reason, and the level of an S-procedure's set; and, for the
solver, the same block in cvxpy (:func:`sdp_block`), its S-procedure's diagonal (:func:`sdp_diagonal`), so that a
route states only its own terms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np

__all__ = ["STRICTNESS", "ROUNDING", "Margins", "inputs_problem", "vertex_block", "deviation_form", "level",
           "sdp_block", "sdp_diagonal", "EvidenceJSON"]

#: A block is "negative definite" only when its largest eigenvalue is below -STRICTNESS times its
#: scale (the norms that enter its float64 rounding), and P "positive definite" likewise.
STRICTNESS = 1e-9
#: The rounding allowance, relative to the magnitudes of its terms, of a 5 x 5 matrix summed from 4 x 4 products
#: and of its eigenvalues by LAPACK (some 4500 units of roundoff: n u per product and per eigenvalue, times 100s).
ROUNDING = 1e-12


def _definite(M: np.ndarray, E: np.ndarray, sign: float) -> tuple[float, float]:
    """Decide ``sign * M > 0`` in float64, soundly and independently of the scaling of the coordinates.

    ``M`` is the computed matrix, ``E`` (entrywise >= 0) the magnitudes of the terms it was summed
    from, which bound its rounding error entrywise (times a few units of roundoff). The check runs
    on the Jacobi-equilibrated W (sign M) W, W = diag(M_ii)^(-1/2) (a congruence: the inertia is
    Sylvester's), so that a loop at small eps, whose raw entries grow like 1/eps^2, is judged on
    its equilibrated margin. Returns the relative margin lambda_min / (||W E W|| + ||W M W||) (>
    STRICTNESS: definite, the rounding being far below) and a lower bound on lambda_min(sign M)
    itself: the better of (lambda_min(W sign M W) - STRICTNESS times its scale) min_i |M_ii| and the
    raw lambda_min(sign M) - :data:`ROUNDING` (||E|| + ||M||).
    """
    A = sign * 0.5 * (M + M.T)
    d = np.diag(A).copy()
    if not (d > 0).all():  # a definite matrix has a diagonal of its sign
        return -math.inf, 0.0
    w = 1.0 / np.sqrt(d)
    As, Es = w[:, None] * A * w[None, :], w[:, None] * E * w[None, :]
    scale = float(np.linalg.norm(Es, 2) + np.linalg.norm(As, 2))
    low = float(np.linalg.eigvalsh(As)[0])
    rel = low / scale
    # Two sound lower bounds on lambda_min(sign M): from the equilibrated matrix, and from the raw one
    # with a rounding allowance of ROUNDING times its magnitudes (the better one is kept).
    scaled = max(low - STRICTNESS * scale, 0.0) * float(d.min())
    raw = float(np.linalg.eigvalsh(A)[0]) - ROUNDING * float(np.linalg.norm(E, 2) + np.linalg.norm(A, 2))
    return rel, max(scaled, raw, 0.0)


class Margins:
    """The relative margins of a claim's sign checks and the first one that failed (:func:`_definite`)."""

    def __init__(self) -> None:
        self.values: list[float] = []
        self.why = ""

    def check(self, M: np.ndarray, E: np.ndarray, sign: float, failure: str) -> float:
        """Decide ``sign * M > 0`` (E: the magnitudes of M's terms); on failure keep ``failure`` with the margin,
        unless an earlier check failed. Returns the relative margin."""
        r, _ = _definite(M, E, sign)
        self.values.append(r)
        if r <= STRICTNESS and not self.why:
            self.why = f"{failure} (relative margin {r:.3g})"
        return r

    def positive(self, P: np.ndarray) -> float:
        """P > 0 (its own magnitudes bound its rounding)."""
        return self.check(P, np.abs(P), 1.0, "P is not positive definite")

    def negative_at(self, rho: float, M: np.ndarray, E: np.ndarray, what: str = "the block") -> float:
        """The vertex block at ``rho`` < 0."""
        return self.check(M, E, -1.0, f"{what} at rho = {rho:g} is not negative definite")

    @property
    def margin(self) -> float:
        """The smallest relative margin of all the checks."""
        return float(min(self.values))

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return not self.why


def inputs_problem(P: np.ndarray, lists: Mapping[str, np.ndarray], numbers: Mapping[str, float], *,
                   vectors: Mapping[str, np.ndarray] | None = None, positive: Sequence[str] = (),
                   nonneg: Sequence[str] = (), premises: Sequence[str] = (),
                   sign_words: str = "") -> str | None:  # fmt: skip
    """What is wrong with a claim's inputs before any eigenvalue, or None.

    ``P`` must be 4 x 4 and symmetric (to 1e-12 of its largest entry), every list (the multipliers' grids and
    lambda) one-dimensional, non-empty and of one length, every number finite; the named ``positive`` entries
    (lists or numbers) > 0, the ``nonneg`` ones >= 0, the ``premises`` >= 0; each of a route's own ``vectors`` 4
    finite numbers. ``sign_words`` is the message for a sign out of place.
    """
    arrays, vecs = list(lists.values()), dict(vectors or {})
    first = arrays[0]
    if (P.shape != (4, 4) or any(v.shape != (4,) for v in vecs.values())
            or not all(a.shape == first.shape for a in arrays) or first.ndim != 1 or first.size == 0):  # fmt: skip
        keys = list(lists)
        names = f"{', '.join(keys[:-1])} and {keys[-1]}" if len(keys) > 1 else keys[0]
        return f"expected P 4 x 4{''.join(f', {k} of 4' for k in vecs)} and matching lists of {names}"
    if not (np.isfinite(P).all() and all(np.isfinite(a).all() for a in [*arrays, *vecs.values()])
            and all(math.isfinite(x) for x in numbers.values())):  # fmt: skip
        return "non-finite numbers"
    values = {**lists, **numbers}
    if any(np.any(np.asarray(values[k]) <= 0) for k in positive) or any(
            np.any(np.asarray(values[k]) < 0) for k in nonneg):  # fmt: skip
        return sign_words
    if any(values[k] < 0 for k in premises):
        return "expected non-negative premise bounds"
    if not np.allclose(P, P.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(P).max()))):
        return "P is not symmetric"
    return None


def vertex_block(P: np.ndarray, A: np.ndarray, rate: float, D: np.ndarray, columns: Sequence[np.ndarray],
                 corner: Sequence[float], *, D_abs: np.ndarray | None = None,
                 columns_abs: Sequence[np.ndarray] | None = None,
                 corner_abs: Sequence[float] | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A route's block at one vertex (module docstring) and the magnitudes of its terms.

    The top-left is A^T P + P A + rate P + D; the border is the 4-vectors ``columns``, the corner the diagonal
    ``corner``. The magnitudes are |A|^T |P| + |P| |A| + rate |P| + ``D_abs`` (default |D|), ``columns_abs``
    (default |column|; a column P b is bounded by |P| |b|) and ``corner_abs`` (default |corner|).
    """
    m = len(columns)
    M, E = np.zeros((4 + m, 4 + m)), np.zeros((4 + m, 4 + m))
    M[:4, :4] = A.T @ P + P @ A + rate * P + D
    aA, aP = np.abs(A), np.abs(P)
    E[:4, :4] = aA.T @ aP + aP @ aA + rate * aP + (np.abs(D) if D_abs is None else D_abs)
    for i, col in enumerate(columns):
        M[:4, 4 + i], M[4 + i, :4] = col, col
        a = np.abs(col) if columns_abs is None else columns_abs[i]
        E[:4, 4 + i], E[4 + i, :4] = a, a
        M[4 + i, 4 + i] = corner[i]
        E[4 + i, 4 + i] = abs(corner[i]) if corner_abs is None else corner_abs[i]
    return M, E


def deviation_form(t: np.ndarray, s: np.ndarray, tau: np.ndarray, lam: np.ndarray, kap: np.ndarray, c_x: float,
                   c_e: float, gamma: float) -> tuple[np.ndarray, tuple[float, float, float]]:  # fmt: skip
    """sum_j lambda_j D_j of the deviation's premise ||d1|| <= c_x ||x2|| + c_e ||e2|| + gamma ||u~|| + v_r
    (:mod:`.shifted`, :mod:`.saturated`), 4 x 4, and its weights (of e_2 e_2^T, e_4 e_4^T and kappa kappa^T)."""
    w = lam * (1.0 + tau)
    w22 = c_x**2 * float(np.sum(w * (1.0 + s) * (1.0 + t)))
    w44 = c_e**2 * float(np.sum(w * (1.0 + s) * (1.0 + 1.0 / t)))
    g = gamma**2 * float(np.sum(w * (1.0 + 1.0 / s)))
    D = g * np.outer(kap, kap)
    D[1, 1] += w22
    D[3, 3] += w44
    return D, (w22, w44, g)


def level(v: float, lam: np.ndarray, tau: np.ndarray, alpha: float, terms: int, *, mu: float = 0.0,
          sigma: float = 0.0) -> float:  # fmt: skip
    """The S-procedure set's level (v^2 sum_j lambda_j (1 + 1/tau_j) + mu sigma^2) / alpha, rounded up by 1e-12
    per term it sums (``terms`` besides the multipliers)."""
    return (v**2 * float(np.sum(lam * (1.0 + 1.0 / tau))) + mu * sigma**2) / alpha * (1.0 + 1e-12 * (terms + tau.size))


def sdp_diagonal(entries: Sequence[Any]) -> Any:
    """The S-procedure's diagonal form in cvxpy: diag(entries) with 0 where an entry is None (4 x 4)."""
    import cvxpy as cp

    return cp.bmat([[entries[i] if i == j and entries[i] is not None else 0 for j in range(4)] for i in range(4)])


def sdp_block(top: Sequence[Any], columns: Sequence[Any], corner: Sequence[Any]) -> Any:
    """A route's vertex block for the solver (module docstring), symmetrised: the top-left the sum of ``top`` (in
    its order: A^T Q, Q A, alpha Q, the S-procedure's form...), the border the (4, 1) ``columns`` (or pairs
    (column, row) when the row is written as its own product, b^T Q for Q b), the corner the diagonal of scalar
    expressions ``corner``. The caller bounds it (``<< -SLACK I``)."""
    import cvxpy as cp

    head = top[0]
    for term in top[1:]:
        head = head + term
    pairs = [c if isinstance(c, tuple) else (c, c.T) for c in columns]
    z1 = np.zeros((1, 1))
    m = len(pairs)
    rows = [[head, *(col for col, _ in pairs)]]
    for i, (_, row) in enumerate(pairs):
        rows.append([row, *[cp.reshape(corner[i], (1, 1), order="C") if j == i else z1 for j in range(m)]])
    N = cp.bmat(rows)
    return 0.5 * (N + N.T)


_GRID_FIELDS = {"t": "t", "s": "s", "tau": "tau", "lam": "lambda"}


class EvidenceJSON:
    """The JSON form of a route's evidence dataclass, from its fields in their order: arrays as nested lists, the
    multipliers' grid (t, s, tau, lam) as one list of ``{"t", "s", "tau", "lambda"}`` where ``t`` stands, numbers
    as they are. :meth:`from_dict` is the inverse (the route's checker recomputes the level and the margin)."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        out: dict[str, Any] = {}
        for f in fields(self):  # type: ignore[arg-type]
            if f.name in _GRID_FIELDS:
                if f.name == "t":
                    out["multipliers"] = [{_GRID_FIELDS[k]: float(x) for k, x in zip(_GRID_FIELDS, row, strict=True)}
                                          for row in zip(*(getattr(self, k) for k in _GRID_FIELDS), strict=True)]
                continue
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Any:
        """The inverse of :meth:`to_dict`."""
        kw: dict[str, Any] = {}
        for f in fields(cls):  # type: ignore[arg-type]
            if f.name in _GRID_FIELDS:
                kw[f.name] = tuple(float(m[_GRID_FIELDS[f.name]]) for m in d["multipliers"])
            elif f.type in ("np.ndarray", np.ndarray):
                kw[f.name] = np.asarray(d[f.name], dtype=float)
            else:
                kw[f.name] = float(d[f.name])
        return cls(**kw)
