"""The wearers in the feasibility check (issue 41): the holding torque of the arm carrying any wearer of a population.

The feasibility check (:mod:`.feasibility`) bounds the torque that holding the region's references needs over the
plant set's box of constants. A population of wearers (``[premises] feasibility_wearers``, the ``[vary] patient``
syntax: body mass, stature, sexes, table, spread) enters it as a larger box, soundly:

1. The explicit ``full`` form carries a wearer on the AKB arm exactly as changes of its own constants
   (:func:`exo_design.patient.wearer.wearing`, route 1): the segments lie along the directions its links' own
   parameters take. The change is linear in the wearer-only chain's inertial parameters, which are linear in each
   segment's monomials mu = (m, m c, m c^2, I_f, I_t, I_l) (mass, first and second moment along the segment's axis,
   principal moments): Delta K = Phi mu. Phi is identified here from wearers with explicit segment values (least
   squares over more wearers than unknowns) and accepted only when it reproduces them to :data:`FIT_TOLERANCE`,
   at the population's extreme wearers too.
2. Over the population each monomial lies in an interval: masses m = f_m m_bar, m_bar = body mass x the table's
   fraction; centres c = f_c c_bar, c_bar = the table's fraction of the segment's length, proportional to stature;
   moments I = f_I m_bar (length r)^2; the spread's factors f in [1 - spread, 1 + spread]. Every monomial is a
   product of positive factors, each monotone in one input, so its interval's ends are the products of the
   factors' ends (the hull over the sexes).
3. Delta K then lies in the interval sum of Phi's columns times those intervals (each end rounded outwards by
   :data:`SLACK`), and the plant set's box nominal +- tolerance widens by it, constant by constant.

The feasibility check over the widened box is then sound for every wearer of the population on every plant of the
plant set. It is a statement about the drives; the delta premises (c, v, gamma) still hold the arm's constants only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from ...errors import ComputationError

__all__ = ["MONOMIALS", "WearerBox", "wearer_box", "population_doc"]

#: A segment's monomials, in the order of Phi's columns (per segment of exo_design.patient.anthropometry.SEGMENTS).
MONOMIALS = ("m", "mc", "mc2", "I_f", "I_t", "I_l")
#: How closely Phi must reproduce the wearers' constants (relative to the largest change).
FIT_TOLERANCE = 1e-9
#: Outward rounding of each end of the constants' box (relative to the sum of the terms' magnitudes).
SLACK = 1e-9


@dataclass(frozen=True)
class WearerBox:
    """The changes of the plant form's constants over a population: per constant name, [low, high]."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def as_dict(self) -> dict[str, list[float]]:
        return {k: [lo, hi] for k, lo, hi in zip(self.names, self.low, self.high, strict=True)}


def population_doc(pop: Any) -> dict[str, Any]:
    """A population as its TOML/JSON table (the ``[vary] patient`` keys)."""
    out: dict[str, Any] = {"body_mass": list(pop.body_mass), "sex": list(pop.sexes), "table": pop.table,
                           "spread": pop.spread}  # fmt: skip
    if pop.stature is not None:
        out["stature"] = list(pop.stature)
    return out


def _given(mu: np.ndarray) -> tuple:
    """Explicit segment values with monomials ``mu`` (per segment m, c, inertia from m, m c and the moments)."""
    from ...patient.anthropometry import SEGMENTS

    out = []
    for k, name in enumerate(SEGMENTS):
        m, mc, _, i_f, i_t, i_l = mu[6 * k : 6 * k + 6]
        out.append((name, (("com", float(mc / m)), ("inertia", (float(i_f), float(i_t), float(i_l))),
                           ("mass", float(m)))))  # fmt: skip
    return tuple(out)


def _monomials(given: tuple) -> np.ndarray:
    from ...patient.anthropometry import SEGMENTS

    g = {s: dict(v) for s, v in given}
    out = []
    for name in SEGMENTS:
        m, c, (i_f, i_t, i_l) = g[name]["mass"], g[name]["com"], g[name]["inertia"]
        out += [m, m * c, m * c * c, i_f, i_t, i_l]
    return np.array(out, dtype=float)


def _shift(base: Any, arm: Any, patient: Any) -> np.ndarray:
    from ...patient.wearer import _as_constants, wearer_only

    dp = _as_constants(base, wearer_only(arm, patient))
    if dp is None:
        raise ComputationError(f"the {base.form} form cannot carry the wearer as changes of its constants: the "
                               "feasibility check cannot hold the population")  # fmt: skip
    return dp


