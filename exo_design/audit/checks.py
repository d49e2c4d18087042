"""Per-form properties, proved in the canonical ring and measured numerically.

For each form: M symmetric; M positive definite over a grid of the joint torus (smallest
eigenvalue and where); Mdot - 2C skew-symmetric; C qd against the Christoffel torque of the
consistent model with the same constants (the form "full", at q4 = q5 = 0 for the frozen-wrist
forms); G a gradient (symmetric Jacobian). A property is *proved* when the ring identity holds
exactly (canonical form, so no simplification is involved); the largest numeric deviation is
measured at seeded random states either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sympy.polys.rings import PolyElement

from ..model.core import build_model
from .ring import FROZEN, AuditRing, FormPolys, evaluate

__all__ = ["PropertyCheck", "FormChecks", "check_form"]


@dataclass(frozen=True)
class PropertyCheck:
    """One property of one form.

    Attributes
    ----------
    holds : bool
        Proved exactly in the ring (True) or refuted (False).
    deviation : float
        Largest numeric deviation at the sample states (the property's own unit).
    detail : str
        What was compared, and where the largest deviation sits.
    """

    holds: bool
    deviation: float
    detail: str


@dataclass(frozen=True)
class FormChecks:
    """The per-form section of the audit."""

    form: str
    symmetric: PropertyCheck
    positive_definite: PropertyCheck  # deviation = smallest eigenvalue found (kg m^2)
    skew: PropertyCheck
    velocity_torque: PropertyCheck
    gradient: PropertyCheck


def _states(rng: np.random.Generator, n: int, frozen: bool, count: int) -> tuple[np.ndarray, np.ndarray]:
    q = rng.uniform(-np.pi, np.pi, (count, n))
    qd = rng.uniform(-1.0, 1.0, (count, n))
    if frozen:
        q[:, list(FROZEN)] = 0.0
    return q, qd


def _max_abs(ar: AuditRing, polys: list[PolyElement], q: np.ndarray, qd: np.ndarray, values: np.ndarray) -> float:
    worst = 0.0
    for p in polys:
        if p:
            worst = max(worst, float(np.abs(evaluate(ar.tr, p, q, qd, values)).max()))
    return worst


def check_form(ar: AuditRing, f: FormPolys, *, grid: int = 37, samples: int = 200, seed: int = 2013) -> FormChecks:
    """Run the per-form checks on one form (its own default constants for the numbers)."""
    tr, n = ar.tr, ar.tr.n
    rng = np.random.default_rng(seed)
    q, qd = _states(rng, n, f.frozen_wrist, samples)
    vals = f.values

    # Symmetry of M.
    asym = [f.M[i][j] - f.M[j][i] for i in range(n) for j in range(i + 1, n)]
    sym = PropertyCheck(not any(asym), _max_abs(ar, asym, q, qd, vals), "M - M^T")

    # Positive definiteness over a grid of the torus (q2, q3), and (q2..q5) coarser when the wrist moves.
    axes = [np.linspace(-np.pi, np.pi, grid)] * 2
    if not f.frozen_wrist:
        axes += [np.linspace(-np.pi, np.pi, max(7, grid // 4))] * 2
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
    qg = np.zeros((mesh.shape[0], n))
    qg[:, 1 : 1 + len(axes)] = mesh
    model = build_model("links", links=ar.table, engine="symbolic") if f.name == "links" else build_model(f.name)
    Mnum = model.inertia(qg)  # the compiled form: the same expressions, fast on a large grid
    ev = np.linalg.eigvalsh(0.5 * (Mnum + np.swapaxes(Mnum, 1, 2)))[:, 0]
    k = int(np.argmin(ev))
    where = ", ".join(f"q{j + 2} = {qg[k, j + 1]:+.3f}" for j in range(len(axes)))
    pd = PropertyCheck(bool(ev.min() > 0), float(ev.min()),
                       f"smallest eigenvalue {ev.min():.6g} kg m^2 at {where} ({qg.shape[0]} grid points)")  # fmt: skip

    # Mdot - 2C skew-symmetric: (Mdot - 2C) + (Mdot - 2C)^T = 0 in the ring.
    Mdot = [[tr.reduce(sum((tr.d_dq(f.M[i][j], k2) * tr.v(k2) for k2 in range(n)), tr.ring.zero))
             for j in range(n)] for i in range(n)]  # fmt: skip
    Nsym = [Mdot[i][j] - 2 * f.C[i][j] + Mdot[j][i] - 2 * f.C[j][i] for i in range(n) for j in range(i, n)]
    Nsym = [tr.reduce(p) for p in Nsym]
    skew = PropertyCheck(not any(Nsym), _max_abs(ar, Nsym, q, qd, vals), "(Mdot - 2C) + (Mdot - 2C)^T")

    # C qd against the Christoffel torque of "full" with the same constants.
    ref = ar.form("full").h
    if f.name == "links":
        ref = tr.velocity_torque(f.M)
    diff = [tr.reduce(f.h[i] - ref[i]) for i in range(n)]
    if f.frozen_wrist:
        diff = [ar.freeze(p) for p in diff]
    where_vt = "at q4 = q5 = 0 " if f.frozen_wrist else ""
    against = "its own M" if f.name == "links" else "form 'full'"
    vt = PropertyCheck(not any(diff), _max_abs(ar, diff, q, qd, vals),
                       f"C qd - Christoffel torque of {against} {where_vt}(N m, |qd| <= 1 rad/s)")  # fmt: skip

    # G a gradient: dG_i/dq_j = dG_j/dq_i.
    jac = [tr.reduce(tr.d_dq(f.G[i], j) - tr.d_dq(f.G[j], i)) for i in range(n) for j in range(i + 1, n)]
    bad = [(i + 1, j + 1) for i in range(n) for j in range(i + 1, n) if jac[i * n - i * (i + 1) // 2 + (j - i - 1)]]
    grad = PropertyCheck(not any(jac), _max_abs(ar, jac, q, qd, vals),
                         "dG_i/dq_j - dG_j/dq_i" + (f"; nonzero for (i, j) = {bad}" if bad else ""))  # fmt: skip
    return FormChecks(form=f.name, symmetric=sym, positive_definite=pd, skew=skew, velocity_torque=vt, gradient=grad)
