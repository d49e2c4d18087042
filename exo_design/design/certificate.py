"""The gain certificate: everything Lemma 1 and the switching law give for a design, as JSON.

``certify(design)`` and ``certify_many(designs)`` share one batched computation (the casadi
evaluations of every design run together), so a sweep is not a loop of single certificates.
``verify`` recomputes a certificate from the design it embeds and names every field that
differs.

What is computed (section 3.2, Lemma 1 and the switching law of section 3.3; n joints, the design's
``[arm]``, 5 by default):

1. gains k1, k2, l1, l2 (from poles with python-control, or given), A_K and A_L checked Hurwitz;
2. P_K, P_L from A^T P + P A = -I, the residual; ||P_K||, ||P_L||, ||K||, ||BK||; M and m;
   sigma = 2 sqrt(n) ||P_K|| + 4 sqrt(n) ||K|| ||P_K|| ||P_L||;
3. eps* = sup{e : T(eps) > 0 on (0, e)} by casadi, worst case over rho in [rho_min, rho_max] and
   every rate c' in [0, c]; the closed form at the same point beside it; d optimised when asked;
4. switching: theta0 = T0 = 1/(sigma eps0), eps_i = 1/(sigma a^i T0), the number of switches after
   which eps_i < eps*, and the dead-zone constant 2 M varsigma of theta-dot, varsigma =
   max(eps0 ||P_L||, ||P_K||);
5. the linear closed-loop check (:mod:`exo_design.design.linear`);
6. the LMI (:mod:`exo_design.design.lmi`, section ``lmi``): eps*_LMI by scan and bisection up to the
   linear limit, and float64-verified evidence (P, multipliers, margin, tracking bound) at eps*_LMI,
   at the operating eps and at every eps of the switching sequence below eps*_LMI down to Lemma 1's
   eps*; its own verdict and ``switches_to_certified``;
7. the sampled-data check (:mod:`exo_design.design.sampled`, section ``sampled``): eps_min at the
   design's ``[implementation]`` rate, delay and observer discretisation (1 kHz, one sample and
   "exact" when it declares none; the section says which), the certified eps window (eps_min,
   eps* of the deciding proof), and the spectral radius at the operating eps.

Two verdicts, ``verdicts = {"lemma1": ..., "lmi": ...}``; ``verdict`` is that of the proof the
design's ``[check] by`` names (default "lmi"), and decides the exit code, except that an operating
eps at which the sampled loop is unstable is never certified. The LMI certifies an operating eps
when it holds verified evidence there (without one: when eps*_LMI > 0).

Lemma 1's verdict: "certified" only when eps* is a finite positive number that a recomputation confirms
(the closed form agrees to :data:`CONFIRM_RTOL`, and T(eps) is positive definite by float64
eigenvalues at eps*/1000, eps*/2 and eps* (1 - 1e-6)), and, if an operating eps is given,
eps < eps* and the linear closed loop is stable there; "not certified" otherwise. The reasons
say which. A number that overflowed or a NaN anywhere in the chain never becomes a verdict: it
raises :class:`~exo_design.errors.ComputationError` (exit code 3), and the design's documented
ranges (:data:`~exo_design.design.spec.LIMITS`) keep the chain in float64's range.

Provenance: ``input_sha256`` is the SHA-256 of the design file as read (of the canonical design
when it was built in Python), ``design_sha256`` that of the canonical design content, and
``input`` the file's text with the ``--set`` overrides applied to it; :func:`verify` rebuilds the
design from that input and refuses a certificate whose hashes, design, verdict or numbers do not
follow from it. It does not solve the LMI again: it re-checks every evidence entry by float64
eigenvalues and rebuilds the LMI's section from the entries that verify.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..config import describe
from ..errors import ComputationError, ConfigError
from ..version import __version__
from .gains import design_gains
from .lemma1 import (
    eps_star_casadi,
    eps_star_closed_form,
    optimize_d_many,
    sigma,
    solve_lyapunov,
    worst_case_many,
)
from .linear import linear_check_many
from .premises import premises_section
from .spec import Design, load_design, parse_design, parse_design_text

__all__ = ["Certificate", "verdict_text", "certify", "certify_many", "certify_cached", "verify",
           "trajectory_certificate", "SCHEMA", "FIELDS", "VERDICTS",
           "VERIFY_RTOL", "CONFIRM_RTOL"]  # fmt: skip

SCHEMA = "exo_design.certificate/5"  # 2: provenance, verdicts confirmed; 3: LMI; 4: sampled check; 5: premises
_PROOF_NAMES = {"lmi": "LMI", "lemma1": "Lemma 1"}
VERIFY_RTOL = 1e-9  # relative tolerance of verify on every number (machine-to-machine rounding)
LYAPUNOV_RTOL = 1e-10  # |A^T P + P A + I| relative to 1 + 2 ||A|| ||P||: beyond it P is not trusted
CONFIRM_RTOL = 1e-9  # the closed form must agree with casadi's eps* this closely for a "certified" verdict
_NOT_RECOMPUTED = ("input_sha256", "exo_design_version", "source", "input")

#: The verdicts a certificate's ``verdict`` (and each proof's) may hold.
VERDICTS = ("certified", "not certified", "not computed")
_N, _NN, _I, _IN, _S, _B, _BN, _A = "number", "number|null", "integer", "integer|null", "string", "boolean", \
    "boolean|null", "array"  # fmt: skip
#: The certificate's fields, table by table ("" is the top level): name -> (JSON types, what it is; unit). A
#: reader (:meth:`Certificate.from_json`) checks the top level and its sections against it, and the JSON Schema
#: (``exo-design schema certificate``, :mod:`exo_design.formats`) is built from it. A name that ends in "?" is
#: optional; "|null" marks a number JSON cannot hold as such (an unbounded eps is written as null).
FIELDS: dict[str, dict[str, tuple[str, str]]] = {
    "": {
        "schema": (_S, "the format and its version"),
        "exo_design_version": (_S, "the version that wrote it"),
        "input_sha256": (_S, "SHA-256 of the design file as read (hex)"),
        "design_sha256": (_S, "SHA-256 of the canonical design content (hex)"),
        "source": (_S, "the design's file or shipped name"),
        "design": ("object", "the design, in the design-file layout"),
        "gains": ("object", "k1, k2, l1, l2 of A_K and A_L"),
        "eigenvalues": ("object", "A_K and A_L's eigenvalues, [re, im] each (1/s at eps = 1)"),
        "norms": ("object", "||P_K||, ||P_L||, ||K||, ||BK||"),
        "M": (_N, "the largest eigenvalue over P_K and P_L (Lemma 1)"),
        "m": (_N, "the smallest eigenvalue over P_K and P_L (Lemma 1)"),
        "sigma": (_N, "2 sqrt(n) ||P_K|| + 4 sqrt(n) ||K|| ||P_K|| ||P_L|| (eq. after Lemma 1)"),
        "n_joints": (_I, "joints"),
        "lyapunov_residual": (_N, "|A^T P + P A + I| of both Lyapunov equations"),
        "eps_star": (_NN, "Lemma 1's eps* (null: T(eps) positive definite for every eps)"),
        "eps_star_closed_form": (_NN, "eps* by the closed form"),
        "eps_star_relative_difference": (_NN, "between casadi's eps* and the closed form"),
        "eps_star_newton_residual": (_NN, "of the Newton refinement of eps*"),
        "worst_rho": (_N, "the rho at which eps* is smallest"),
        "worst_c": (_N, "the rate c at which eps* is smallest"),
        "d": (_N, "the Lyapunov weight d"),
        "d_optimized": (_B, "d chosen to maximise eps*"),
        "d_at_bound": (_B, "the optimal d lies at a bound of d_bounds"),
        "operating_eps": (_NN, "[check] eps, the eps certified for operation (null: none given)"),
        "switching": ("object", "the switching law's thresholds and eps sequence (section 3.3)"),
        "linear_check": ("object", "the linear closed loop's stability against eps"),
        "lmi": ("object", "the LMI: eps*_LMI, its scan and float64-verified evidence"),
        "sampled": ("object", "the sampled-data check: eps_min and the certified eps window"),
        "verdicts": ("object", "each proof's verdict"),
        "certified_by": (_S, "the proof that decides: lemma1 or lmi"),
        "verdict": (_S, "the deciding verdict"),
        "verdict_text": (_S, "the verdict with what it rests on"),
        "premises": ("object", "Assumption 1's constants and where they come from"),
        "guarantee": ("object|null", "the guaranteed ultimate bound on the supervisor's path (null: not computed)"),
        "reasons": (_A, "why, one line each"),
        "input?": ("object", "the design file's text and the --set overrides applied to it"),
    },
    "gains": {k: (_N, "gain") for k in ("k1", "k2", "l1", "l2")},
    "eigenvalues": {"A_K": (_A, "[[re, im], [re, im]] (1/s)"), "A_L": (_A, "[[re, im], [re, im]] (1/s)")},
    "norms": {k: (_N, "spectral norm") for k in ("P_K", "P_L", "K", "BK")},
    "switching": {
        "theta0": (_N, "theta(0) = T0"), "T0": (_N, "1 / (sigma eps0)"), "eps0": (_N, "eps(0)"),
        "a": (_N, "the thresholds' growth"), "mu": (_N, "theta's rate"),
        "switches_to_certified": (_I, "switches after which eps_i < eps*"),
        "eps_sequence": (_A, "eps_i = 1 / (sigma a^i T0)"), "varsigma": (_N, "max(eps0 ||P_L||, ||P_K||)"),
        "dead_zone_constant": (_N, "2 M varsigma: theta-dot's dead zone is this times eps"),
    },
    "linear_check": {
        "stable": (_B, "the linear loop is stable at the checked eps"), "eps": (_NN, "the checked eps"),
        "max_real_part": (_NN, "of the closed loop's eigenvalues (1/s)"), "worst_rho": (_NN, "rho of that"),
        "eps_max_stable": (_NN, "the largest eps with a stable linear loop"),
        "eps_scan_max": (_N, "the scan's top"), "ratio_to_eps_star": (_NN, "eps_max_stable / eps*"),
    },
    "lmi": {
        "proof?": (_S, "what the LMI proves"), "eps_star": (_NN, "eps*_LMI (null: none verified)"),
        "resolution?": (_N, "of the bisection (relative)"), "scan_top?": (_NN, "the scan's top eps"),
        "linear_limit?": (_NN, "the linear loop's limit"), "strictness?": (_N, "of the LMI's inequalities"),
        "solver?": (_S, "the solvers and their versions"), "scan?": (_A, "[eps, verified] of the scan"),
        "failures?": (_A, "the solvers' failures"), "evidence": (_A, "P and multipliers, float64-verified"),
        "sequence?": (_A, "the switching sequence's eps, certified or not"),
        "switches_to_certified?": (_IN, "switches until the LMI certifies"),
        "operating_certified?": (_BN, "the LMI certifies the operating eps"),
        "verdict": (_S, "the LMI's verdict"), "reasons": (_A, "why"),
    },
    "sampled": {
        "sample_rate": (_N, "Hz"), "rate_from": (_S, "design or default"), "delay": (_I, "samples"),
        "observer": (_S, "exact or euler"), "eps_min": (_NN, "the smallest eps the sampled loop is stable at"),
        "resolution": (_N, "of eps_min (relative)"), "eps_top": (_NN, "the top of the sampled scan"),
        "window": ("array|null", "(eps_min, eps* of the deciding proof): the certified eps window"),
        "window_proof": (_S, "the proof above the window"),
        "spectral_radius_at_operating": (_NN, "of the sampled loop at the operating eps"),
        "stable_at_operating": (_BN, "the sampled loop is stable at the operating eps"),
    },
    "verdicts": {"lemma1": (_S, "Lemma 1's verdict"), "lmi": (_S, "the LMI's verdict")},
    "premises": {
        "kind": (_S, "assumed (typed in) or derived (for a plant set over a region)"),
        "c": (_N, "Assumption 1's rate c"), "v": (_N, "Assumption 1's offset v (rad/s^2)"),
        "gamma": (_N, "the bound's gain on ||u||"), "form": (_S, "the bound as an inequality"),
        "checked_against_plant": (_B, "derived from the plant"), "region?": ("object", "the region (rad, rad/s)"),
        "plant_set?": ("object", "the plant set"), "evidence?": ("object", "the derivation's terms and grid"),
    },
    "guarantee": {
        "path": (_A, "the supervisor's eps path"), "path_basis": (_S, "why the path ends where it does"),
        "premises": (_S, "assumed or derived"), "v": (_N, "rad/s^2"), "gamma": (_N, "on ||u||"),
        "x1_bound": (_NN, "the guaranteed ultimate bound on ||x1|| (rad; null: none)"),
        "invariant": (_BN, "the guaranteed set stays in the region (null: assumed premises)"),
        "entries": (_A, "per eps of the path: the ultimate set and its evidence"),
        "reasons": (_A, "why"), "ratio?": (_NN, "the bound over the simulated worst case"),
        "torque_floor?": (_A, "N m per joint: the least torque any certificate on these premises needs"),
        "envelope?": ("object", "the envelope of the state along the path: ||x1||, ||x2||, ||e2||, ||u||"),
        "jumps?": (_A, "the Lyapunov level's jumps at the switches"),
        "initial_V?": (_N, "the Lyapunov function's largest value on the region's initial set"),
        "envelope_decay?": ("object", "the decay LMI's envelope"), "envelope_tight?": ("object", "the tight envelope"),
        "jumps_tight?": (_A, "the tight envelope's jumps at the switches"),
        "torque_envelope?": (_A, "the computed torque of the guaranteed set, per joint (N m)"),
    },
    "input": {"text": (_S, "the design file's text"), "overrides": (_A, "section.key=value strings")},
}
_JSON_TYPES: dict[str, type | tuple[type, ...]] = {"number": (int, float), "integer": int, "string": str,
                                                   "boolean": bool, "object": Mapping, "array": list,
                                                   "null": type(None)}  # fmt: skip


def _check_fields(data: Mapping[str, Any], source: str) -> None:
    """Every table of :data:`FIELDS` present with its required keys, each of its type, and nothing unknown."""
    for table, fields in FIELDS.items():
        where = data if not table else data.get(table)
        if table and not isinstance(where, Mapping):
            continue  # optional or null sections; the top level says whether that is allowed
        known = {k.rstrip("?") for k in fields}
        for name, (types, _) in fields.items():
            key = name.rstrip("?")
            dotted = f"{table}.{key}" if table else key
            if key not in where:
                if not name.endswith("?"):
                    raise ConfigError("missing (expected in every certificate)", file=source, key=dotted)
                continue
            v = where[key]
            ok = any(isinstance(v, _JSON_TYPES[t]) and not (isinstance(v, bool) and t in ("number", "integer"))
                     for t in types.split("|"))  # fmt: skip
            if not ok:
                raise ConfigError(f"expected {types.replace('|', ' or ')}, found {describe(v)}", file=source,
                                  key=dotted)  # fmt: skip
        extra = sorted(set(where) - known)
        if extra:
            raise ConfigError(f"unknown field {extra[0]!r} (expected {', '.join(sorted(known))})", file=source,
                              key=f"{table}.{extra[0]}" if table else extra[0])  # fmt: skip


def _freeze(x: Any) -> Any:
    if isinstance(x, dict):
        return MappingProxyType({k: _freeze(v) for k, v in x.items()})
    if isinstance(x, list):
        return tuple(_freeze(v) for v in x)
    return x


def _thaw(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _thaw(v) for k, v in x.items()}
    if isinstance(x, tuple):
        return [_thaw(v) for v in x]
    return x


def _num(x: float) -> float | None:
    """JSON has no infinity: an unbounded value is written as null."""
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class Certificate:
    """A gain certificate (read-only); its fields are those of the JSON (see the module docstring).

    Attributes
    ----------
    data : Mapping
        The whole certificate, as written by :meth:`to_json`.
    """

    data: Mapping[str, Any]

    @property
    def verdict(self) -> str:
        """"certified" or "not certified"."""
        return str(self.data["verdict"])

    @property
    def certified(self) -> bool:
        return self.verdict == "certified"

    @property
    def eps_star(self) -> float:
        """Lemma 1's eps* (inf when T(eps) stays positive definite)."""
        v = self.data["eps_star"]
        return math.inf if v is None else float(v)

    @property
    def eps_star_lmi(self) -> float:
        """eps*_LMI: the largest eps of the LMI's scan with verified evidence (0: none)."""
        v = self.data["lmi"]["eps_star"]
        return 0.0 if v is None else float(v)

    @property
    def verdicts(self) -> dict[str, str]:
        """Both proofs' verdicts, ``{"lemma1": ..., "lmi": ...}``; ``verdict`` is that of ``certified_by``."""
        return dict(self.data["verdicts"])

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(self.data["reasons"])

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON-ready dict."""
        return _thaw(self.data)

    def to_json(self) -> str:
        """The certificate as indented JSON (no NaN or infinity)."""
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, text: str, *, source: str = "certificate") -> Certificate:
        """Read a certificate; raises :class:`ConfigError` for invalid JSON, NaN or infinity, or another schema."""

        from ..io import parse_json

        data = parse_json(text, source=source, what="certificate")
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise ConfigError(f"not an exo_design certificate (expected schema {SCHEMA!r})", file=source, key="schema")
        bad = _non_finite(data, "")
        if bad:
            raise ConfigError(f"holds a non-finite number ({bad[0]})", file=source, key=bad[0])
        _check_fields(data, source)
        return cls(data=_freeze(data))


def _non_finite(x: Any, path: str) -> list[str]:
    """Paths of the numbers in ``x`` that are not finite (an overflowed float is ``inf`` in Python)."""
    if isinstance(x, Mapping):
        return [p for k, v in x.items() for p in _non_finite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(x, (list, tuple)):
        return [p for i, v in enumerate(x) for p in _non_finite(v, f"{path}[{i}]")]
    if isinstance(x, float) and not math.isfinite(x):
        return [path]
    return []


def _confirm(e_star: float, e_cf: float, d: float, c: float, rho: float, ly: Any, n: int) -> str | None:
    """None when eps* is confirmed; otherwise why not (a reason for "not certified")."""
    from .lemma1 import t_matrix

    if not math.isfinite(e_star) or e_star <= 0:
        return f"eps* = {e_star!r} is not a finite positive number: nothing is certified"
    if not (math.isfinite(e_cf) and math.isclose(e_star, e_cf, rel_tol=CONFIRM_RTOL)):
        return f"casadi's eps* {e_star!r} and the closed form {e_cf!r} disagree beyond {CONFIRM_RTOL:g}"
    for frac in (1e-3, 0.5, 1.0 - 1e-6):
        T = t_matrix(e_star * frac, d, c, rho, ly, n)
        ev = np.linalg.eigvalsh(T) if np.isfinite(T).all() else np.array([np.nan])
        if not (np.isfinite(ev).all() and ev.min() > 0):
            return (f"T(eps) is not positive definite by its float64 eigenvalues at eps = {e_star * frac:.6g} "
                    f"(min {ev.min():.3g}): the recomputation does not confirm eps*")  # fmt: skip
    return None


def _resolve(designs: Iterable[Design | str | Path]) -> list[Design]:
    return [d if isinstance(d, Design) else load_design(d) for d in designs]


def _switching(design: Design, sig: float, M: float, nPK: float, nPL: float, eps_star: float) -> dict[str, Any]:
    T0 = 1.0 / (sig * design.eps0)
    if math.isfinite(eps_star) and design.eps0 >= eps_star:
        n_sw = math.floor(math.log(design.eps0 / eps_star) / math.log(design.a)) + 1
    else:
        n_sw = 0
    seq = [design.eps0 / design.a**i for i in range(n_sw + 1)]
    varsigma = max(design.eps0 * nPL, nPK)
    return {
        "theta0": T0, "T0": T0, "eps0": design.eps0, "a": design.a, "mu": design.mu,
        "switches_to_certified": n_sw, "eps_sequence": seq, "varsigma": varsigma,
        "dead_zone_constant": 2.0 * M * varsigma,
    }  # fmt: skip


def _sampled_section(des: Design, g: Any, top: float, eps_lemma: float | None,
                     eps_lmi: float | None) -> tuple[dict[str, Any], bool, list[str]]:  # fmt: skip
    """The sampled-data check (:mod:`exo_design.design.sampled`): eps_min at the design's rate (or the
    default), the certified eps window, and whether the operating eps is stable when sampled."""
    from .sampled import DEFAULT_DELAY, DEFAULT_SAMPLE_RATE, eps_min_sampled, spectral_radius

    rate = des.sample_rate if des.sample_rate is not None else DEFAULT_SAMPLE_RATE
    delay = des.delay if des.delay is not None else DEFAULT_DELAY
    obs = des.observer if des.observer is not None else "exact"
    declared = des.sample_rate is not None
    k, l = (g.k1, g.k2), (g.l1, g.l2)
    sc = eps_min_sampled(k, l, rho_min=des.rho_min, rho_max=des.rho_max, sample_rate=rate, delay=delay,
                         observer=obs, eps_top=top)  # fmt: skip
    high = eps_lmi if des.by == "lmi" else eps_lemma
    low = sc.eps_min if sc.eps_min is not None else 0.0
    how = (f"{rate:g} Hz ({'declared in [implementation]' if declared else 'the default rate'}"
           f"; delay {delay} sample(s), {obs} observer)")  # fmt: skip
    reasons = []
    if not sc.eps_top > 0:
        reasons.append(f"the sampled loop at {how} is not checked: the linear loop is unstable at every eps")
    elif sc.eps_min is None:
        reasons.append(f"the sampled loop at {how} is stable at both rho vertices for every eps scanned down to "
                       f"{top * 1e-6:.3g}")  # fmt: skip
    else:
        reasons.append(f"the sampled loop at {how} is stable at both rho vertices for eps above eps_min = "
                       f"{sc.eps_min:.4g} (to {sc.resolution:g} relative)")  # fmt: skip
    if high is None or not math.isfinite(high) or high <= low or not sc.eps_top > 0:
        reasons.append(f"the certified eps window of the {_PROOF_NAMES[des.by]} is empty")
        window = None
    else:
        reasons.append(f"the certified eps window is ({low:.4g}, {high:.6g}) ({_PROOF_NAMES[des.by]} above, the "
                       "sampled loop below)")  # fmt: skip
        window = [low, high]
    ok, radius = True, None
    if des.eps is not None:
        radius = spectral_radius(k, l, rho_min=des.rho_min, rho_max=des.rho_max, eps=des.eps, h=1.0 / rate,
                                 delay=delay, observer=obs)  # fmt: skip
        ok = math.isfinite(radius) and radius < 1.0
        reasons.append(f"the sampled loop at the operating eps {des.eps:g} has spectral radius {radius:.6g}: "
                       + ("stable" if ok else "unstable"))  # fmt: skip
    section = {
        "sample_rate": rate, "rate_from": "design" if declared else "default", "delay": delay, "observer": obs,
        "eps_min": sc.eps_min, "resolution": sc.resolution, "eps_top": sc.eps_top, "window": window,
        "window_proof": des.by, "spectral_radius_at_operating": radius,
        "stable_at_operating": None if des.eps is None else ok,
    }  # fmt: skip
    return section, ok, reasons


def certify_many(designs: Sequence[Design | str | Path]) -> list[Certificate]:
    """Certify many designs in one batched computation (a sweep); see the module docstring.

    Raises
    ------
    ConfigError, NotHurwitzError
        For the first design that is invalid (naming its file and field).
    """
    return [cert for cert, _ in _certify_many(_resolve(designs))]


def _certify_many(ds: list[Design], given: Sequence[Mapping[str, Any]] | None = None, *, lmi: bool = True,
                  given_guarantee: Sequence[Mapping[str, Any] | None] | None = None,
                  ) -> list[tuple[Certificate, list[str]]]:  # fmt: skip
    """The certificates, and for each what of its ``given`` LMI evidence did not verify.

    ``given`` (one ``lmi`` section per design, as read from certificates): the LMI is not solved
    again, its evidence is re-checked in float64 (:func:`~exo_design.design.lmi_section.lmi_section`).
    ``lmi`` False: the LMI is not solved at all (:func:`trajectory_certificate`; never a verdict).
    """
    from .lmi_section import lmi_section

    if not ds:
        return []
    from .premises import derived_cached

    # Derived premises replace the design's c and v in every proof (and add gamma ||u||); the design is kept as given.
    derived = [derived_cached(d.region, d.plant_set) if d.premises_kind == "derived" else None for d in ds]
    eff = [dataclasses.replace(d, c=dv.c, v=dv.v) if dv is not None else d for d, dv in zip(ds, derived, strict=True)]
    gains = [design_gains(d) for d in ds]
    lys = [solve_lyapunov(g) for g in gains]
    N = len(ds)
    norms = np.array([[ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK] for ly in lys])
    c = np.array([d.c for d in eff])
    rlo, rhi = np.array([d.rho_min for d in ds]), np.array([d.rho_max for d in ds])
    dval = np.array([d.d if d.d is not None else np.nan for d in ds])
    nj = np.array([float(d.joints) for d in ds])  # n: it enters sigma and T(eps)
    at_bound = np.zeros(N, dtype=bool)
    opt = np.array([d.d is None for d in ds])
    if opt.any():
        lo = np.array([d.d_bounds[0] for d in ds if d.d is None])  # type: ignore[index]
        hi = np.array([d.d_bounds[1] for d in ds if d.d is None])  # type: ignore[index]
        d_opt, at = optimize_d_many(norms[opt], lo, hi, c[opt], rlo[opt], rhi[opt], n=nj[opt])
        dval[opt], at_bound[opt] = d_opt, at
    eps_w, rho_w, c_w = worst_case_many(norms, dval, c, rlo, rhi, n=nj)
    _, resid = eps_star_casadi(dval, c_w, rho_w, norms, nj, residual=True)  # Newton's g(eps*) at the worst case
    eps_cf = eps_star_closed_form(dval, c_w, rho_w, norms, nj)
    operating = np.array([d.eps if d.eps is not None else np.nan for d in ds])
    check_at = np.where(np.isnan(operating), np.where(np.isfinite(eps_w), eps_w, 1.0), operating)
    kl = np.array([[g.k1, g.k2, g.l1, g.l2] for g in gains])
    lin = linear_check_many(kl, check_at, c, rlo, rhi)
    out = []
    for i, (des, g, ly) in enumerate(zip(ds, gains, lys, strict=True)):
        dv, c_i, v_i = derived[i], eff[i].c, eff[i].v
        gamma = dv.gamma if dv is not None else 0.0
        sig = sigma(ly, des.joints)
        e_star = float(eps_w[i])
        chain = {"P_K": ly.norm_PK, "P_L": ly.norm_PL, "K": ly.norm_K, "M": ly.M, "m": ly.m, "sigma": sig,
                 "lyapunov residual": ly.residual, "d": float(dval[i]), "eps*": e_star}  # fmt: skip
        bad = [k for k, v in chain.items() if not math.isfinite(v)]
        scale = 1.0 + 2.0 * max(float(np.linalg.norm(g.A_K, 2)), float(np.linalg.norm(g.A_L, 2))) * ly.M
        if not bad and ly.residual > LYAPUNOV_RTOL * scale:
            bad = [f"the Lyapunov residual {ly.residual:.3g} (relative {ly.residual / scale:.3g})"]
        if bad or ly.m <= 0:
            what = ", ".join(bad) if bad else f"the smallest eigenvalue of P_K, P_L ({ly.m!r})"
            raise ComputationError(f"{des.source}: the certificate's arithmetic failed ({what} not a finite "
                                   "positive float64 number): no verdict")  # fmt: skip
        diff = abs(e_star - float(eps_cf[i])) / abs(float(eps_cf[i])) if math.isfinite(float(eps_cf[i])) else math.inf
        lc = lin[i]
        reasons: list[str] = []
        where = f"worst case rho = {rho_w[i]:.6g}, c' = {c_w[i]:.6g}, d = {dval[i]:.6g}"
        unconfirmed = _confirm(e_star, float(eps_cf[i]), float(dval[i]), float(c_w[i]), float(rho_w[i]), ly,
                               des.joints)  # fmt: skip
        certified = unconfirmed is None
        if unconfirmed is not None:
            reasons.append(unconfirmed)
        else:
            reasons.append(f"Lemma 1 certifies every eps in (0, {e_star:.6g}) ({where})")
        if des.eps is not None:
            if des.eps < e_star:
                reasons.append(f"the operating eps {des.eps:g} is below eps* {e_star:.6g}")
            else:
                certified = False
                reasons.append(f"the operating eps {des.eps:g} is not below eps* {e_star:.6g}")
            if not lc.stable:
                certified = False
                reasons.append(f"the linear closed loop is unstable at the operating eps {des.eps:g} "
                               f"(rho = {lc.worst_rho:.6g}, max Re = {lc.max_real_part:.4g} 1/s)")  # fmt: skip
        elif not lc.stable:
            certified = False
            reasons.append(f"the linear closed loop is unstable at eps* (rho = {lc.worst_rho:.6g}): Lemma 1 as "
                           "printed is contradicted by an admissible linear uncertainty")  # fmt: skip
        if gamma > 0:
            certified = False
            reasons.append(f"the derived premises have a gamma ||u|| term (gamma = {gamma:.4g}), which Lemma 1's proof "
                           "does not cover: not certified by it")  # fmt: skip
        if lc.eps_max_stable is None:
            reasons.append(f"the linear closed loop with admissible linear uncertainties is stable for every eps "
                           f"up to {lc.eps_scan_max:g}")  # fmt: skip
        elif math.isfinite(e_star) and e_star > 0:
            reasons.append(f"the linear closed loop is stable up to eps = {lc.eps_max_stable:.4g}, "
                           f"{lc.eps_max_stable / e_star:.3g} times Lemma 1's eps*")  # fmt: skip
        if at_bound[i]:
            reasons.append("the optimal d lies at a bound of d_bounds: widen them")
        sw = _switching(des, sig, ly.M, ly.norm_PK, ly.norm_PL, e_star)
        reasons.append(f"the switching law reaches eps < eps* after {sw['switches_to_certified']} switch(es)")
        reasons = [r if r.startswith("Lemma 1") else f"Lemma 1: {r}" for r in reasons]
        top = lc.eps_max_stable if lc.eps_max_stable is not None else lc.eps_scan_max
        if lmi:
            section, problems = lmi_section(
                (g.k1, g.k2), (g.l1, g.l2), c=c_i, v=v_i, rho_min=des.rho_min, rho_max=des.rho_max, top=top,
                linear_limit=lc.eps_max_stable, eps0=des.eps0, a=des.a,
                floor=e_star if unconfirmed is None and gamma == 0 else top * 1e-3, operating=des.eps,
                linear_stable=lc.stable, given=None if given is None else given[i], gamma=gamma)  # fmt: skip
        else:
            section, problems = {"eps_star": 0.0, "evidence": [], "verdict": "not computed",
                                 "reasons": ["not solved: a trajectory certificate, never a verdict"]}, []  # fmt: skip
        reasons += [f"LMI: {r}" for r in section["reasons"]]
        verdicts = {"lemma1": "certified" if certified else "not certified", "lmi": section["verdict"]}
        sampled, sampled_ok, sampled_reasons = _sampled_section(des, g, top, e_star if unconfirmed is None else None,
                                                                section["eps_star"])  # fmt: skip
        reasons += sampled_reasons
        verdict = (verdicts[des.by] if sampled_ok else "not certified") if lmi else "not computed"
        reasons.append(f"the verdict is that of the {_PROOF_NAMES[des.by]} ([check] by = \"{des.by}\")"
                       + ("" if sampled_ok else ", but the sampled loop is unstable at the operating eps: not certified"
                          ))  # fmt: skip
        guarantee = None
        if lmi:
            guarantee = _guarantee(des, g, section, c_i, v_i, gamma,
                                   None if given_guarantee is None else given_guarantee[i],
                                   None if dv is None else dv.terms)  # fmt: skip
            if des.premises_kind == "derived" and verdict == "certified" and not guarantee["invariant"]:
                verdict = "not certified"
                reasons.append("the guaranteed set does not stay inside the region the premises were derived for "
                               "(guarantee.reasons): not certified for the plant set")  # fmt: skip
        ev_k = np.linalg.eigvals(np.array([[0.0, 1.0], [g.k1, g.k2]]))
        ev_l = np.linalg.eigvals(np.array([[g.l1, 1.0], [g.l2, 0.0]]))
        design_sha = des.canonical_sha256()
        data = {
            "schema": SCHEMA,
            "exo_design_version": __version__,
            "input_sha256": des.sha256 or design_sha,
            "design_sha256": design_sha,
            "source": des.source,
            "design": des.to_dict(),
            "gains": {"k1": g.k1, "k2": g.k2, "l1": g.l1, "l2": g.l2},
            "eigenvalues": {"A_K": [[z.real, z.imag] for z in ev_k], "A_L": [[z.real, z.imag] for z in ev_l]},
            "norms": {"P_K": ly.norm_PK, "P_L": ly.norm_PL, "K": ly.norm_K, "BK": ly.norm_BK},
            "M": ly.M, "m": ly.m, "sigma": sig, "n_joints": des.joints,
            "lyapunov_residual": ly.residual,
            "eps_star": _num(e_star),
            "eps_star_closed_form": _num(float(eps_cf[i])),
            "eps_star_relative_difference": _num(diff),
            "eps_star_newton_residual": float(abs(resid[i])) if math.isfinite(float(resid[i])) else None,
            "worst_rho": float(rho_w[i]), "worst_c": float(c_w[i]),
            "d": float(dval[i]), "d_optimized": bool(opt[i]), "d_at_bound": bool(at_bound[i]),
            "operating_eps": des.eps,
            "switching": sw,
            "linear_check": {
                "stable": lc.stable, "eps": lc.eps, "max_real_part": lc.max_real_part, "worst_rho": lc.worst_rho,
                "eps_max_stable": lc.eps_max_stable, "eps_scan_max": lc.eps_scan_max,
                "ratio_to_eps_star": (lc.eps_max_stable / e_star) if lc.eps_max_stable and math.isfinite(e_star)
                else None,
            },
            "lmi": section,
            "sampled": sampled,
            "verdicts": verdicts,
            "certified_by": des.by,
            "verdict": verdict,
            "verdict_text": verdict_text(verdict, des.premises_kind),
            "premises": premises_section(des.premises_kind, c=c_i, v=v_i, region=des.region, pset=des.plant_set,
                                         derived=dv),
            "guarantee": guarantee,
            "reasons": reasons,
        }  # fmt: skip
        if des.input_text:
            data["input"] = {"text": des.input_text, "overrides": list(des.overrides)}
        bad = _non_finite(data, "")
        if bad:
            raise ComputationError(f"{des.source}: the certificate holds non-finite numbers ({', '.join(bad[:3])}): "
                                   "no verdict")  # fmt: skip
        out.append((Certificate(data=_freeze(json.loads(json.dumps(data, allow_nan=False)))), problems))
    return out


def _guarantee(des: Design, g: Any, section: Mapping[str, Any], c: float, v: float, gamma: float,
               given: Mapping[str, Any] | None, terms: Mapping[str, float] | None = None) -> dict[str, Any]:
    """The ``guarantee`` section (:mod:`exo_design.design.guarantee`) on the supervisor's path of ``des``."""
    from .guarantee import guarantee_section, supervisor_path
    from .lmi import LmiEvidence

    path, basis = supervisor_path(des.eps0, des.a, des.eps_min, [s_["eps"] for s_ in section.get("sequence", ())])
    evidence = {float(e["eps"]): LmiEvidence.from_dict(e) for e in section.get("evidence", ())}
    levels = des.saturation[0] if des.saturation is not None else None
    return guarantee_section(k=(g.k1, g.k2), l=(g.l1, g.l2), c=c, v=v, gamma=gamma, rho_min=des.rho_min,
                             rho_max=des.rho_max, kind=des.premises_kind, region=des.region, path=path,
                             path_basis=basis, evidence=evidence, u_levels=levels, given=given,
                             saturated_estimates=bool(des.saturation is not None and des.saturation[1]),
                             torque_terms=terms)  # fmt: skip


