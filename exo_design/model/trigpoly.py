"""Exact trig polynomials: the canonical form shared by the derivation and the audit.

A :class:`TrigRing` is the polynomial ring QQ[s_k, c_k, x_k, v_k, K_1, ...] where, for moving
joint k, s_k = sin q_k and c_k = cos q_k (revolute) or x_k = q_k (prismatic), v_k = qd_k, and the
K are optional constant symbols (the paper's I1 ... g5). Reducing by s_k^2 = 1 - c_k^2 makes the
representation canonical, so equality of trig polynomials is equality of coefficients, without
``simplify``. Sines and cosines of integer combinations of the joint angles (sin(2 q2 + q3), ...)
are expanded exactly by the angle-addition formulas.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from fractions import Fraction
from typing import Any

import sympy as sp
from sympy import QQ
from sympy.polys.rings import PolyElement, PolyRing, ring

__all__ = ["TrigRing"]


class TrigRing:
    """Trig polynomials in the joint angles of an n-joint arm, optionally with constant symbols.

    Parameters
    ----------
    joints : sequence of {"revolute", "prismatic"}
        The kind of each moving joint.
    constants : sequence of sympy.Symbol, optional
        Extra ring generators (the symbolic constants of an explicit model form).
    """

    def __init__(self, joints: Sequence[str], constants: Sequence[sp.Symbol] = ()) -> None:
        self.joints = tuple(joints)
        self.n = len(self.joints)
        self.q = tuple(sp.symbols(f"q1:{self.n + 1}", real=True))
        self.qd = tuple(sp.symbols(f"qd1:{self.n + 1}", real=True))
        gens: list[sp.Symbol] = []
        self._s: dict[int, int] = {}
        self._c: dict[int, int] = {}
        self._x: dict[int, int] = {}
        for k, kind in enumerate(self.joints):
            if kind == "revolute":
                self._s[k], self._c[k] = len(gens), len(gens) + 1
                gens += [sp.Symbol(f"s{k + 1}", real=True), sp.Symbol(f"c{k + 1}", real=True)]
            else:
                self._x[k] = len(gens)
                gens.append(self.q[k])
        self._v = {k: len(gens) + k for k in range(self.n)}
        gens += list(self.qd)
        self.n_kin = len(gens)  # generators that are not constants
        self.constants = tuple(constants)
        gens += list(self.constants)
        self.ring: PolyRing = ring(gens, QQ)[0]
        self.gens = self.ring.gens
        self._pairs = [(self._s[k], self._c[k]) for k in self._s]
        self._one_minus_c2 = {c: self.ring.one - self.gens[c] ** 2 for _, c in self._pairs}
        self._angle_cache: dict[sp.Expr, tuple[PolyElement, PolyElement]] = {}

    # generators -------------------------------------------------------------------------------
    def s(self, k: int) -> PolyElement:
        """sin q_k (0-based joint k)."""
        return self.gens[self._s[k]]

    def c(self, k: int) -> PolyElement:
        """cos q_k."""
        return self.gens[self._c[k]]

    def x(self, k: int) -> PolyElement:
        """q_k of a prismatic joint."""
        return self.gens[self._x[k]]

    def v(self, k: int) -> PolyElement:
        """qd_k."""
        return self.gens[self._v[k]]

    # arithmetic -------------------------------------------------------------------------------
    def reduce(self, p: PolyElement) -> PolyElement:
        """Apply s_k^2 = 1 - c_k^2 until every sine appears at most to the first power."""
        if not any(m[s] >= 2 for m in p for s, _ in self._pairs):
            return p
        acc: dict[tuple[int, ...], Any] = {}
        for monom, coeff in p.items():
            terms = [(list(monom), coeff)]
            for s, c in self._pairs:
                e = monom[s]
                if e < 2:
                    continue
                m = e // 2  # s^e = s^(e % 2) (1 - c^2)^m = s^(e % 2) sum_j binom(m, j) (-1)^j c^(2j)
                expanded = []
                for base, cf in terms:
                    for j in range(m + 1):
                        b = list(base)
                        b[s] = e % 2
                        b[c] += 2 * j
                        expanded.append((b, cf * (math.comb(m, j) * (-1) ** j)))
                terms = expanded
            for b, cf in terms:
                key = tuple(b)
                acc[key] = acc[key] + cf if key in acc else cf
        return self.ring({k: v for k, v in acc.items() if v})

    def d_dq(self, p: PolyElement, k: int) -> PolyElement:
        """d/dq_k (0-based), by the chain rule on s_k, c_k (or directly in x_k)."""
        if self.joints[k] == "revolute":
            return self.reduce(p.diff(self.s(k)) * self.c(k) - p.diff(self.c(k)) * self.s(k))
        return p.diff(self.x(k))

    def d_dqd(self, p: PolyElement, k: int) -> PolyElement:
        """d/dqd_k."""
        return p.diff(self.v(k))

    def christoffel_matrix(self, M: Sequence[Sequence[PolyElement]]) -> tuple[tuple[PolyElement, ...], ...]:
        """C_ij = sum_k Gamma_ijk qd_k, the Christoffel form of a symmetric M."""
        n = self.n
        dM = {(i, j, k): self.d_dq(M[i][j], k) for i in range(n) for j in range(i, n) for k in range(n)}

        def d(i: int, j: int, k: int) -> PolyElement:
            return dM[(i, j, k)] if i <= j else dM[(j, i, k)]

        return tuple(
            tuple(
                self.reduce(sum(((d(i, j, k) + d(i, k, j) - d(j, k, i)) * self.v(k) for k in range(n)),
                                self.ring.zero) / 2)
                for j in range(n)
            )
            for i in range(n)
        )  # fmt: skip

    def velocity_torque(self, M: Sequence[Sequence[PolyElement]]) -> tuple[PolyElement, ...]:
        """C(q, qd) qd of the Christoffel form of M: h_i = sum_jk Gamma_ijk qd_j qd_k."""
        n = self.n
        dM = {(i, j, k): self.d_dq(M[i][j], k) for i in range(n) for j in range(i, n) for k in range(n)}

        def d(i: int, j: int, k: int) -> PolyElement:
            return dM[(i, j, k)] if i <= j else dM[(j, i, k)]

        h = []
        for i in range(n):
            acc = self.ring.zero
            for j in range(n):
                for k in range(n):
                    g = d(i, j, k) + d(i, k, j) - d(j, k, i)
                    if g:
                        acc += g * self.v(j) * self.v(k)
            h.append(self.reduce(acc / 2))
        return tuple(h)

    def frozen(self, p: PolyElement, joints: Iterable[int]) -> PolyElement:
        """p at q_k = 0 (and, for sympy-level bookkeeping, s_k = 0, c_k = 1) for the given joints."""
        for k in joints:
            if self.joints[k] == "revolute":
                p = p.subs(self.s(k), 0).subs(self.c(k), 1)
            else:
                p = p.subs(self.x(k), 0)
        return p

    # conversions ------------------------------------------------------------------------------
    def _angle(self, arg: sp.Expr) -> tuple[PolyElement, PolyElement]:
        """(cos arg, sin arg) for arg an integer combination of the joint angles."""
        hit = self._angle_cache.get(arg)
        if hit is not None:
            return hit
        coeffs = sp.Poly(arg, *self.q).as_dict() if arg.free_symbols else {}
        R = self.ring
        cos_a, sin_a = R.one, R.zero
        for monom, coeff in coeffs.items():
            if sum(monom) != 1 or not sp.Integer(coeff) == coeff:
                raise ValueError(f"trig argument {arg} is not an integer combination of the joint angles")
            k = monom.index(1)
            if self.joints[k] != "revolute":
                raise ValueError(f"trig of prismatic joint coordinate q{k + 1}")
            m = int(coeff)
            ck, sk = self.c(k), (self.s(k) if m > 0 else -self.s(k))
            for _ in range(abs(m)):
                cos_a, sin_a = self.reduce(cos_a * ck - sin_a * sk), self.reduce(sin_a * ck + cos_a * sk)
        self._angle_cache[arg] = (cos_a, sin_a)
        return cos_a, sin_a

    def from_expr(self, expr: sp.Expr) -> PolyElement:
        """A sympy expression (polynomial in sin, cos of joint-angle combinations, qd and the
        constants, rational coefficients) as a reduced ring element."""
        if not isinstance(expr, sp.Basic):
            raise TypeError(f"expected a sympy expression, found {type(expr).__name__}")
        placeholders: dict[sp.Basic, sp.Symbol] = {}
        values: dict[sp.Symbol, PolyElement] = {}
        for atom in expr.atoms(sp.sin, sp.cos):
            cos_a, sin_a = self._angle(atom.args[0])
            ph = sp.Dummy("t")
            placeholders[atom] = ph
            values[ph] = cos_a if isinstance(atom, sp.cos) else sin_a
        body = expr.xreplace(placeholders)
        kin = {s: self.gens[self._x[k]] for k, s in enumerate(self.q) if k in self._x}
        kin.update({s: self.v(k) for k, s in enumerate(self.qd)})
        kin.update({s: self.gens[self.n_kin + i] for i, s in enumerate(self.constants)})
        kin.update(values)
        return self.reduce(self._evaluate(body, kin))

    def _evaluate(self, e: sp.Basic, env: dict[sp.Basic, PolyElement]) -> PolyElement:
        """Evaluate a polynomial sympy expression in the ring (a tree walk, no expand)."""
        R = self.ring
        if e in env:
            return env[e]
        if e.is_Rational:
            return R(QQ(int(e.p), int(e.q)))
        if isinstance(e, sp.Add):
            return sum((self._evaluate(a, env) for a in e.args), R.zero)
        if isinstance(e, sp.Mul):
            out = R.one
            for a in e.args:
                out = self.reduce(out * self._evaluate(a, env))
            return out
        if isinstance(e, sp.Pow) and e.exp.is_Integer and int(e.exp) >= 0:
            return self.reduce(self._evaluate(e.base, env) ** int(e.exp))
        raise ValueError(f"not a polynomial in the ring: {e}")

    def to_expr(self, p: PolyElement) -> sp.Expr:
        """A ring element as a sympy expression in sin(q_k), cos(q_k), q_k, qd_k and constants."""
        subs: list[sp.Expr] = [sp.S.Zero] * len(self.gens)
        for k in range(self.n):
            if k in self._s:
                subs[self._s[k]], subs[self._c[k]] = sp.sin(self.q[k]), sp.cos(self.q[k])
            else:
                subs[self._x[k]] = self.q[k]
            subs[self._v[k]] = self.qd[k]
        for i, s in enumerate(self.constants):
            subs[self.n_kin + i] = s
        terms = []
        for monom, coeff in p.items():
            factor = sp.Rational(int(coeff.numerator), int(coeff.denominator))
            terms.append(sp.Mul(factor, *[subs[i] ** e for i, e in enumerate(monom) if e]))
        return sp.Add(*terms)

    def to_casadi(self, polys: Sequence[PolyElement], q: Any, qd: Any) -> list[Any]:
        """Ring elements as casadi expressions in ``q``, ``qd`` (SX vectors of length n), each
        evaluated by a multivariate Horner scheme (coefficients rounded to double). For the
        derived form this replaces the sympy route: the polynomials of a 7-joint arm translate in
        a second, where sympy's common-subexpression pass takes half a minute.

        Raises
        ------
        ValueError
            For a ring with constants (an explicit form's): those go through sympy.
        """
        import casadi as ca

        if self.constants:
            raise ValueError("to_casadi is for rings without symbolic constants")
        leaves: list[Any] = [None] * self.n_kin
        for k in range(self.n):
            if k in self._s:
                leaves[self._s[k]], leaves[self._c[k]] = ca.sin(q[k]), ca.cos(q[k])
            else:
                leaves[self._x[k]] = q[k]
            leaves[self._v[k]] = qd[k]

        def horner(terms: list[tuple[tuple[int, ...], Any]], var: int) -> Any:
            while var < self.n_kin and all(m[var] == 0 for m, _ in terms):
                var += 1
            if var >= self.n_kin:
                return float(sum((Fraction(int(c.numerator), int(c.denominator)) for _, c in terms), Fraction(0)))
            groups: dict[int, list[tuple[tuple[int, ...], Any]]] = {}
            for m, c in terms:
                groups.setdefault(m[var], []).append((m, c))
            out: Any = None
            x = leaves[var]
            for e in range(max(groups), -1, -1):
                part = horner(groups[e], var + 1) if e in groups else None
                if out is None:
                    out = part
                else:
                    out = out * x if part is None else out * x + part
            return out

        result = []
        for p in polys:
            terms = list(p.items())
            result.append(horner(terms, 0) if terms else ca.SX(0))
        return result

    def convert(self, p: PolyElement, other: TrigRing) -> PolyElement:
        """A ring element of ``other`` (same joints, constants a subset) in this ring."""
        index = []
        other_names = [str(g) for g in other.gens]
        names = [str(g) for g in self.gens]
        for nm in other_names:
            index.append(names.index(nm))
        terms = {}
        for monom, coeff in p.items():
            new = [0] * len(self.gens)
            for i, e in enumerate(monom):
                new[index[i]] = e
            terms[tuple(new)] = coeff
        return self.ring(terms)

    # term bookkeeping -------------------------------------------------------------------------
    def split(self, p: PolyElement) -> dict[tuple[int, ...], dict[tuple[int, ...], Fraction]]:
        """Group terms by their kinematic monomial (trig and qd part).

        Returns ``{kin_monomial: {constant_monomial: coefficient}}``; a constant monomial of
        all zeros is a pure number (no constant).
        """
        out: dict[tuple[int, ...], dict[tuple[int, ...], Fraction]] = {}
        for monom, coeff in p.items():
            kin, con = monom[: self.n_kin], monom[self.n_kin :]
            out.setdefault(kin, {})[con] = Fraction(int(coeff.numerator), int(coeff.denominator))
        return out

    def kin_label(self, kin: tuple[int, ...]) -> str:
        """A readable name of a kinematic monomial: 'cos(q2)^2*sin(q3)*qd1*qd2' or '1'."""
        parts = []
        for k in range(self.n):
            if k in self._s:
                for idx, name in ((self._c[k], f"cos(q{k + 1})"), (self._s[k], f"sin(q{k + 1})")):
                    e = kin[idx]
                    if e:
                        parts.append(name if e == 1 else f"{name}^{e}")
            else:
                e = kin[self._x[k]]
                if e:
                    parts.append(f"q{k + 1}" if e == 1 else f"q{k + 1}^{e}")
        for k in range(self.n):
            e = kin[self._v[k]]
            if e:
                parts.append(f"qd{k + 1}" if e == 1 else f"qd{k + 1}^{e}")
        return "*".join(parts) if parts else "1"

    def const_label(self, con: tuple[int, ...]) -> str:
        """A readable name of a constant monomial ('I8', 'I8*I9', '1' for a pure number)."""
        parts = [s.name if e == 1 else f"{s.name}^{e}" for s, e in zip(self.constants, con, strict=True) if e]
        return "*".join(parts) if parts else "1"


def fraction(x: Any) -> Fraction:
    """A ring coefficient as a Fraction."""
    return Fraction(int(x.numerator), int(x.denominator))
