"""Every explicit constant recomputed from the link data, by matching trig-monomial coefficients.

The explicit forms are linear in the constants: the coefficient of each trig monomial of an entry
is a linear combination of them. Equating those combinations to the derivation's exact
coefficients gives a linear system, solved in three stages:

1. the reflected motor inertias (AKB names ``Im1`` ... ``Im5``) are read off the derivation
   directly (``Jm G^2``);
2. the other constants of the consistent form "full" from its M and G (all joints free);
3. what is still undetermined (AKB's I19, here I25, appears only in the velocity torque) from the
   C qd of the corrected form "paper" at q4 = q5 = 0.

Each stage reports its rank; a constant whose column lies in the null space cannot be decided
from these equations and is reported as such, not guessed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from sympy.polys.rings import PolyElement

from ..parameters import load_parameters
from .ring import AuditRing

__all__ = ["ConstantRow", "Recomputation", "recompute_constants", "classify_printed"]


@dataclass(frozen=True)
class ConstantRow:
    """One constant: printed, corrected, recomputed from the link data, and the verdicts.

    Attributes
    ----------
    name, akb, unit : str
    printed, corrected, tolerance : float or None
    recomputed : float or None
        From the link data; None when the equations do not determine it.
    source : str
        Which equations determined it ("motor inertia", "M, G of full", "C qd of paper") or why not.
    corrected_rel, printed_rel : float or None
        Relative differences (value - recomputed) / |recomputed|.
    corrected_within_tolerance : bool or None
        |corrected - recomputed| <= tolerance.
    printed_verdict : str
        How the printed value relates to the recomputed one (see :func:`classify_printed`).
    """

    name: str
    akb: str
    unit: str
    printed: float | None
    corrected: float
    tolerance: float
    recomputed: float | None
    source: str
    corrected_rel: float | None
    printed_rel: float | None
    corrected_within_tolerance: bool | None
    printed_verdict: str


@dataclass(frozen=True)
class Recomputation:
    """The recomputed constants and the quality of the fit."""

    rows: tuple[ConstantRow, ...]
    values: dict[str, float]  # every determined constant
    residual_full: float  # largest |equation residual| of stage 2 (kg m^2 or N m)
    residual_paper: float  # largest |equation residual| of stage 3 on the equations it used
    undetermined: tuple[str, ...]

    def vector(self, names: tuple[str, ...], fallback: dict[str, float]) -> np.ndarray:
        """The recomputed constants in ``names`` order; ``fallback`` for undetermined ones."""
        return np.array([self.values.get(n, fallback[n]) for n in names])


def _equations(ar: AuditRing, pairs: list[tuple[PolyElement, PolyElement]], unknown: list[int],
               known: dict[int, float]) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Rows of A x = b from pairs (form entry, derived entry), by trig monomial."""
    tr = ar.tr
    col = {k: i for i, k in enumerate(unknown)}
    A_rows, b = [], []
    for form_p, derived_p in pairs:
        f, d = tr.split(form_p), tr.split(derived_p)
        for kin in set(f) | set(d):
            row = np.zeros(len(unknown))
            rhs = float(sum(d.get(kin, {}).values()))
            for con, coeff in f.get(kin, {}).items():
                deg = sum(con)
                if deg == 0:
                    rhs -= float(coeff)
                    continue
                if deg != 1:
                    continue  # products of constants do not occur in the consistent forms
                k = con.index(1)
                if k in known:
                    rhs -= float(coeff) * known[k]
                elif k in col:
                    row[col[k]] += float(coeff)
            if row.any() or abs(rhs) > 0:
                A_rows.append(row)
                b.append(rhs)
    return (np.array(A_rows) if A_rows else np.zeros((0, len(unknown)))), np.array(b)


def _solve(A: np.ndarray, b: np.ndarray, unknown: list[int]) -> tuple[dict[int, float], float, list[int]]:
    """Least squares with an identifiability test; returns (solved, largest residual, undetermined)."""
    if A.shape[0] == 0:
        return {}, 0.0, list(unknown)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    _, sv, vt = np.linalg.svd(A, full_matrices=True)
    tol = max(A.shape) * np.finfo(float).eps * (sv[0] if sv.size else 1.0) * 1e3
    rank = int((sv > tol).sum())
    null = vt[rank:]
    solved, undetermined = {}, []
    for i, k in enumerate(unknown):
        if null.size and np.abs(null[:, i]).max() > 1e-8:
            undetermined.append(k)
        else:
            solved[k] = float(x[i])
    resid = float(np.abs(A @ x - b).max()) if A.size else 0.0
    return solved, resid, undetermined


def _used(ar: AuditRing, polys: list[PolyElement]) -> set[int]:
    tr = ar.tr
    used: set[int] = set()
    for p in polys:
        for monom in p:
            used.update(i for i, e in enumerate(monom[tr.n_kin :]) if e)
    return used