def verdict_text(verdict: str, kind: str) -> str:
    """The verdict in words that say what it rests on: the premises' kind ("assumed" or "derived")."""
    if verdict != "certified":
        return verdict
    if kind == "derived":
        return "certified for the plant set over the region"
    return "certified under assumed premises (not checked against a plant)"


def trajectory_certificate(design: Design) -> Certificate:
    """What a run's trajectory depends on (gains, sigma, the switching law, the sampled check), without the LMI.

    A run's signals depend only on these (unless its saturation is "auto", which reads the LMI's
    evidence); the LMI enters only its certificate fields and metrics. So a caller that certifies
    the design at the same time (the explorer, in another thread) can simulate with this and then
    attach the full certificate (:meth:`~exo_design.sim.results.SimulationResult.with_certificate`).
    Its verdict is "not computed": it is never a certificate of the design.
    """
    return _certify_many([design], lmi=False)[0][0]


def certify(design: Design | str | Path) -> Certificate:
    """Certify one design (a :class:`Design`, a design file or a shipped name)."""
    return certify_many([design])[0]


def _compare(a: Any, b: Any, path: str, out: list[str]) -> None:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b)):
            if k in _NOT_RECOMPUTED and not path:
                continue
            sub = f"{path}.{k}" if path else k
            if k not in a or k not in b:
                out.append(f"{sub}: present in only one")
            else:
                _compare(a[k], b[k], sub, out)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items, recomputed {len(b)}")
        else:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                _compare(x, y, f"{path}[{i}]", out)
    elif not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
        if a != b:
            out.append(f"{path}: {a!r}, recomputed {b!r}")
    elif not math.isclose(float(a), float(b), rel_tol=VERIFY_RTOL, abs_tol=1e-14):
        out.append(f"{path}: {a!r}, recomputed {b!r}")


