"""The gain certificate: everything Lemma 1 and the switching law give for a design, as JSON.

``certify(design)`` and ``certify_many(designs)`` share one batched computation (the casadi
evaluations of every design run together), so a sweep is not a loop of single certificates.
``verify`` recomputes a certificate from the design it embeds and names every field that
differs.

What is computed (section 3.2, Lemma 1 and the switching law of section 3.3; n = 5 joints):

1. gains k1, k2, l1, l2 (from poles with python-control, or given), A_K and A_L checked Hurwitz;
2. P_K, P_L from A^T P + P A = -I, the residual; ||P_K||, ||P_L||, ||K||, ||BK||; M and m;
   sigma = 2 sqrt(n) ||P_K|| + 4 sqrt(n) ||K|| ||P_K|| ||P_L||;
3. eps* = sup{e : T(eps) > 0 on (0, e)} by casadi, worst case over rho in [rho_min, rho_max] and
   every rate c' in [0, c]; the closed form at the same point beside it; d optimised when asked;
4. switching: theta0 = T0 = 1/(sigma eps0), eps_i = 1/(sigma a^i T0), the number of switches after
   which eps_i < eps*, and the dead-zone constant 2 M varsigma of theta-dot, varsigma =
   max(eps0 ||P_L||, ||P_K||);
5. the linear closed-loop check (:mod:`exo_design.design.linear`).

Verdict: "certified" when eps* > 0 and, if an operating eps is given, eps < eps* and the linear
closed loop is stable there; "not certified" otherwise. The reasons say which.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .. import __version__
from ..errors import ConfigError
from .gains import N_JOINTS, design_gains
from .lemma1 import (
    eps_star_casadi,
    eps_star_closed_form,
    optimize_d_many,
    sigma,
    solve_lyapunov,
    worst_case_many,
)
from .linear import linear_check_many
from .spec import Design, load_design, parse_design

__all__ = ["Certificate", "certify", "certify_many", "verify", "SCHEMA", "VERIFY_RTOL"]

SCHEMA = "exo_design.certificate/1"
VERIFY_RTOL = 1e-9  # relative tolerance of verify on every number (machine-to-machine rounding)
_NOT_RECOMPUTED = ("input_sha256", "exo_design_version", "source")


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
        """The certified eps* (inf when T(eps) stays positive definite)."""
        v = self.data["eps_star"]
        return math.inf if v is None else float(v)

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
        """Read a certificate; raises :class:`ConfigError` for invalid JSON or another schema."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"not valid JSON ({exc.msg}, line {exc.lineno})", file=source) from None
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise ConfigError(f"not an exo_design certificate (expected schema {SCHEMA!r})", file=source, key="schema")
        return cls(data=_freeze(data))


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


