"""Lagrangian derivation of M(q) and G(q) from a link table, exactly, in sympy.

The chain's kinematics are computed in the polynomial ring QQ[s_k, c_k, x_k, v_k], where
s_k = sin q_k and c_k = cos q_k for a revolute joint, x_k = q_k for a prismatic one, and v_k = qd_k,
with every product reduced by s_k^2 = 1 - c_k^2. That reduction makes the representation
canonical: two trig polynomials are equal iff their reduced coefficients are.

* Kinetic energy T = sum_i [m_i |v_ci|^2 / 2 + w_i^T I_i w_i / 2] + sum_k Jm_k G_k^2 qd_k^2 / 2,
  with v_ci the velocity of link i's centre of mass and w_i its angular velocity in its own frame;
  M = d^2 T / d qd^2 (its Hessian in qd), formed body by body as m_i J_i^T J_i + W_i^T I_i W_i from the Jacobians
  v_ci = J_i qd and w_i = W_i qd (the same reduced polynomials, without expanding T).
* Potential V = -sum_i m_i g . p_ci and G = dV/dq.
* C follows from the Christoffel symbols of M (:mod:`exo_design.model.christoffel`).

Numbers enter as exact fractions of the table's decimal text; a twist or offset that is a
multiple of 90 degrees is exact, any other angle enters through its double-precision sine and
cosine. The derived polynomials are cached as JSON (monomial exponents, coefficients as
"num/den" text) keyed by the table's fingerprint: a warm start does not derive again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from typing import Any

import sympy as sp
from sympy import QQ
from sympy.polys.rings import PolyElement

from ..io import atomic_write_text
from .chain import Chain, chain_of
from .compiled import cache_dir
from .links import LinkTable
from .trigpoly import TrigRing

__all__ = ["RingForm", "TrigPolys", "derive_polys", "derived_form", "cached_polys", "joint_symbols", "DERIVE_VERSION"]

#: Bumped whenever the derivation changes (part of the cache key).
DERIVE_VERSION = "2"


@dataclass(frozen=True)
class TrigPolys:
    """The derived terms as reduced trig polynomials.

    Attributes
    ----------
    tr : TrigRing
        The ring: QQ[s_k, c_k (revolute), x_k (prismatic), v_k].
    M : tuple of tuple of PolyElement
        Inertia matrix (kg m^2), polynomials in s, c, x.
    M_motor : tuple of Fraction
        The reflected motor inertias Jm G^2 included on the diagonal of M (kg m^2), kept apart
        for the audit.
    V : PolyElement
        Potential energy (J).
    G : tuple of PolyElement
        Gravity torque dV/dq (N m).
    """

    tr: TrigRing
    M: tuple[tuple[PolyElement, ...], ...]
    M_motor: tuple[Fraction, ...]
    V: PolyElement
    G: tuple[PolyElement, ...]

    @property
    def joints(self) -> tuple[str, ...]:
        """"revolute" or "prismatic" per moving joint."""
        return self.tr.joints

    def velocity_torque(self) -> tuple[PolyElement, ...]:
        """C qd of the Christoffel form of M, in the ring (N m)."""
        return self.tr.velocity_torque(self.M)


def _q(x: Fraction) -> Any:
    return QQ(x.numerator, x.denominator)


def derive_polys(table: LinkTable | Chain) -> TrigPolys:
    """Derive M, V and G of an arm as reduced trig polynomials (exact).

    Body i's frame is reached from its parent's by the joint's fixed transform (R0, p0) and then
    its motion about the unit axis a (:mod:`exo_design.model.chain`): Rot(a, q) = c I + s [a]x +
    (1 - c) a a^T for a revolute joint, a translation a x for a prismatic one.

    Parameters
    ----------
    table : LinkTable or Chain
        A modified-DH link table is first turned into its chain (:func:`chain_of`).

    Returns
    -------
    TrigPolys
    """
    chain = chain_of(table)
    tr = TrigRing(chain.joint_types)
    R, red = tr.ring, tr.reduce
    n = tr.n
    zero, one = R.zero, R.one
    v = [tr.v(k) for k in range(n)]

    def matmul(A: list[list[Any]], B: list[list[Any]]) -> list[list[Any]]:
        return [[red(sum((A[i][k] * B[k][j] for k in range(3)), zero)) for j in range(3)] for i in range(3)]

    def matvec(A: list[list[Any]], x: list[Any]) -> list[Any]:
        return [red(sum((A[i][k] * x[k] for k in range(3)), zero)) for i in range(3)]

    def tmatvec(A: list[list[Any]], x: list[Any]) -> list[Any]:
        return [red(sum((A[k][i] * x[k] for k in range(3)), zero)) for i in range(3)]

    R0 = [[one, zero, zero], [zero, one, zero], [zero, zero, one]]  # R_0,i-1
    o0 = [zero, zero, zero]  # origin of frame i-1 in frame 0
    w_link = [zero, zero, zero]  # angular velocity of body i-1 in its own frame
    Mab = [[zero] * n for _ in range(n)]  # the upper triangle of M
    V = zero
    grav = [_q(x) for x in chain.gravity]
    motor: list[Fraction] = []
    joint_index = {body: k for k, body in enumerate(chain.moving)}
    for i, b in enumerate(chain.bodies):
        k = joint_index.get(i)
        a = [one * _q(x) for x in b.axis]
        Rfix = [[one * _q(x) for x in row] for row in b.rotation]
        p_loc = [one * _q(x) for x in b.origin]
        if k is not None and b.joint == "revolute":
            s, c = tr.s(k), tr.c(k)
            skew = [[zero, -a[2], a[1]], [a[2], zero, -a[0]], [-a[1], a[0], zero]]
            Rq = [[red((c * (one if r == col else zero)) + s * skew[r][col] + (one - c) * a[r] * a[col])
                   for col in range(3)] for r in range(3)]  # fmt: skip
            Rloc = matmul(Rfix, Rq)
        else:
            Rloc = Rfix
            if k is not None:  # prismatic: the joint frame slides along its axis
                p_loc = [red(p_loc[j] + x * tr.x(k)) for j, x in enumerate(matvec(Rfix, a))]
        o0 = [red(o0[j] + x) for j, x in enumerate(matvec(R0, p_loc))]
        R0 = matmul(R0, Rloc)
        # Angular velocity of body i in frame i: the parent's rotated in, plus this joint's rate
        # about its axis (which Rot(a, q) leaves fixed).
        w_link = tmatvec(Rloc, w_link)
        if k is not None and b.joint == "revolute":
            w_link = [red(w_link[j] + a[j] * v[k]) for j in range(3)]
        if b.mass == 0 and not any(b.inertia):
            continue
        # Centre of mass and its velocity in frame 0.
        pc = [red(o0[j] + x) for j, x in enumerate(matvec(R0, [one * _q(x) for x in b.com]))]
        # T_i = m |v_c|^2 / 2 + w^T I w / 2 with v_c = J q', w = W q' (w is linear in the rates): its Hessian in
        # q' is m J^T J + W^T I W, entry by entry. The reduced form is canonical, so these are exactly the
        # polynomials d^2 T / dqd^2 gives, without T's square of a sum over every rate.
        J = [[tr.d_dq(pc[j], kk) for kk in range(n)] for j in range(3)]
        W = [[tr.d_dqd(w_link[j], kk) for kk in range(n)] for j in range(3)]
        m = _q(b.mass)
        I_c = [[_q(b.inertia[0]), _q(b.inertia[3]), _q(b.inertia[5])],
               [_q(b.inertia[3]), _q(b.inertia[1]), _q(b.inertia[4])],
               [_q(b.inertia[5]), _q(b.inertia[4]), _q(b.inertia[2])]]  # fmt: skip
        IW = [[sum((W[bb][kk] * I_c[aa][bb] for bb in range(3)), zero) for kk in range(n)] for aa in range(3)]
        for aa in range(n):
            for bb in range(aa, n):
                Mab[aa][bb] += red(m * sum((J[j][aa] * J[j][bb] for j in range(3)), zero)
                                   + sum((W[j][aa] * IW[j][bb] for j in range(3)), zero))  # fmt: skip
        V -= red(m * sum((grav[j] * pc[j] for j in range(3)), zero))
    for k, i in enumerate(chain.moving):
        b = chain.bodies[i]
        rm = b.motor_inertia * b.gear_ratio**2
        motor.append(rm)
        Mab[k][k] += _q(rm) * one
    M = tuple(tuple(red(Mab[min(a, bb)][max(a, bb)]) for bb in range(n)) for a in range(n))
    G = tuple(tr.d_dq(V, kk) for kk in range(n))
    return TrigPolys(tr=tr, M=M, M_motor=tuple(motor), V=V, G=G)


# ----------------------------------------------------------------------------------------------
# JSON cache of the derived polynomials


def _poly_to_json(p: PolyElement) -> list[list[Any]]:
    return [[list(m), f"{c.numerator}/{c.denominator}"] for m, c in sorted(p.items())]


def _poly_from_json(R: Any, data: list[list[Any]]) -> PolyElement:
    terms = {}
    for monom, text in data:
        num, den = text.split("/")
        terms[tuple(int(e) for e in monom)] = QQ(int(num), int(den))
    return R(terms)


def _cache_path(table: LinkTable | Chain) -> Path:
    from ..cache import code_key

    return cache_dir() / "derived" / f"{chain_of(table).fingerprint()}-v{DERIVE_VERSION}-{code_key()[:16]}.json"


def _load_cached(table: LinkTable | Chain) -> TrigPolys | None:
    path = _cache_path(table)
    try:
        doc = json.loads(path.read_text())
        tr = TrigRing(tuple(doc["joints"]))
        R = tr.ring
        if doc["gens"] != [str(x) for x in R.gens]:
            return None
        n = tr.n
        M = tuple(tuple(_poly_from_json(R, doc["M"][a][b]) for b in range(n)) for a in range(n))
        return TrigPolys(
            tr=tr,
            M=M,
            M_motor=tuple(Fraction(x) for x in doc["M_motor"]),
            V=_poly_from_json(R, doc["V"]),
            G=tuple(_poly_from_json(R, x) for x in doc["G"]),
        )
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def _store(table: LinkTable | Chain, polys: TrigPolys) -> None:
    doc = {
        "fingerprint": chain_of(table).fingerprint(),
        "version": DERIVE_VERSION,
        "joints": list(polys.joints),
        "gens": [str(x) for x in polys.tr.gens],
        "M": [[_poly_to_json(p) for p in row] for row in polys.M],
        "M_motor": [str(x) for x in polys.M_motor],
        "V": _poly_to_json(polys.V),
        "G": [_poly_to_json(p) for p in polys.G],
    }
    try:
        atomic_write_text(_cache_path(table), json.dumps(doc))
    except OSError:
        pass  # an unwritable cache only costs the next start a derivation


def cached_polys(table: LinkTable | Chain, *, use_cache: bool = True) -> tuple[TrigPolys, bool]:
    """The derived polynomials of ``table``, from the cache when there; (polys, from_cache)."""
    if not use_cache:
        return derive_polys(table), False
    from ..cache import build_once

    built: list[TrigPolys] = []

    def compute() -> TrigPolys:
        built.append(derive_polys(table))
        _store(table, built[0])
        return built[0]

    polys = build_once(_cache_path(table), lambda: _load_cached(table), compute)  # another process: wait for it
    return polys, not built


# ----------------------------------------------------------------------------------------------
# Conversion to sympy


def joint_symbols(n: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    """q1..qn and qd1..qdn (real), the same symbols the explicit forms use."""
    return tuple(sp.symbols(f"q1:{n + 1}", real=True)), tuple(sp.symbols(f"qd1:{n + 1}", real=True))


class RingForm:
    """A derived form held as its ring polynomials, with the sympy expressions built on first use.

    The interface of :class:`~exo_design.model.forms.FormSpec` (``M``, ``G``, ``V``, ``christoffel_C`` and ``ring``),
    for a form whose compiled functions come from the polynomials (:meth:`TrigRing.to_casadi`): converting a 7-joint
    arm's polynomials to sympy takes longer than deriving them, and only a symbolic inspection needs it. The compiled
    cache's key hashes the exact polynomials (:meth:`digest`), which determine the expressions.
    """

    C = None
    c_layout = None
    default_parameters = "none"
    has_potential = True

    def __init__(self, name: str, description: str, polys: TrigPolys, C: tuple) -> None:
        self.name, self.description = name, description
        self.ring = (polys.tr, polys.M, C, polys.G, polys.V)

    def _matrix(self, rows: Any) -> sp.ImmutableMatrix:
        tr = self.ring[0]
        return sp.ImmutableMatrix(len(rows), len(rows[0]), [tr.to_expr(x) for row in rows for x in row])

    @cached_property
    def M(self) -> sp.ImmutableMatrix:
        """Inertia matrix (n x n, kg m^2)."""
        return self._matrix(self.ring[1])

    @cached_property
    def G(self) -> sp.ImmutableMatrix:
        """Gravity torque (n x 1, N m)."""
        return self._matrix([[x] for x in self.ring[3]])

    @cached_property
    def V(self) -> sp.Expr:
        """Potential energy (J), with G = dV/dq."""
        return self.ring[0].to_expr(self.ring[4])

    @cached_property
    def christoffel_C(self) -> sp.ImmutableMatrix:
        """The Christoffel form of M (n x n, kg m^2/s), from the ring's own differentiation."""
        return self._matrix(self.ring[2])

    def digest(self) -> bytes:
        """The ring's generators and the exact polynomials (M, C, G, V), as bytes to hash."""
        tr, M, C, G, V = self.ring
        polys = [x for row in M for x in row] + [x for row in C for x in row] + list(G) + [V]
        parts = [repr((tr.joints, [str(g) for g in tr.ring.symbols]))]
        parts += [";".join(f"{m}:{int(c.numerator)}/{int(c.denominator)}" for m, c in sorted(p.items())) for p in polys]
        return "\n".join(parts).encode()


def derived_form(table: LinkTable | Chain, *, use_cache: bool = True) -> tuple[RingForm, TrigPolys, bool]:
    """The ``"links"`` form of a link table: M and V derived, G = dV/dq, C by Christoffel symbols.

    Returns
    -------
    (RingForm, TrigPolys, bool)
        The form (its sympy expressions built when first asked for), its ring representation, and whether it came
        from the cache.
    """
    polys, hit = cached_polys(table, use_cache=use_cache)
    kind = "URDF" if str(table.source).lower().endswith(".urdf") else "link table"
    spec = RingForm("links", f"derived by the Lagrangian from the {kind} {table.name!r}; C by Christoffel symbols",
                    polys, polys.tr.christoffel_matrix(polys.M))  # fmt: skip
    return spec, polys, hit
