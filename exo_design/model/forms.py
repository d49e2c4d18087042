"""The explicit model forms of eq. (1), M(q) qdd + C(q, qd) qd + G(q) = tau, as sympy expressions.

Three forms are written out here, each in the symbolic constants of
:mod:`exo_design.model.symbols`:

``"full"``
    The physically consistent wrist-dependent model of MODEL_NOTES section 5 (AKB's simplified
    model re-derived with joints 4 and 5 free). Its C comes from the Christoffel symbols of M
    (computed by :mod:`exo_design.model.christoffel`), its G from the potential V given here.
``"paper"``
    The paper's printed model with its transcription errors corrected (MODEL_NOTES section 3):
    AKB's simplified model for joints 1-5, with the paper's own factorisation of C and the
    frozen-wrist gravity G. It has no potential and its C is not the Christoffel form.
``"printed"``
    The paper read literally (Kang & Wang 2013, section 2.1), typos included, for the audit.
    Two places need a reading: the lost parenthesis of the last line of c1, read as
    ``I5 (1 - 2 S23) + I6 (1 - 2 S2^2)`` (the only placement that does not multiply two
    inertias), and the symbols "I19", "I20" in c10 and c11, read as Table 1's I19 and I20.

The shorthand follows MODEL_NOTES: S2 = sin q2, C23 = cos(q2 + q3), S223 = sin(2 q2 + q3), ...
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from .symbols import N_JOINTS, symbols

__all__ = ["FormSpec", "FORM_BUILDERS", "full_form", "paper_form", "printed_form"]


@dataclass(frozen=True)
class FormSpec:
    """The defining expressions of one model form.

    Attributes
    ----------
    name : str
        The form's name.
    description : str
        One line on what it is.
    M : sympy.ImmutableMatrix
        Inertia matrix (5 x 5, kg m^2).
    G : sympy.ImmutableMatrix
        Gravity torque (5 x 1, N m).
    V : sympy.Expr or None
        Potential energy with G = dV/dq (J), or None when G is not a gradient.
    C : sympy.ImmutableMatrix or None
        The form's own Coriolis/centrifugal matrix (5 x 5, kg m^2/s), or None to take the
        Christoffel form of M.
    default_parameters : str
        The parameter set the form is meant with: ``"corrected"`` or ``"printed"``.
    christoffel_C, ring : None
        An explicit form has neither. A derived form (:class:`~exo_design.model.derive.RingForm`) has its
        Christoffel C computed in its polynomial ring, and ``ring`` = ``(TrigRing, M, C, G, V)`` as ring elements,
        which the compiler translates to casadi directly (:meth:`~exo_design.model.trigpoly.TrigRing.to_casadi`).
    """

    name: str
    description: str
    M: sp.ImmutableMatrix
    G: sp.ImmutableMatrix
    V: sp.Expr | None
    C: sp.ImmutableMatrix | None
    default_parameters: str
    c_layout: CLayout | None = None
    christoffel_C = None  # not fields: the derived form's alone (RingForm)
    ring = None

    @property
    def has_potential(self) -> bool:
        """True when G is the gradient of a potential V."""
        return self.V is not None

    def digest(self) -> bytes:
        """The defining expressions (M, G, V, C) as bytes to hash: sympy's exact text of each."""
        return b"".join(b"\x00" + (b"none" if part is None else sp.srepr(part).encode())
                        for part in (self.M, self.G, self.V, self.C))


#: The paper's C as printed: per cell (row, column, 0-based), its terms (c symbol, velocity index
#: 1-based, factor); C_ij = sum of factor * c_k * qd_l. The audit names its findings on h = C qd
#: by these cells and symbols (C13: c4 qd1, ...), the way a reviewer reads the paper.
CLayout = tuple[tuple[tuple[tuple[str, int, sp.Rational], ...], ...], ...]


def _layout(rows: list[list[list[tuple[str, int, object]]]]) -> CLayout:
    return tuple(tuple(tuple((c, l, sp.Rational(f)) for c, l, f in cell) for cell in row) for row in rows)


def _c_matrix(layout: CLayout, cs: dict[str, sp.Expr]) -> sp.ImmutableMatrix:
    """C from its layout and the values of c1, c2, ..."""
    qd = symbols().qd
    return sp.ImmutableMatrix([[sum((f * cs[c] * qd[l - 1] for c, l, f in cell), sp.Integer(0)) for cell in row]
                               for row in layout])  # fmt: skip


