"""Entry-by-entry comparison of a form with the derivation, in the canonical trig basis.

Entries are M_ij (i <= j), G_i and the coefficients h_i[qd_j qd_k] of the velocity torque
h = C qd (the matrix C itself is a factorisation, not unique, so h is what is compared; a finding
in h_i[qd_j qd_k] concerns the entries C_ij (its qd_k part) and C_ik (its qd_j part)). The
frozen-wrist forms are compared at q4 = q5 = 0.

For each entry and trig monomial:

* **spurious**: the form has it, the derivation's coefficient is exactly zero;
* **missing**: the derivation has it, the form does not; *significant* when it exceeds 1 % of
  the largest coefficient of the same torque equation (row i of M, G and h alike: an h
  coefficient has the unit of M, kg m^2; AKB dropped terms below such a threshold);
* **wrong coefficient**: both have it, but the form's coefficient, evaluated at the constants
  recomputed from the link data, differs from the derivation's. (A coefficient that matches at
  the recomputed constants is right in structure; if the printed or corrected values then
  differ, that is a finding about the constants, reported in that section.)

Each entry with findings is explained constant by constant against the form "full", whose
expressions match the derivation exactly at the recomputed constants (the audit checks this), so
its symbols name the derivation's terms. Terms that are extra in one entry and lacking in another
of the same kind are reported as misplaced.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from .ring import AuditRing, FormPolys

__all__ = ["Term", "EntryComparison", "compare_form", "entry_tables"]

Kin = tuple[int, ...]
Con = tuple[int, ...]
Content = dict[Kin, dict[Con, Fraction]]

SIGNIFICANCE = 0.01


@dataclass(frozen=True)
class Term:
    """One trig monomial of one entry.

    Attributes
    ----------
    monomial : str
        E.g. ``cos(q2)*sin(q3)``.
    form : str
        The form's coefficient in the constants (e.g. ``2*I8 + I11``), or "0".
    form_value : float
        That coefficient at the form's own constants.
    recomputed_value : float
        That coefficient at the constants recomputed from the link data.
    derived : float
        The derivation's coefficient.
    reference : str
        The coefficient of the form "full" in the constants (the derivation's term, named).
    significant : bool
        Above 1 % of the row's largest coefficient.
    """

    monomial: str
    form: str
    form_value: float
    recomputed_value: float
    derived: float
    reference: str
    significant: bool


@dataclass(frozen=True)
class EntryComparison:
    """The comparison of one entry of a form with the derivation."""

    form: str
    entry: str
    kind: str  # "M", "G" or "h"
    spurious: tuple[Term, ...] = ()
    missing: tuple[Term, ...] = ()
    wrong: tuple[Term, ...] = ()
    pure_numbers: tuple[str, ...] = ()  # monomials whose coefficient has a pure-number part
    constants: tuple[str, ...] = ()  # per-constant differences against "full"
    factors: tuple[str, ...] = ()  # constants whose terms are all a fixed multiple of the derivation's
    wrong_angles: tuple[tuple[str, str, str], ...] = ()  # (constant, form's terms, derivation's terms), disjoint
    extra_constants: tuple[str, ...] = ()  # constants the form uses here and the derivation does not
    lacking_constants: tuple[str, ...] = ()  # the reverse
    name_clashes: tuple[tuple[str, str], ...] = ()  # (paper's name, constant it must be) confirmed numerically
    effect: float = 0.0  # largest |form - derivation| over the sample states (form's own constants)
    at_zero: tuple[float, float] = (0.0, 0.0)  # (form, derivation) at q = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def structural(self) -> bool:
        """True when the entry's monomials or coefficients are wrong (not only small omissions)."""
        return bool(self.spurious or self.wrong or self.pure_numbers or any(t.significant for t in self.missing))


def _vlabel(ar: AuditRing, kin: Kin) -> tuple[Kin, str]:
    """Split a kinematic monomial into its trig part and the qd label."""
    tr = ar.tr
    trig = list(kin)
    parts = []
    for k in range(tr.n):
        e = kin[tr._v[k]]
        trig[tr._v[k]] = 0
        if e:
            parts.append(f"qd{k + 1}" if e == 1 else f"qd{k + 1}^{e}")
    return tuple(trig), "*".join(parts)


def entry_tables(ar: AuditRing, fp: FormPolys, frozen: bool) -> dict[str, tuple[str, int, Content]]:
    """Every entry of a form: label -> (kind, row, {trig monomial: {constant monomial: coeff}})."""
    tr, n = ar.tr, ar.tr.n
    prep = ar.freeze if frozen else (lambda p: p)
    out: dict[str, tuple[str, int, Content]] = {}
    for i in range(n):
        for j in range(i, n):
            out[f"M{i + 1}{j + 1}"] = ("M", i, tr.split(prep(fp.M[i][j])))
        out[f"G{i + 1}"] = ("G", i, tr.split(prep(fp.G[i])))
        for kin, cons in tr.split(prep(fp.h[i])).items():
            trig, vl = _vlabel(ar, kin)
            label = f"h{i + 1}[{vl}]"
            out.setdefault(label, ("h", i, {}))[2][trig] = cons
    return out


def _value(cons: dict[Con, Fraction], values: np.ndarray) -> float:
    total = 0.0
    for con, coeff in cons.items():
        term = float(coeff)
        for k, e in enumerate(con):
            if e:
                term *= values[k] ** e
        total += term
    return total


def _text(ar: AuditRing, cons: dict[Con, Fraction] | None) -> str:
    if not cons:
        return "0"
    parts = []
    for con, coeff in sorted(cons.items(), key=lambda kv: ar.tr.const_label(kv[0])):
        label = ar.tr.const_label(con)
        c = f"{coeff}" if coeff.denominator != 1 else f"{coeff.numerator}"
        if label == "1":
            parts.append(c)
        else:
            parts.append(label if coeff == 1 else (f"-{label}" if coeff == -1 else f"{c}*{label}"))
    return " + ".join(parts).replace("+ -", "- ")


def _by_constant(content: Content) -> dict[Con, dict[Kin, Fraction]]:
    out: dict[Con, dict[Kin, Fraction]] = {}
    for kin, cons in content.items():
        for con, coeff in cons.items():
            out.setdefault(con, {})[kin] = coeff
    return out


def _trig_text(ar: AuditRing, d: dict[Kin, Fraction] | None) -> str:
    if not d:
        return "0"
    parts = []
    for kin, coeff in sorted(d.items()):
        c = f"{coeff}" if coeff.denominator != 1 else f"{coeff.numerator}"
        mono = ar.tr.kin_label(kin)
        parts.append(c if mono == "1" else (mono if coeff == 1 else (f"-{mono}" if coeff == -1 else f"{c}*{mono}")))
    return " + ".join(parts).replace("+ -", "- ")


def ar_kin(ar: AuditRing, label: str, content: Content) -> Kin:
    """The kinematic monomial of ``content`` whose label is ``label``."""
    for kin in content:
        if ar.tr.kin_label(kin) == label:
            return kin
    raise KeyError(label)


def factor_differences(ar: AuditRing, fb: dict[Con, dict[Kin, Fraction]],
                       rb: dict[Con, dict[Kin, Fraction]]) -> list[str]:  # fmt: skip
    """Constants whose terms in the form are all one fixed multiple r != 1 of the derivation's."""
    out = []
    for con in sorted(set(fb) & set(rb), key=lambda c: ar.tr.const_label(c)):
        f, r = fb[con], rb[con]
        if sum(con) != 1 or set(f) != set(r):
            continue
        ratios = {f[k] / r[k] for k in f}
        if len(ratios) == 1:
            (ratio,) = ratios
            if ratio != 1:
                out.append(f"{ar.tr.const_label(con)} x{ratio}")
    return out


def _trig_values(ar: AuditRing, kins: Iterable[Kin], q: np.ndarray) -> dict[Kin, np.ndarray]:
    tr = ar.tr
    S, Cc = np.sin(q), np.cos(q)
    out = {}
    for kin in kins:
        val = np.ones(q.shape[0])
        for k in range(tr.n):
            es, ec = kin[tr._s[k]], kin[tr._c[k]]
            if es:
                val = val * S[:, k] ** es
            if ec:
                val = val * Cc[:, k] ** ec
        out[kin] = val
    return out


def compare_form(ar: AuditRing, fp: FormPolys, recomputed: np.ndarray, *, akb: dict[str, str] | None = None,
                 samples: int = 400, seed: int = 7) -> list[EntryComparison]:  # fmt: skip
    """Compare every entry of ``fp`` with the derivation (see the module docstring).

    ``akb`` maps constant names to AKB names; with it, a constant the form uses where the
    derivation has none is tested as a name clash: if reading it as the constant whose AKB name it
    bears makes every wrong coefficient of the entry right, the clash is recorded.
    """
    frozen = fp.frozen_wrist
    F = entry_tables(ar, fp, frozen)
    D = entry_tables(ar, ar.derived, frozen)
    R = entry_tables(ar, ar.form("full"), frozen)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (samples, ar.tr.n))
    if frozen:
        q[:, 3:5] = 0.0

    # Row scales of the derivation (largest coefficient per kind and row).
    scale: dict[tuple[str, int], float] = {}
    for kind, row, content in D.values():
        for cons in content.values():
            scale[(kind, row)] = max(scale.get((kind, row), 0.0), abs(_value(cons, recomputed)))
    for label, (kind, _row, _) in D.items():
        if kind == "M":  # M_ij belongs to rows i and j
            i, j = int(label[1]) - 1, int(label[2]) - 1
            s = max(scale.get(("M", i), 0.0), scale.get(("M", j), 0.0))
            scale[("M", i)] = scale[("M", j)] = s
    for i in range(ar.tr.n):  # a velocity coefficient counts against the inertia of its equation
        scale[("h", i)] = max(scale.get(("h", i), 0.0), scale.get(("M", i), 0.0))

    out = []
    for label in sorted(set(F) | set(D), key=lambda s: (s[0], s)):
        kind, row, f_content = F.get(label, (None, None, {}))
        kind_d, row_d, d_content = D.get(label, (None, None, {}))
        kind = kind or kind_d
        row = row if row is not None else row_d
        r_content = R.get(label, (None, None, {}))[2]
        sc = scale.get((kind, row), 0.0) or 1.0
        spurious, missing, wrong, pure = [], [], [], []
        for kin in sorted(set(f_content) | set(d_content)):
            fc, dc = f_content.get(kin, {}), d_content.get(kin, {})
            fv = _value(fc, fp.values) if fc else 0.0
            rv = _value(fc, recomputed) if fc else 0.0
            dv = _value(dc, recomputed) if dc else 0.0  # the derivation's coefficients are pure numbers
            term = Term(
                monomial=ar.tr.kin_label(kin), form=_text(ar, fc), form_value=fv, recomputed_value=rv, derived=dv,
                reference=_text(ar, r_content.get(kin)), significant=abs(dv if not fc else rv - dv) > SIGNIFICANCE * sc,
            )  # fmt: skip
            if any(sum(con) == 0 for con in fc):
                pure.append(term.monomial)
            if fc and not dc:
                spurious.append(term)
            elif dc and not fc:
                missing.append(term)
            elif abs(rv - dv) > 1e-9 * sc:
                wrong.append(term)
        # Constant by constant against "full" (the derivation's terms with names).
        consts, extra, lacking, angles = [], [], [], []
        fb, rb = _by_constant(f_content), _by_constant(r_content)
        for con in sorted(set(fb) | set(rb), key=lambda c: ar.tr.const_label(c)):
            if fb.get(con) != rb.get(con):
                name = ar.tr.const_label(con)
                f_text, r_text = _trig_text(ar, fb.get(con)), _trig_text(ar, rb.get(con))
                consts.append(f"{name}: form {f_text}; derivation {r_text}")
                if con not in rb and sum(con) == 1:
                    extra.append(name)
                if con not in fb and sum(con) == 1:
                    lacking.append(name)
                # A wrong angle: the constant multiplies only monomials the derivation gives it none of.
                if sum(con) == 1 and fb.get(con) and rb.get(con) and not set(fb[con]) & set(rb[con]):
                    angles.append((name, f_text, r_text))
        factors = tuple(factor_differences(ar, fb, rb))
        clashes: list[tuple[str, str]] = []
        if wrong and akb:  # read every extra constant as the one whose AKB name it bears, all at once
            index = {nm: k for k, nm in enumerate(ar.names)}
            pairs = [(x, y) for x in extra for y, akb_name in akb.items() if akb_name == x and y != x]
            trial = recomputed.copy()
            for x, y in pairs:
                trial[index[x]] = recomputed[index[y]]
            if pairs and all(abs(_value(f_content[ar_kin(ar, t.monomial, f_content)], trial) - t.derived) <= 1e-9 * sc
                             for t in wrong):  # fmt: skip
                clashes = pairs
        # Numeric effect with the form's own constants.
        kins = set(f_content) | set(d_content)
        tv = _trig_values(ar, kins, q)
        delta = np.zeros(samples)
        for kin in kins:
            delta += (_value(f_content.get(kin, {}), fp.values) - _value(d_content.get(kin, {}), recomputed)) * tv[kin]
        zero = _trig_values(ar, kins, np.zeros((1, ar.tr.n)))
        f0 = sum(_value(f_content.get(k, {}), fp.values) * zero[k][0] for k in kins)
        d0 = sum(_value(d_content.get(k, {}), recomputed) * zero[k][0] for k in kins)
        if spurious or missing or wrong or pure or consts:
            out.append(EntryComparison(
                form=fp.name, entry=label, kind=kind, spurious=tuple(spurious), missing=tuple(missing),
                wrong=tuple(wrong), pure_numbers=tuple(pure), constants=tuple(consts), factors=factors,
                wrong_angles=tuple(angles),
                extra_constants=tuple(extra), lacking_constants=tuple(lacking), effect=float(np.abs(delta).max()),
                at_zero=(float(f0), float(d0)), name_clashes=tuple(clashes),
            ))  # fmt: skip
    return out