def _read_certificate(path: str | Path) -> Certificate:
    from ..config import read_bytes

    source = str(path)
    raw = read_bytes(path, what="certificate JSON file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text, so not a certificate ({exc.reason})", file=source) from None
    return Certificate.from_json(text, source=source)


def _provenance(cert: Certificate, source: str) -> tuple[Design, list[str]]:
    """The design a certificate rests on, rebuilt from its recorded input, and what does not match."""
    diffs: list[str] = []
    design_doc = cert.data.get("design")
    if not isinstance(design_doc, Mapping):
        raise ConfigError("has no embedded design", file=source, key="design")
    sha = cert.data.get("input_sha256")
    if not isinstance(sha, str):
        raise ConfigError(f"expected a SHA-256 string, found {sha!r}", file=source, key="input_sha256")
    embedded = parse_design(_thaw(design_doc), source=f"{source}: design", sha256=sha)
    inp = cert.data.get("input")
    if inp is None:
        if sha != embedded.canonical_sha256():
            diffs.append("input_sha256: does not match the embedded design (and no input text is recorded)")
        return embedded, diffs
    if not (isinstance(inp, Mapping) and isinstance(inp.get("text"), str) and isinstance(inp.get("overrides"), tuple)
            and all(isinstance(x, str) for x in inp["overrides"])):  # fmt: skip
        raise ConfigError("expected {text: string, overrides: [strings]}", file=source, key="input")
    text = inp["text"]
    if hashlib.sha256(text.encode("utf-8")).hexdigest() != sha:
        diffs.append("input_sha256: is not the SHA-256 of the recorded input text")
    rebuilt = parse_design_text(text, inp["overrides"], source=f"{source}: input")
    if rebuilt.to_dict() != embedded.to_dict():
        diffs.append("design: differs from the design its recorded input (with its overrides) gives")
    return dataclasses.replace(rebuilt, source=str(cert.data.get("source", rebuilt.source)), sha256=sha), diffs


