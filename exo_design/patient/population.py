"""A population of wearers: the ``[vary] patient`` a campaign draws from, and a check's pass fraction per stratum.

``[vary] patient = { body_mass = [lo, hi], stature = [lo, hi], sex = ["female", "male"], table = "..." }``: each
run draws a body mass and a stature uniformly (stature, when not given, is the table's reference subject of the
drawn sex) and a sex with equal chances. A check's rows are grouped by sex and body-mass band
(:data:`MASS_BANDS`).

``spread = 0.2`` (a fraction in [0, 1]): the plant's wearer differs from the entered one (the drawn body mass,
stature and sex with the table's means, which the controller's model carries; issue 41) by a factor drawn
uniformly in [1 - spread, 1 + spread] on every segment's mass, centre of mass and inertia (its three principal
moments together), drawn after the wearer. 20 % is the clinical specification's choice, not a measurement: a site
replaces it with the spread its own measurements of its wearers show.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import check_keys, get_number, get_string
from ..errors import ConfigError
from .anthropometry import BODY_MASS, SEGMENTS, SEXES, STATURE, Patient, load_table, segments, shipped_tables

__all__ = ["Population", "parse_population", "patient_strata", "with_factors", "patient_inputs", "patient_from_inputs",
           "MASS_BANDS", "POPULATION_KEYS", "SPREAD_FIELDS"]

#: (required, optional) keys of ``[vary] patient``.
POPULATION_KEYS = (frozenset({"body_mass"}), frozenset({"stature", "sex", "table", "spread"}))
#: The segment parameters a spread scales, per segment (the inertia's three moments by one factor).
SPREAD_FIELDS = ("mass", "com", "inertia")
#: The body-mass bands (kg) of the strata a check reports, by sex.
MASS_BANDS = (60.0, 80.0, 100.0)


@dataclass(frozen=True)
class Population:
    """The wearers a campaign draws: body mass [lo, hi] kg, stature [lo, hi] m (None: the table's reference of each
    sex), the sexes and the table."""

    body_mass: tuple[float, float]
    stature: tuple[float, float] | None
    sexes: tuple[str, ...]
    table: str = "de_leva_1996"
    spread: float = 0.0  # the plant's segments differ from the entered wearer's by up to this fraction

    def at(self, u_mass: float, u_stature: float, k_sex: int) -> Patient:
        """The wearer at the fractions u of the intervals and the k-th sex."""
        sex = self.sexes[k_sex]
        lo, hi = self.body_mass
        height = (self.stature[0] + u_stature * (self.stature[1] - self.stature[0]) if self.stature
                  else load_table(self.table).reference[sex][0])  # fmt: skip
        return Patient(body_mass=lo + u_mass * (hi - lo), stature=height, sex=sex, table=self.table)

    def draw(self, rng: np.random.Generator) -> Patient:
        """One wearer (three draws of ``rng``, in a fixed order; then, with a spread, one factor per segment and
        parameter of :data:`SPREAD_FIELDS`)."""
        u_mass, u_stature, k_sex = float(rng.uniform()), float(rng.uniform()), int(rng.integers(len(self.sexes)))
        who = self.at(u_mass, u_stature, k_sex)
        if self.spread <= 0:
            return who
        factors = rng.uniform(1.0 - self.spread, 1.0 + self.spread, (len(SEGMENTS), len(SPREAD_FIELDS)))
        return with_factors(who, factors)


def with_factors(patient: Patient, factors: Any) -> Patient:
    """The patient whose segments are the table's (for his body mass, stature and sex) scaled by ``factors``
    ((segments, :data:`SPREAD_FIELDS`): mass, centre of mass, inertia), given explicitly (``Patient.given``)."""
    import dataclasses

    f = np.asarray(factors, dtype=float).reshape(len(SEGMENTS), len(SPREAD_FIELDS))
    given = []
    for seg, (fm, fc, fi) in zip(segments(dataclasses.replace(patient, given=())), f, strict=True):
        given.append((seg.name, (("com", seg.com * float(fc)), ("inertia", tuple(float(fi) * x for x in seg.inertia)),
                                 ("mass", seg.mass * float(fm)))))  # fmt: skip
    return dataclasses.replace(patient, given=tuple(given))


def patient_inputs(patient: Patient) -> dict[str, Any]:
    """A drawn patient as a run's JSON inputs (its explicit segment values under ``segments``)."""
    out: dict[str, Any] = {"body_mass": patient.body_mass, "stature": patient.stature, "sex": patient.sex,
                           "table": patient.table}  # fmt: skip
    if patient.given:
        out["segments"] = {seg: {k: (list(v) if isinstance(v, tuple) else v) for k, v in vals}
                           for seg, vals in patient.given}  # fmt: skip
    return out