_H = sp.Rational(1, 2)
PAPER_C_LAYOUT = _layout([
    [[("c1", 2, 1), ("c9", 5, -2)], [("c2", 3, 1), ("c3", 2, 1)], [("c4", 1, 1), ("c5", 3, 1)], [], []],
    [[("c6", 1, 1), ("c10", 4, -1)], [("c7", 3, 1), ("c12", 5, -2)], [("c7", 3, _H), ("c12", 5, -2)], [], []],
    [[("c8", 1, 1), ("c11", 4, -1)], [("c7", 2, -_H)], [], [], []],
    [[("c10", 2, 1), ("c13", 5, 1)], [], [("c11", 1, 1)], [], []],
    [[("c9", 1, 1), ("c13", 4, -1)], [("c12", 2, 1)], [], [], []],
])  # fmt: skip
PRINTED_C_LAYOUT = _layout([
    [[("c1", 2, 1)], [("c2", 3, 1), ("c3", 2, 1)], [("c4", 2, 1), ("c5", 3, 1)], [], []],
    [[("c6", 1, 1)], [("c7", 3, 1)], [("c8", 3, 1)], [], []],
    [[("c5", 1, 1)], [("c9", 2, 1)], [], [], []],
    [[("c10", 2, 1)], [], [("c11", 1, 1)], [], []],
    [[], [("c12", 2, 1)], [], [], []],
])  # fmt: skip


def c_cells(layout: CLayout, row: int, a: int, b: int) -> list[str]:
    """The cells and symbols of C that give the term qd_a qd_b of h_row = (C qd)_row (all 1-based).

    ``["C13: c4 qd1", ...]``: C_{row,m} holds c_k qd_l with {m, l} = {a, b}.
    """
    out = []
    for m, cell in enumerate(layout[row - 1], 1):
        for c, l, f in cell:
            if sorted((m, l)) == sorted((a, b)):
                fac = "" if f == 1 else ("-" if f == -1 else f"{f} ")
                out.append(f"C{row}{m}: {fac}{c} qd{l}")
    return out


class _Trig:
    """Trig shorthands of the joint angles."""

    def __init__(self) -> None:
        _, q2, q3, q4, q5 = symbols().q
        self.S2, self.C2 = sp.sin(q2), sp.cos(q2)
        self.S3, self.C3 = sp.sin(q3), sp.cos(q3)
        self.S4, self.C4 = sp.sin(q4), sp.cos(q4)
        self.S5, self.C5 = sp.sin(q5), sp.cos(q5)
        self.S23, self.C23 = sp.sin(q2 + q3), sp.cos(q2 + q3)
        self.S223, self.C223 = sp.sin(2 * q2 + q3), sp.cos(2 * q2 + q3)
        self.sin2q2 = sp.sin(2 * q2)


def _sym_matrix(entries: dict[tuple[int, int], sp.Expr]) -> sp.ImmutableMatrix:
    """A symmetric 5 x 5 matrix from its upper-triangle entries (1-based indices)."""
    m = sp.zeros(N_JOINTS, N_JOINTS)
    for (i, j), e in entries.items():
        m[i - 1, j - 1] = e
        m[j - 1, i - 1] = e
    return sp.ImmutableMatrix(m)


def _frozen_wrist_gravity(k: dict[str, sp.Symbol], t: _Trig) -> sp.ImmutableMatrix:
    """The paper's G (printed and corrected alike): AKB's gravity at q4 = q5 = 0, with G5 = g5 S23."""
    g1, g2, g3, g4, g5 = (k[f"g{i}"] for i in range(1, 6))
    S2, C2, S23, C23 = t.S2, t.C2, t.S23, t.C23
    return sp.ImmutableMatrix([
        0,
        g1 * C2 + g2 * S23 + g3 * S2 + g4 * C23 + g5 * S23,
        g2 * S23 + g4 * C23 + g5 * S23,
        0,
        g5 * S23,
    ])  # fmt: skip


def _constants() -> dict[str, sp.Symbol]:
    return {s.name: s for s in symbols().constants}