def verify(certificate: Certificate | str | Path) -> list[str]:
    """Check a certificate: its provenance, its consistency, and every number recomputed.

    The design is rebuilt from the recorded input (the file's text and overrides), whose SHA-256
    must be ``input_sha256``; it must equal the embedded design, and ``design_sha256`` its
    canonical hash. Then everything is recomputed from it and compared: numbers to
    :data:`VERIFY_RTOL` relative, strings and booleans exactly. Non-finite numbers are refused on
    reading. Returns the fields that differ (empty: valid; lines starting with "note:" are
    information only).

    Raises
    ------
    ConfigError
        For a file that is not a readable certificate (naming the file and the field).
    """
    if isinstance(certificate, Certificate):
        cert, source = certificate, "certificate"
    else:
        source = str(certificate)
        cert = _read_certificate(certificate)
    design, diffs = _provenance(cert, source)
    given = cert.data.get("lmi")
    if not isinstance(given, Mapping):
        raise ConfigError("has no lmi section (expected the LMI's evidence)", file=source, key="lmi")
    try:
        gg = cert.data.get("guarantee")
        fresh, problems = _certify_many([design], given=[_thaw(given)],
                                        given_guarantee=[_thaw(gg) if isinstance(gg, Mapping) else {}])[0]
    except ConfigError as exc:
        raise ConfigError(exc.detail, file=source, key=exc.key) from None
    diffs += problems
    _compare(cert.to_dict(), fresh.to_dict(), "", diffs)
    verdict, eps = cert.data.get("verdict"), cert.data.get("eps_star")
    if verdict == "certified" and not (isinstance(eps, (int, float)) and not isinstance(eps, bool) and eps > 0):
        diffs.append(f"verdict: 'certified' with eps_star {eps!r}, which is not a finite positive number")
    if cert.data.get("exo_design_version") != __version__:
        diffs.append(f"note: written by exo_design {cert.data.get('exo_design_version')}, verified by {__version__}")
    return diffs