def patient_from_inputs(inputs: Mapping[str, Any]) -> Patient:
    """The patient of :func:`patient_inputs` (the run's record), as it was drawn."""
    given = tuple((seg, tuple(sorted((k, tuple(v) if isinstance(v, list) else float(v)) for k, v in vals.items())))
                  for seg, vals in inputs.get("segments", {}).items())  # fmt: skip
    return Patient(body_mass=float(inputs["body_mass"]), stature=float(inputs["stature"]), sex=str(inputs["sex"]),
                   table=str(inputs.get("table", "de_leva_1996")), given=given)  # fmt: skip


def parse_population(t: Any, *, file: str, where: str = "vary.patient") -> Population:
    """Check ``[vary] patient`` (module docstring); a bad field exits 2 naming it."""
    check_keys(t, file=file, where=where, required=POPULATION_KEYS[0], optional=POPULATION_KEYS[1])

    def interval(key: str, limits: tuple[float, float], unit: str) -> tuple[float, float]:
        v = t[key]
        if not isinstance(v, list) or len(v) != 2:
            raise ConfigError(f"expected [low, high] {unit}, found {v!r}", file=file, key=f"{where}.{key}")
        lo, hi = (get_number({f"{key}[{i}]": x}, f"{key}[{i}]", file=file, where=where) for i, x in enumerate(v, 1))
        if not limits[0] <= lo <= hi <= limits[1]:
            raise ConfigError(f"expected {limits[0]:g} <= low <= high <= {limits[1]:g} {unit}, found [{lo}, {hi}]",
                              file=file, key=f"{where}.{key}")  # fmt: skip
        return (lo, hi)

    mass = interval("body_mass", BODY_MASS, "kg")
    stature = interval("stature", STATURE, "m") if "stature" in t else None
    sexes = t.get("sex", ["male"])
    sexes = [sexes] if isinstance(sexes, str) else sexes
    if not isinstance(sexes, list) or not sexes or any(s not in SEXES for s in sexes) or len(set(sexes)) < len(sexes):
        raise ConfigError(f"expected one or more of {', '.join(SEXES)}, found {t.get('sex')!r}", file=file,
                          key=f"{where}.sex")  # fmt: skip
    table = get_string(t, "table", file=file, where=where, default="de_leva_1996")
    if table not in shipped_tables():
        raise ConfigError(f"unknown anthropometric table {table!r} (expected one of: {', '.join(shipped_tables())})",
                          file=file, key=f"{where}.table")  # fmt: skip
    spread = 0.0
    if "spread" in t:
        spread = get_number(t, "spread", file=file, where=where)
        if not 0.0 <= spread <= 1.0:
            raise ConfigError(f"expected a fraction in [0, 1] (0.2 is +-20 % on every segment's mass, centre of mass "
                              f"and inertia), found {spread!r}", file=file, key=f"{where}.spread")  # fmt: skip
    return Population(body_mass=mass, stature=stature, sexes=tuple(sexes), table=table, spread=spread)


def _label(sex: str, lo: float, hi: float) -> str:
    if lo == 0:
        return f"{sex}, under {hi:g} kg"
    if hi == math.inf:
        return f"{sex}, {lo:g} kg and over"
    return f"{sex}, {lo:g}-{hi:g} kg"


#: The requirements that are proofs about the design, not measurements of a run (left out of ``simulated``).
PROOF_REQUIREMENTS = ("certified", "guaranteed")


def patient_strata(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The pass fraction per patient stratum (sex, body-mass band of :data:`MASS_BANDS`) of a check's rows whose
    runs drew a wearer (``inputs.patient``, ``meets``); empty when none did. Each stratum also gives the fraction
    meeting each requirement (``requirements``, by the rows' margins) and every simulated one (``simulated``: all
    but :data:`PROOF_REQUIREMENTS`)."""
    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = {}
    for r in rows:
        p = (r.get("inputs") or {}).get("patient")
        if not p:
            continue
        band = int(np.searchsorted(MASS_BANDS, float(p["body_mass"]), side="right"))
        groups.setdefault((str(p["sex"]), band), []).append(r)
    edges = (0.0, *MASS_BANDS, math.inf)
    out = []
    for (sex, band), members in sorted(groups.items()):
        lo, hi = edges[band], edges[band + 1]
        kinds = sorted({k for r in members for k in (r.get("values") or {})})

        def meets(r: Mapping[str, Any], k: str) -> bool:
            v = (r.get("values") or {}).get(k)
            return isinstance(v, Mapping) and v.get("margin") is not None and float(v["margin"]) >= 0

        each = {k: sum(meets(r, k) for r in members) / len(members) for k in kinds}
        simulated = sum(r.get("status", "ok") == "ok" and all(meets(r, k) for k in kinds if k not in PROOF_REQUIREMENTS)
                        for r in members) / len(members)  # fmt: skip
        out.append({"stratum": _label(sex, lo, hi), "sex": sex, "body_mass": [lo, None if hi == math.inf else hi],
                    "runs": len(members), "fraction": sum(bool(r.get("meets")) for r in members) / len(members),
                    "simulated": simulated, "requirements": each})  # fmt: skip
    return out