def _phi(base: Any, arm: Any) -> np.ndarray:
    """Phi (constants x 18): the constants' change per unit of each segment monomial (module docstring, step 1)."""
    from ...patient import Patient

    rng = np.random.default_rng(41)
    samples, shifts = [], []
    for _ in range(30):
        mu = []
        for _seg in range(3):
            m, c = rng.uniform(0.3, 4.0), rng.uniform(0.02, 0.2)
            a, b = rng.uniform(1e-3, 3e-2, 2)
            mu += [m, m * c, m * c * c, a, b, rng.uniform(abs(a - b) + 1e-4, a + b)]
        mu = np.array(mu)
        samples.append(mu)
        shifts.append(_shift(base, arm, Patient(body_mass=70.0, stature=1.75, sex="male", given=_given(mu))))
    U, D = np.array(samples), np.array(shifts)
    phi = np.linalg.lstsq(U, D, rcond=None)[0].T
    scale = float(np.abs(D).max())
    if float(np.abs(U @ phi.T - D).max()) > FIT_TOLERANCE * scale:
        raise ComputationError("the wearer's change of the constants is not linear in the segments' monomials")
    return phi


def _intervals(pop: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per monomial, its interval over the population (module docstring, step 2)."""
    from ...patient.anthropometry import SEGMENTS, load_table

    table = load_table(pop.table)
    s = pop.spread
    lo, hi = np.full(6 * len(SEGMENTS), np.inf), np.full(6 * len(SEGMENTS), -np.inf)
    for sex in pop.sexes:
        st_ref = table.reference[sex][0]
        st_lo, st_hi = pop.stature if pop.stature is not None else (st_ref, st_ref)
        for k, name in enumerate(SEGMENTS):
            r = table.rows[name][sex]
            m = np.array(pop.body_mass) * r.mass_percent / 100.0
            length = r.length_mm / 1000.0 * np.array([st_lo, st_hi]) / st_ref
            c = length * r.com_percent / 100.0
            f = np.array([1.0 - s, 1.0 + s])
            ends = [m * f, m * c * f**2, m * c * c * f**3]
            for radius in (r.r_sagittal_percent, r.r_transverse_percent, r.r_longitudinal_percent):
                ends.append(m * (length * radius / 100.0) ** 2 * f)
            for j, e in enumerate(ends):
                lo[6 * k + j] = min(lo[6 * k + j], float(e[0]))
                hi[6 * k + j] = max(hi[6 * k + j], float(e[1]))
    return lo, hi


def _extremes(pop: Any) -> list[Any]:
    """The population's extreme wearers (the ends of mass and stature for each sex, the spread's ends)."""
    from ...patient import Patient
    from ...patient.population import with_factors

    out = []
    for sex in pop.sexes:
        for bm in pop.body_mass:
            for st in pop.stature or (None,):
                p = Patient(body_mass=bm, stature=st if st is not None else 1.75, sex=sex, table=pop.table)
                out.append(p)
                if pop.spread > 0:
                    out.append(with_factors(p, np.full((3, 3), 1.0 + pop.spread)))
                    out.append(with_factors(p, np.full((3, 3), 1.0 - pop.spread)))
    return out


@cache
def wearer_box(pop: Any, *, plant: str = "full") -> WearerBox:
    """The changes of ``plant``'s constants over the population ``pop`` (module docstring), on the AKB arm (memoised
    per population and form: the identification takes a few seconds).

    Raises
    ------
    ComputationError
        When the form cannot carry the wearers as changes of its constants.
    """
    from ...model.core import build_model
    from ...model.links import load_links

    base, arm = build_model(plant), load_links()
    phi = _phi(base, arm)
    for p in _extremes(pop):  # the identified map reproduces the population's own extreme wearers
        from ...patient import segments

        given = tuple((sg.name, (("com", sg.com), ("inertia", sg.inertia), ("mass", sg.mass))) for sg in segments(p))
        d = _shift(base, arm, p)
        if float(np.abs(phi @ _monomials(given) - d).max()) > 1e-7 * max(1.0, float(np.abs(d).max())):
            raise ComputationError(f"the wearer's change of the constants is not reproduced for {p.label()}")
    lo, hi = _intervals(pop)
    pos, neg = np.clip(phi, 0.0, None), np.clip(phi, None, 0.0)
    low = pos @ lo + neg @ hi
    high = pos @ hi + neg @ lo
    mag = np.abs(phi) @ np.maximum(np.abs(lo), np.abs(hi))
    low, high = low - SLACK * mag - 1e-15, high + SLACK * mag + 1e-15
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ComputationError("cannot bound the wearers' change of the constants: not finite")
    return WearerBox(names=tuple(base.params.names), low=tuple(float(x) for x in low),
                     high=tuple(float(x) for x in high))  # fmt: skip