def full_form() -> FormSpec:
    """The consistent wrist-dependent model (MODEL_NOTES section 5); C by Christoffel symbols."""
    k = _constants()
    t = _Trig()
    I1, I2, I3, I4, I5, I6, I7, I8, I9, I10 = (k[f"I{i}"] for i in range(1, 11))
    I11, I12, I13, I14, I15, I16, I17, I18, I19, I20 = (k[f"I{i}"] for i in range(11, 21))
    I21, I22, I23, I24, I26, Im3 = k["I21"], k["I22"], k["I23"], k["I24"], k["I26"], k["Im3"]
    g1, g2, g3, g4, g5 = (k[f"g{i}"] for i in range(1, 6))
    S2, C2, S3, C3, S4, C4, S5, C5 = t.S2, t.C2, t.S3, t.C3, t.S4, t.C4, t.S5, t.C5
    S23, C23 = t.S23, t.C23

    m11 = (
        I1 + I2 + I3 * C2**2 + I4 * S23**2 + I5 * S23 * C23 + I6 * S2 * C2 + I7 * S23**2 * C4**2
        + I26 * (S5**2 * (S23**2 * (1 + C4**2) - 1) - 2 * S5 * C5 * C4 * S23 * C23)
        + 2 * (
            I8 * C2 * S23 + I9 * C2 * C23 + I10 * (S23**2 * C5 + S23 * C23 * C4 * S5)
            + I11 * C2 * (S23 * C5 + C23 * C4 * S5) + I17 * S4 * S5
            + I12 * (S23 * C23 * C5 + C23**2 * C4 * S5)
        )
    )
    w13 = (
        I14 * C23 + I16 * S23 + I17 * (S23 * C4 * S5 - C23 * C5) - I10 * C23 * S4 * S5
        + I12 * S23 * S4 * S5 - I7 * S23 * S4 * C4 + I26 * S4 * S5 * (C23 * C5 - S23 * C4 * S5)
    )
    m12 = w13 + I13 * S2 + I15 * C2 + I11 * S2 * S4 * S5
    m14 = (
        I23 * C23 + I10 * S23 * C4 * S5 + I11 * C2 * C4 * S5 + I17 * C23 * S4 * S5
        + I12 * C23 * C4 * S5 - I26 * S5 * (S23 * C4 * C5 + C23 * S5)
    )
    m15 = (
        I21 * S23 * S4 + I17 * (S23 * S5 - C23 * C4 * C5) + I10 * S23 * S4 * C5
        + I11 * C2 * S4 * C5 + I12 * C23 * S4 * C5
    )
    m22 = (
        I18 + I19 + I20 + I26 * S4**2 * S5**2 + I7 * S4**2
        + 2 * (I8 * S3 + I9 * C3 + I10 * C5 + I11 * (S3 * C5 + C3 * C4 * S5) + I12 * C4 * S5)
    )
    m23 = (
        I20 + I8 * S3 + I9 * C3 + I26 * S4**2 * S5**2 + I7 * S4**2 + 2 * I10 * C5
        + I11 * (S3 * C5 + C3 * C4 * S5) + 2 * I12 * C4 * S5
    )
    m24 = -(I10 + I11 * S3) * S4 * S5 + I26 * S4 * S5 * C5
    m25 = I21 * C4 + I10 * C4 * C5 + I11 * (S3 * C4 * C5 + C3 * S5) + I12 * S5
    m33 = Im3 + I20 + I26 * S4**2 * S5**2 + I7 * S4**2 + 2 * I10 * C5 + 2 * I12 * C4 * S5
    m34 = -I10 * S4 * S5 + I26 * S4 * S5 * C5
    m35 = I21 * C4 + I10 * C4 * C5 + I12 * S5
    m44 = I22 + I23 - I26 * S5**2
    m55 = I24 + I21
    M = _sym_matrix({
        (1, 1): m11, (1, 2): m12, (1, 3): w13, (1, 4): m14, (1, 5): m15,
        (2, 2): m22, (2, 3): m23, (2, 4): m24, (2, 5): m25,
        (3, 3): m33, (3, 4): m34, (3, 5): m35,
        (4, 4): m44, (5, 5): m55,
    })  # fmt: skip
    W = S23 * C5 + C23 * C4 * S5
    G = sp.ImmutableMatrix([
        0,
        g1 * C2 + g2 * S23 + g3 * S2 + g4 * C23 + g5 * W,
        g2 * S23 + g4 * C23 + g5 * W,
        -g5 * S23 * S4 * S5,
        g5 * (S23 * C4 * C5 + C23 * S5),
    ])  # fmt: skip
    # dV/dq = G, term by term: d(-C23)/dq2 = S23, d(S23 C4 S5 - C23 C5)/dq2 = W, ...
    V = g1 * S2 - g2 * C23 - g3 * C2 + g4 * S23 + g5 * (S23 * C4 * S5 - C23 * C5)
    return FormSpec(
        name="full",
        description="consistent wrist-dependent model (MODEL_NOTES 5); C by Christoffel symbols, G = dV/dq",
        M=M,
        G=G,
        V=V,
        C=None,
        default_parameters="corrected",
    )