def misplaced(ar: AuditRing, fp: FormPolys,
              comparisons: list[EntryComparison]) -> list[tuple[str, str, int, int, tuple[str, ...]]]:  # fmt: skip
    """Entries whose extra terms (against "full") are what another entry of the same kind lacks.

    Only entries that are numerically wrong (spurious or wrong-coefficient terms) are searched,
    and only for terms absent from the entry's own reference (a coefficient that merely differs
    is not a moved term). A target B is scored by (equal + overlap) / |extra | lacking_B|, where
    overlap counts the extra terms B lacks and equal those among them with B's coefficient: the
    score rewards exact agreement and penalises a target whose own content stays unexplained.
    Returns (from, to, equal terms, extra terms, differences) where at least two terms, and half
    of the extra ones, are found at the target; ``differences`` compares the moved terms with the
    target's constant by constant (fixed factors, constants missing or extra).
    """
    frozen = fp.frozen_wrist
    F = entry_tables(ar, fp, frozen)
    R = entry_tables(ar, ar.form("full"), frozen)
    wrong = {c.entry for c in comparisons if c.spurious or c.wrong}

    def terms(content: Content) -> dict[tuple[Kin, Con], Fraction]:
        return {(kin, con): c for kin, cons in content.items() for con, c in cons.items() if sum(con) == 1}

    out = []
    for a in sorted(wrong):
        fa, ra = terms(F[a][2]), terms(R.get(a, ("", 0, {}))[2])
        extra = {k: v for k, v in fa.items() if k not in ra}
        if len(extra) < 2:
            continue
        best, best_score, best_counts = None, 0.0, (0, 0)
        for b, (kind, _, rb_content) in R.items():
            if b == a or kind != F[a][0]:
                continue
            rb, fb = terms(rb_content), terms(F.get(b, ("", 0, {}))[2])
            lacking = {k: v for k, v in rb.items() if fb.get(k) != v}
            equal = sum(1 for k, v in extra.items() if lacking.get(k) == v)
            overlap = len(extra.keys() & lacking.keys())
            score = (equal + overlap) / len(extra.keys() | lacking.keys()) if overlap else 0.0
            if score > best_score:
                best, best_score, best_counts = b, score, (equal, overlap)
        equal, overlap = best_counts
        if best is not None and overlap >= 2 and overlap >= 0.5 * len(extra) and equal >= 1:
            moved: Content = {}
            for (kin, con), v in extra.items():
                moved.setdefault(kin, {})[con] = v
            for kin, cons in F[a][2].items():  # pure numbers travel with the moved terms
                for con, v in cons.items():
                    if sum(con) == 0:
                        moved.setdefault(kin, {})[con] = v
            fb, rb = _by_constant(moved), _by_constant(R[best][2])
            diffs = factor_differences(ar, fb, rb)
            diffs += [f"{ar.tr.const_label(c)} absent" for c in rb if c not in fb and sum(c) == 1]
            if any(sum(c) == 0 for c in fb):
                diffs.append("a pure number among them")
            out.append((a, best, equal, len(extra), tuple(diffs)))
    return out
