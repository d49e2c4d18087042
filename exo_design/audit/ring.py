"""The audit's common ground: every form and the derivation as polynomials in one TrigRing."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from sympy.polys.rings import PolyElement

from ..model.chain import Chain
from ..model.core import build_model
from ..model.derive import TrigPolys, cached_polys
from ..model.links import LinkTable
from ..model.symbols import symbols
from ..model.trigpoly import TrigRing

__all__ = ["FormPolys", "AuditRing", "evaluate"]

FROZEN = (3, 4)  # q4 = q5 = 0 for the frozen-wrist forms (0-based joints)


def evaluate(tr: TrigRing, p: PolyElement, q: np.ndarray, qd: np.ndarray | None, consts: np.ndarray) -> np.ndarray:
    """Evaluate a ring element at states ``q`` (N, n), rates ``qd`` (N, n) and constants (m,)."""
    q = np.atleast_2d(q)
    N = q.shape[0]
    X = np.ones((N, len(tr.gens)))
    for k in range(tr.n):
        if tr.joints[k] == "revolute":
            X[:, tr._s[k]] = np.sin(q[:, k])
            X[:, tr._c[k]] = np.cos(q[:, k])
        else:
            X[:, tr._x[k]] = q[:, k]
        X[:, tr._v[k]] = 0.0 if qd is None else np.atleast_2d(qd)[:, k]
    X[:, tr.n_kin :] = consts
    if not p:
        return np.zeros(N)
    E = np.array(list(p.keys()), dtype=float)
    c = np.array([float(x) for x in p.values()])
    return np.prod(X[:, None, :] ** E[None, :, :], axis=2) @ c


@dataclass(frozen=True)
class FormPolys:
    """One form in the audit ring: M (n x n), G (n), h = C qd (n), and C (n x n) itself."""

    name: str
    M: tuple[tuple[PolyElement, ...], ...]
    G: tuple[PolyElement, ...]
    h: tuple[PolyElement, ...]
    C: tuple[tuple[PolyElement, ...], ...]
    christoffel: bool
    frozen_wrist: bool
    values: np.ndarray  # the constants the form is meant with (its default parameter set)


class AuditRing:
    """The derivation of a link table and the explicit forms, side by side in one ring."""

    def __init__(self, table: LinkTable | Chain, *, use_cache: bool = True) -> None:
        self.table = table
        self.derived_polys: TrigPolys = cached_polys(table, use_cache=use_cache)[0]
        self.constants = symbols().constants
        self.names = tuple(s.name for s in self.constants)
        self.tr = TrigRing(self.derived_polys.joints, self.constants)
        if self.tr.n != 5:
            raise ValueError("the audit compares the paper's 5-joint forms; the link table must have 5 moving joints")

    @cached_property
    def derived(self) -> FormPolys:
        d, tr = self.derived_polys, self.tr
        M = tuple(tuple(tr.convert(p, d.tr) for p in row) for row in d.M)
        return FormPolys(
            name="links",
            M=M,
            G=tuple(tr.convert(p, d.tr) for p in d.G),
            h=tr.velocity_torque(M),
            C=tr.christoffel_matrix(M),
            christoffel=True,
            frozen_wrist=False,
            values=np.zeros(len(self.names)),
        )

    def form(self, name: str) -> FormPolys:
        """An explicit form ("full", "paper", "printed") in the ring."""
        return self._forms[name]

    @cached_property
    def _forms(self) -> dict[str, FormPolys]:
        out = {}
        tr = self.tr
        for name in ("full", "paper", "printed"):
            model = build_model(name)
            sym = model.sym
            n = tr.n
            M = tuple(tuple(tr.from_expr(sym.M[i, j]) for j in range(n)) for i in range(n))
            G = tuple(tr.from_expr(sym.G[i]) for i in range(n))
            if sym.christoffel:
                C = tr.christoffel_matrix(M)
                h = tr.velocity_torque(M)
            else:
                C = tuple(tuple(tr.from_expr(sym.C[i, j]) for j in range(n)) for i in range(n))
                h = tuple(tr.reduce(sum((C[i][j] * tr.v(j) for j in range(n)), tr.ring.zero)) for i in range(n))
            out[name] = FormPolys(
                name=name, M=M, G=G, h=h, C=C, christoffel=sym.christoffel, frozen_wrist=sym.V is None,
                values=model.params.vector(),
            )  # fmt: skip
        return out

    def freeze(self, p: PolyElement) -> PolyElement:
        """p at q4 = q5 = 0."""
        return self.tr.frozen(p, FROZEN)