def paper_form() -> FormSpec:
    """The printed model with its typos corrected (MODEL_NOTES section 3) and the paper's C."""
    k = _constants()
    t = _Trig()
    I1, I2, I3, I4, I5, I6, I7, I8, I9, I10 = (k[f"I{i}"] for i in range(1, 11))
    I11, I12, I13, I14, I15, I16, I17, I18, I19, I20 = (k[f"I{i}"] for i in range(11, 21))
    I21, I22, I23, I24, I25, I26, Im3 = (k[n] for n in ("I21", "I22", "I23", "I24", "I25", "I26", "Im3"))
    S2, C2, S3, C3 = t.S2, t.C2, t.S3, t.C3
    S23, C23, S223, C223 = t.S23, t.C23, t.S223, t.C223

    M = _sym_matrix({
        (1, 1): I1 + I2 + I3 * C2**2 + I4 * S23**2 + I5 * S23 * C23 + I6 * S2 * C2 + I7 * S23**2
        + 2 * (I8 * C2 * S23 + I9 * C2 * C23 + I10 * S23**2 + I11 * C2 * S23 + I12 * S23 * C23),
        (1, 2): I13 * S2 + I14 * C23 + I15 * C2 + I16 * S23 - I17 * C23,
        (1, 3): I14 * C23 + I16 * S23 - I17 * C23,
        (2, 2): I18 + I19 + I20 + 2 * (I8 * S3 + I9 * C3 + I10 + I11 * S3),
        (2, 3): I20 + I8 * S3 + I9 * C3 + I11 * S3 + 2 * I10,
        (3, 3): Im3 + I20 + 2 * I10,
        (3, 5): I10 + I21,
        (4, 4): I22 + I23,
        (5, 5): I24 + I21,
    })  # fmt: skip
    c1 = (
        2 * (
            -I3 * S2 * C2 + I4 * S23 * C23 + I7 * S23 * C23 + I8 * C223 - I9 * S223
            + 2 * I10 * S23 * C23 + I11 * C223 + I12 * (1 - 2 * S23**2)
        )
        + I5 * (1 - 2 * S23**2) + I6 * (1 - 2 * S2**2)
    )  # fmt: skip
    c2 = 2 * (-I14 * S23 + I16 * C23 + I17 * S23)
    c3 = I13 * C2 - I14 * S23 - I15 * S2 + I16 * C23 + I17 * S23
    c4 = (
        2 * (
            I8 * C2 * C23 + I4 * S23 * C23 - I9 * C2 * S23 + 2 * I10 * S23 * C23
            + I11 * C2 * C23 + I7 * S23 * C23 + I12 * (1 - 2 * S23**2)
        )
        + I5 * (1 - 2 * S23**2)
    )  # fmt: skip
    c5 = c2 / 2
    c6 = -c1 / 2
    c7 = 2 * (-I9 * S3 + I8 * C3 + I11 * C3)
    c8 = -c4 / 2
    c9 = (I26 - I10) * S23 * C23 - I11 * C2 * C23 - I12 * C23**2
    c10 = -(I23 + I25 + I26) * S23
    c11 = c10
    c12 = -(I11 * C3 + I12)
    c13 = -(I26 + I21) * S23
    cs = {"c1": c1, "c2": c2, "c3": c3, "c4": c4, "c5": c5, "c6": c6, "c7": c7, "c8": c8, "c9": c9, "c10": c10,
          "c11": c11, "c12": c12, "c13": c13}  # fmt: skip
    C = _c_matrix(PAPER_C_LAYOUT, cs)
    G = _frozen_wrist_gravity(k, t)
    return FormSpec(
        c_layout=PAPER_C_LAYOUT,
        name="paper",
        description="printed model with typos corrected (MODEL_NOTES 3; AKB simplified, joints 1-5), paper's C",
        M=M,
        G=G,
        V=None,
        C=C,
        default_parameters="corrected",
    )