def classify_printed(printed: float | None, recomputed: float | None, corrected: float, tolerance: float,
                     others: dict[str, float], duplicates: tuple[float, ...] = ()) -> str:  # fmt: skip
    """Say how a printed constant relates to the value the link data give.

    Returns one of: "not printed", "undetermined", "agrees" (within 1 %), "sign error",
    "decimal error (x10^k)", "sign and decimal error (x-10^k)", "value of X copied",
    "within tolerance; the corrected value agrees better", "within tolerance",
    "outside tolerance"; "listed twice (...)" is appended for duplicates.
    """
    if printed is None:
        verdict = "not printed"
    elif recomputed is None:
        verdict = "undetermined"
    else:
        r, p = recomputed, printed
        scale = abs(r) if r != 0 else 1.0
        if abs(p - r) <= 0.01 * scale:
            verdict = "agrees"
        elif abs(p + r) <= 0.02 * scale:
            verdict = "sign error"
        else:
            verdict = ""
            ratio = p / r if r != 0 else np.inf
            for k in (1, 2, -1, -2):
                for sgn, label in ((1, "decimal error"), (-1, "sign and decimal error")):
                    if abs(ratio / (sgn * 10.0**k) - 1) < 0.03:
                        verdict = f"{label} (x{'-' if sgn < 0 else ''}10^{k})"
            if not verdict:
                copied = [n for n, v in others.items() if v == p]
                if copied and abs(corrected - r) < abs(p - r):
                    verdict = f"value of {copied[0]} copied"
                elif abs(p - r) <= tolerance:
                    closer = abs(corrected - r) < 0.5 * abs(p - r)
                    verdict = "within tolerance; the corrected value agrees better" if closer else "within tolerance"
                else:
                    verdict = "outside tolerance"
    if duplicates:
        verdict += "; listed twice (also " + ", ".join(f"{d:g}" for d in duplicates) + ")"
    return verdict


def recompute_constants(ar: AuditRing) -> Recomputation:
    """Recompute the constants from the link data (the three stages of the module docstring)."""
    names = ar.names
    info = load_parameters().info
    idx = {n: i for i, n in enumerate(names)}
    n = ar.tr.n
    full, paper, der = ar.form("full"), ar.form("paper"), ar.derived

    # Stage 1: reflected motor inertias.
    known: dict[int, float] = {}
    source: dict[int, str] = {}
    for name, c in info.items():
        m = re.fullmatch(r"Im(\d+)", c.akb)
        if m and int(m.group(1)) <= n:
            known[idx[name]] = float(ar.derived_polys.M_motor[int(m.group(1)) - 1])
            source[idx[name]] = f"motor inertia Jm G^2 of joint {m.group(1)}"

    # Stage 2: M and G of "full", every joint free.
    pairs = [(full.M[i][j], der.M[i][j]) for i in range(n) for j in range(i, n)]
    pairs += [(full.G[i], der.G[i]) for i in range(n)]
    used_full = _used(ar, [p for p, _ in pairs])
    unknown = sorted(used_full - set(known))
    A, b = _equations(ar, pairs, unknown, known)
    solved, resid_full, _ = _solve(A, b, unknown)
    for k, v in solved.items():
        known[k] = v
        source[k] = "M, G of full"

    # Stage 3: the rest from C qd of "paper" at q4 = q5 = 0.
    rest = sorted(set(range(len(names))) - set(known))
    pairs_p = [(ar.freeze(paper.h[i]), ar.freeze(der.h[i])) for i in range(n)]
    A2, b2 = _equations(ar, pairs_p, rest, known)
    keep = np.abs(A2).sum(axis=1) > 0 if A2.size else np.zeros(0, dtype=bool)
    solved2, resid_paper, _ = _solve(A2[keep], b2[keep], rest) if keep.any() else ({}, 0.0, rest)
    for k, v in solved2.items():
        known[k] = v
        source[k] = "C qd of paper at q4 = q5 = 0"

    values = {names[k]: v for k, v in known.items()}
    printed_values = {nm: c.printed for nm, c in info.items() if c.printed is not None}
    rows = []
    for k, name in enumerate(names):
        c = info[name]
        r = values.get(name)
        others = {o: v for o, v in printed_values.items() if o != name}
        rows.append(ConstantRow(
            name=name, akb=c.akb, unit=c.unit, printed=c.printed, corrected=c.value, tolerance=c.tolerance,
            recomputed=r,
            source=source.get(k, "not determined by M, G of full or C qd of paper"),
            corrected_rel=None if r is None or r == 0 else (c.value - r) / abs(r),
            printed_rel=None if r is None or r == 0 or c.printed is None else (c.printed - r) / abs(r),
            corrected_within_tolerance=None if r is None else abs(c.value - r) <= c.tolerance,
            printed_verdict=classify_printed(c.printed, r, c.value, c.tolerance, others, c.printed_duplicates),
        ))  # fmt: skip
    return Recomputation(
        rows=tuple(rows),
        values=values,
        residual_full=resid_full,
        residual_paper=resid_paper,
        undetermined=tuple(names[k] for k in range(len(names)) if k not in known),
    )