# --- the certificate cache of simulate and campaign ------------------------------------------------------------------


def _cache_key(design: Design) -> str:
    from importlib.metadata import PackageNotFoundError, version

    from ..cache import code_key

    parts = [SCHEMA, __version__, code_key(), design.canonical_sha256(), design.source, design.sha256,
             design.input_text, json.dumps(list(design.overrides))]  # fmt: skip
    for pkg in ("control", "casadi", "numpy", "scipy", "cvxpy", "clarabel", "scs"):
        try:
            parts.append(f"{pkg}={version(pkg)}")
        except PackageNotFoundError:
            parts.append(f"{pkg}=?")
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()[:40]


def certify_cached(design: Design) -> Certificate:
    """:func:`certify`, cached on disk, content-addressed (for simulate and campaign).

    The key is the SHA-256 of the design's canonical content and provenance, the certificate schema, the package
    version and its source (:func:`~exo_design.cache.code_key`) and the versions of python-control, casadi, numpy,
    scipy and the SDP solvers, so a change of any of them recomputes; processes that miss the same entry at once
    compute it once (:func:`~exo_design.cache.exclusive`). A hit imports neither python-control nor casadi. A
    damaged or inconsistent entry is recomputed; an unwritable cache is tolerated. ``exo-design certify``
    never uses the cache.
    """
    from ..cache import build_once, cache_dir

    path = cache_dir() / "certificates" / f"{_cache_key(design)}.json"

    def cached() -> Certificate | None:
        try:
            cert = Certificate.from_json(path.read_text(encoding="utf-8"), source=str(path))
            if cert.data.get("design") is not None and _thaw(cert.data["design"]) == design.to_dict():
                return cert
        except (OSError, UnicodeDecodeError, ConfigError):
            pass
        return None

    def compute() -> Certificate:
        cert = certify(design)
        try:
            from ..io import atomic_write_text

            atomic_write_text(path, cert.to_json())
        except ConfigError:
            pass  # a read-only cache: compute every time
        return cert

    return build_once(path, cached, compute)  # another process computing the same certificate: wait for it