def printed_form() -> FormSpec:
    """The paper's model read literally (section 2.1 of Kang & Wang 2013), typos included."""
    k = _constants()
    t = _Trig()
    I2, I3, I4, I5, I6, I7, I8, I9, I10 = (k[f"I{i}"] for i in range(2, 11))
    I11, I12, I13, I14, I15, I16, I17, I18, I19, I20 = (k[f"I{i}"] for i in range(11, 21))
    I21, I22, I23, I24, Im3 = k["I21"], k["I22"], k["I23"], k["I24"], k["Im3"]
    S2, C2, S3, C3 = t.S2, t.C2, t.S3, t.C3
    S23, C23, S223, C223 = t.S23, t.C23, t.S223, t.C223

    M = _sym_matrix({
        (1, 1): I2 + I19 + I3 * C2**2 + I4 * S23**2 + I5 * S23 * C23 + I6 * S2 * C2 + I7 * S23**2
        + 2 + I8 * C2 * S23 + I9 * C2 * C23 + I10 * S23**2 + I11 * C2 * S23 + I12 * S23 * C23,
        (1, 2): I13 * S2 + I14 * C23 + I15 * C2 + I16 * S23 - I17 * C23,
        (1, 3): I14 * C23 + I16 * S23 - I17 * C23,
        (2, 2): I18 + I19 + I20 + 2 * I8 * S3 + I9 * C2 + I10 + I11 * S3,
        (2, 3): I8 * S3 + I20 + I9 * C3 + I11 * S3 + 2 * I10,
        (3, 3): Im3 + I20 + 2 * I10,
        (3, 5): I10 + I21,
        (4, 4): I22 + I23,
        (5, 5): I24 + I21,
    })  # fmt: skip
    c1 = (
        2 * (
            -I3 * S2 * C2 + I8 * C223 + I4 * S23 * C2 - I9 * S223 - I10 * 2 * S23
            + I11 * C223 + I7 * S23 * C23 + I12 * (1 - 2 * S23 * S23)
        )
        + I5 * (1 - 2 * S23) + I6 * (1 - 2 * S2**2)
    )  # fmt: skip
    c2 = 2 * (-I14 * S23 + I16 * C23 + I17 * S23)
    c3 = I13 * C2 - I14 * S23 - I15 * S2 + I16 * C23 + I17 * S23
    c4 = (
        2 * (
            I8 * C2 * C23 + I4 * S23 * C23 - I9 * C2 * t.sin2q2 + I10 * 2 * S23 * C23
            + I11 * C2 * C23 + I7 * S23 * C23 + I12 * (1 - 2 * S23 * S23)
        )
        + I5 * (1 - 2 * S23 * S23)
    )  # fmt: skip
    c5 = sp.Rational(1, 2) * c2
    c6 = -sp.Rational(1, 2) * c1
    c7 = 2 * (-2 * I9 * S3 + I8 * C3 + I11 * C3)
    c8 = -sp.Rational(1, 2) * c4
    c9 = S23 * C23 - 2 * I10 * S23 * C23 - I11 * C2 * C23 - I12 * C23**2
    c10 = -(I23 * S23 + I19 * S23 + I20 * S23)
    c11 = -I20 * S23 + I23 * S23 + I19 * S23
    c12 = -I11 * C3 - I12
    cs = {"c1": c1, "c2": c2, "c3": c3, "c4": c4, "c5": c5, "c6": c6, "c7": c7, "c8": c8, "c9": c9, "c10": c10,
          "c11": c11, "c12": c12}  # fmt: skip
    C = _c_matrix(PRINTED_C_LAYOUT, cs)
    G = _frozen_wrist_gravity(k, t)
    return FormSpec(
        c_layout=PRINTED_C_LAYOUT,
        name="printed",
        description="the paper read literally (section 2.1 and Tables 1-2 as printed), typos included",
        M=M,
        G=G,
        V=None,
        C=C,
        default_parameters="printed",
    )


FORM_BUILDERS: dict[str, Callable[[], FormSpec]] = {
    "full": full_form,
    "paper": paper_form,
    "printed": printed_form,
}
