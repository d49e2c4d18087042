"""The certificate's fields (the table its reader and JSON Schema come from) and the read-only Certificate."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from ...config import describe
from ...errors import ConfigError

SCHEMA = "exo_design.certificate/9"  # 2: provenance, verdicts confirmed; 3: LMI; 4: sampled check; 5: premises;
#                                     6: feasibility, the safe set; 7: the moving equilibrium's route; 8: the clipped
#                                     loop's route; 9: the peak route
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
        "feasibility": ("object|null", "what the actuators must deliver to hold the region's references, per joint, "
                                       "against the limits (null: assumed premises)"),
        "safe_set": ("object|null", "Remark 5's claims (joint range, rates, torque), each with its margin "
                                    "(null: assumed premises or no guarantee)"),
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
        "shifted?": ("object", "the moving equilibrium's route: S, hop, sigma, rho_steps, entries (per eps: the "
                               "deviation's ellipsoid, x1, level_reached), envelope, torque (N m per joint), reasons"),
        "envelope_shifted?": ("object", "the moving equilibrium's envelope"),
        "peak?": ("object", "the peak route in time (exo_design.design.peak): eps, cells, step_after, psi (the "
                            "transients' command share), over, x1_ultimate, envelope, p_before, p_after, joints (per "
                            "joint: x1, x2, e2, x2_hat, u_dev, u, x1_ultimate, u_before, u_after), torque (N m per "
                            "joint), reasons (one, when not used)"),
        "envelope_peak?": ("object", "the peak route's envelope"),
        "saturated?": ("object", "the clipped loop's route (the generalised sector condition): u_levels, S_joint, "
                                 "u_level (U'), entries (per eps: the region's evidence, its set and ultimate "
                                 "extents, level_reached), envelope, x1, torque (N m per joint), reasons"),
        "envelope_linear?": ("object", "the linear routes' envelope, when the clipped loop's route replaces it"),
        "torque_envelope_norm?": (_A, "the torque envelope of the norm-bounded routes alone (N m per joint)"),
    },
    "feasibility": {
        "claim": (_S, "what is compared"),
        "holds": (_BN, "every joint's sound need within its limit (false: a witness exceeds one; null: undecided)"),
        "joints": (_A, "per joint: need (sound bound, N m), witness_need (attained, N m), limit, margin, witness"),
        "rho_min": (_N, "the fault set's smallest effectiveness"),
        "rho_min_allowed": (_NN, "the smallest rho_min at which every sound need is within its limit"),
        "rho_min_witness": (_NN, "below this rho_min a witness exceeds a limit"),
        "reasons": (_A, "why"),
        "wearers?": ("object", "the same for every plant carrying any wearer of the premises' feasibility_wearers "
                               "(and population, constants_shift: per constant the wearers' change [low, high])"),
    },
    "safe_set": {
        "holds": (_B, "every claim holds"),
        "claims": ("object", "joint_range (rad), rates (rad/s), torque (N m): holds, margin, joints, reasons"),
        "rests_on": (_S, "what the claims read"),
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

        from ...io import parse_json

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
