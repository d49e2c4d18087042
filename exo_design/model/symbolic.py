"""A model form as a description: its sympy expressions, with derived terms computed on demand."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import sympy as sp

from .christoffel import christoffel_matrix, inertia_rate
from .forms import FormSpec
from .symbols import Symbols, symbols

if TYPE_CHECKING:
    from .derive import RingForm

__all__ = ["SymbolicModel"]


@dataclass(frozen=True)
class SymbolicModel:
    """The sympy expressions of one model form, in the symbolic constants.

    Attributes
    ----------
    spec : FormSpec or RingForm
        The defining expressions (M, G, V and, for the printed forms, C); a derived arm's as ring polynomials
        (:class:`~exo_design.model.derive.RingForm`), its expressions built on first use.
    symbols : Symbols
        Joint angles ``q``, rates ``qd`` and ``constants``.
    """

    spec: FormSpec | RingForm
    symbols: Symbols

    @classmethod
    def from_spec(cls, spec: FormSpec) -> SymbolicModel:
        """Wrap a :class:`FormSpec` with the shared symbols."""
        return cls(spec=spec, symbols=symbols())

    @property
    def form(self) -> str:
        """The form's name."""
        return self.spec.name

    @property
    def q(self) -> tuple[sp.Symbol, ...]:
        """Joint angles (rad)."""
        return self.symbols.q

    @property
    def qd(self) -> tuple[sp.Symbol, ...]:
        """Joint rates (rad/s)."""
        return self.symbols.qd

    @property
    def constants(self) -> tuple[sp.Symbol, ...]:
        """The explicit constants, in the canonical parameter order."""
        return self.symbols.constants

    @property
    def M(self) -> sp.ImmutableMatrix:
        """Inertia matrix M(q) of eq. (1) (kg m^2)."""
        return self.spec.M

    @property
    def G(self) -> sp.ImmutableMatrix:
        """Gravity torque G(q) of eq. (1) (N m)."""
        return self.spec.G

    @property
    def V(self) -> sp.Expr | None:
        """Potential energy with dV/dq = G (J), or None when G is not a gradient."""
        return self.spec.V

    @property
    def christoffel(self) -> bool:
        """True when C is the Christoffel form of M (Mdot - 2C skew-symmetric by construction)."""
        return self.spec.C is None

    @cached_property
    def C(self) -> sp.ImmutableMatrix:
        """Coriolis/centrifugal matrix C(q, qd) of eq. (1) (kg m^2/s)."""
        if self.spec.C is not None:
            return self.spec.C
        if self.spec.christoffel_C is not None:
            return self.spec.christoffel_C
        return christoffel_matrix(self.M, self.q, self.qd)

    @cached_property
    def Mdot(self) -> sp.ImmutableMatrix:
        """dM/dt along a motion with rates qd (kg m^2/s)."""
        return inertia_rate(self.M, self.q, self.qd)

    @cached_property
    def kinetic(self) -> sp.Expr:
        """Kinetic energy qd^T M qd / 2 (J)."""
        v = sp.Matrix(self.qd)
        return sp.Rational(1, 2) * (v.T * self.M * v)[0, 0]

    def with_values(self, values: Mapping[str, float]) -> dict[str, sp.Expr | sp.ImmutableMatrix | None]:
        """M, C, G and V with the constants replaced by numbers (a dict keyed by those names)."""
        subs = {s: sp.Float(values[s.name]) for s in self.constants if s.name in values}
        out: dict[str, sp.Expr | sp.ImmutableMatrix | None] = {}
        for name in ("M", "C", "G"):
            out[name] = getattr(self, name).xreplace(subs)
        out["V"] = None if self.V is None else self.V.xreplace(subs)
        return out

    @cached_property
    def fingerprint(self) -> str:
        """SHA-256 of the defining expressions and symbol order: the key of compiled caches."""
        h = hashlib.sha256()
        h.update(self.form.encode())
        for group in (self.q, self.qd, self.constants):
            h.update(("|".join(s.name for s in group)).encode())
        h.update(self.spec.digest())  # a derived form's exact polynomials, an explicit form's expressions
        h.update(b"christoffel" if self.christoffel else b"given-C")
        return h.hexdigest()