def certify_many(designs: Sequence[Design | str | Path]) -> list[Certificate]:
    """Certify many designs in one batched computation (a sweep); see the module docstring.

    Raises
    ------
    ConfigError, NotHurwitzError
        For the first design that is invalid (naming its file and field).
    """
    ds = _resolve(designs)
    if not ds:
        return []
    gains = [design_gains(d) for d in ds]
    lys = [solve_lyapunov(g) for g in gains]
    N = len(ds)
    norms = np.array([[ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK] for ly in lys])
    c = np.array([d.c for d in ds])
    rlo, rhi = np.array([d.rho_min for d in ds]), np.array([d.rho_max for d in ds])
    dval = np.array([d.d if d.d is not None else np.nan for d in ds])
    at_bound = np.zeros(N, dtype=bool)
    opt = np.array([d.d is None for d in ds])
    if opt.any():
        lo = np.array([d.d_bounds[0] for d in ds if d.d is None])  # type: ignore[index]
        hi = np.array([d.d_bounds[1] for d in ds if d.d is None])  # type: ignore[index]
        d_opt, at = optimize_d_many(norms[opt], lo, hi, c[opt], rlo[opt], rhi[opt])
        dval[opt], at_bound[opt] = d_opt, at
    eps_w, rho_w, c_w = worst_case_many(norms, dval, c, rlo, rhi)
    _, resid = eps_star_casadi(dval, c_w, rho_w, norms, residual=True)  # Newton's g(eps*) at the worst case
    eps_cf = eps_star_closed_form(dval, c_w, rho_w, norms)
    operating = np.array([d.eps if d.eps is not None else np.nan for d in ds])
    check_at = np.where(np.isnan(operating), np.where(np.isfinite(eps_w), eps_w, 1.0), operating)
    kl = np.array([[g.k1, g.k2, g.l1, g.l2] for g in gains])
    lin = linear_check_many(kl, check_at, c, rlo, rhi)
    out = []
    for i, (des, g, ly) in enumerate(zip(ds, gains, lys, strict=True)):
        sig = sigma(ly)
        e_star = float(eps_w[i])
        diff = abs(e_star - float(eps_cf[i])) / float(eps_cf[i]) if math.isfinite(e_star) else 0.0
        lc = lin[i]
        reasons: list[str] = []
        certified = e_star > 0
        where = f"worst case rho = {rho_w[i]:.6g}, c' = {c_w[i]:.6g}, d = {dval[i]:.6g}"
        if not math.isfinite(e_star):
            reasons.append(f"T(eps) is positive definite for every eps > 0 ({where})")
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
        ev_k = np.linalg.eigvals(np.array([[0.0, 1.0], [g.k1, g.k2]]))
        ev_l = np.linalg.eigvals(np.array([[g.l1, 1.0], [g.l2, 0.0]]))
        data = {
            "schema": SCHEMA,
            "exo_design_version": __version__,
            "input_sha256": des.sha256,
            "source": des.source,
            "design": des.to_dict(),
            "gains": {"k1": g.k1, "k2": g.k2, "l1": g.l1, "l2": g.l2},
            "eigenvalues": {"A_K": [[z.real, z.imag] for z in ev_k], "A_L": [[z.real, z.imag] for z in ev_l]},
            "norms": {"P_K": ly.norm_PK, "P_L": ly.norm_PL, "K": ly.norm_K, "BK": ly.norm_BK},
            "M": ly.M, "m": ly.m, "sigma": sig, "n_joints": N_JOINTS,
            "lyapunov_residual": ly.residual,
            "eps_star": _num(e_star),
            "eps_star_closed_form": _num(float(eps_cf[i])),
            "eps_star_relative_difference": diff,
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
            "verdict": "certified" if certified else "not certified",
            "reasons": reasons,
        }  # fmt: skip
        out.append(Certificate(data=_freeze(json.loads(json.dumps(data, allow_nan=False)))))
    return out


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


def verify(certificate: Certificate | str | Path) -> list[str]:
    """Recompute a certificate from its embedded design; return the fields that differ (empty: valid).

    Numbers are compared to :data:`VERIFY_RTOL` relative; strings and booleans exactly. The
    input hash, version and source are not recomputed (the version is reported when it differs).
    """
    if isinstance(certificate, Certificate):
        cert, source = certificate, "certificate"
    else:
        source = str(certificate)
        try:
            text = Path(certificate).read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot be read ({exc.strerror})", file=source) from None
        cert = Certificate.from_json(text, source=source)
    design_doc = cert.data.get("design")
    if not isinstance(design_doc, Mapping):
        raise ConfigError("has no embedded design", file=source, key="design")
    sha = str(cert.data.get("input_sha256", ""))
    design = parse_design(_thaw(design_doc), source=f"{source}: design", sha256=sha)
    fresh = certify(design)
    diffs: list[str] = []
    _compare(cert.to_dict(), fresh.to_dict(), "", diffs)
    if cert.data.get("exo_design_version") != __version__:
        diffs.append(f"note: written by exo_design {cert.data.get('exo_design_version')}, verified by {__version__}")
    return diffs
