"""A baseline law's certificate (issue 43, item 2): what theory gives the law, claim by claim, with what each claim
rests on, and its check by ``exo-design verify``.

Each claim has a verdict: ``certified`` (with its bound where it has one), ``not certified`` (the route's condition
fails, and the reason says where) or ``not covered`` (theory gives the law nothing there, or the package does not
derive what it would need, and the reason says which). The routes are :mod:`.law_routes`'s: computed torque's
bound by an LMI on the derived premises, PD with gravity compensation's equilibrium on a hold, sliding mode's
reaching condition and layer (:mod:`.law_sliding`) and Slotine-Li's structure. For every law the torque limits
(theory gives nothing once the drives clip) and the sampled loop (the bounds are the continuous-time loop's) are not
covered.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .law_routes import NOT_COVERED

__all__ = ["SCHEMA", "VERDICTS", "LawCertificate", "certify_law", "verify_law_certificate", "run_within_premises"]

SCHEMA = "exo_design.law_certificate/1"
#: a claim's verdicts
VERDICTS = ("certified", "not certified", NOT_COVERED)


@dataclass(frozen=True)
class LawCertificate:
    """A baseline law's certificate: its claims, each with a verdict, a bound and what it rests on."""

    design: Mapping[str, Any]
    law: str
    premises: Mapping[str, Any] | None
    claims: Mapping[str, Mapping[str, Any]]
    evidence: Mapping[str, Any] | None

    @property
    def certified(self) -> bool:
        """Whether the tracking claim is certified (what ``exo-design certify``'s exit code reports)."""
        return self.claims["tracking"]["verdict"] == "certified"

    def to_dict(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "law": self.law, "design": dict(self.design),
                "premises": None if self.premises is None else dict(self.premises),
                "claims": {k: dict(v) for k, v in self.claims.items()},
                "evidence": None if self.evidence is None else dict(self.evidence)}  # fmt: skip

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    def lines(self) -> list[str]:
        """The certificate as text, a line per claim."""
        out = [f"design {self.design['about']['name']}: law {self.law}"]
        for name, c in self.claims.items():
            bound = f", bound {c['bound']:.4g} {c['unit']}" if c.get("bound") is not None else ""
            out.append(f"  {name}: {c['verdict']}{bound}: {c['reason']}")
        return out


def certify_law(design: Any) -> LawCertificate:
    """The certificate of a baseline law's design (module docstring).

    Raises
    ------
    ConfigError
        For a design of the paper's law (its certificate is :func:`exo_design.design.certificate.certify`'s).
    """
    if design.law is None:
        raise ConfigError("the design is the paper's law: its certificate is exo-design certify's (Lemma 1, the "
                          "LMI)", file=design.source, key="law")  # fmt: skip
    from . import law_routes as lr
    from .law_sliding import sliding_mode

    law = design.law
    common = {"torque_limits": lr.not_covered(lr.TORQUE), "sampled": lr.not_covered(lr.SAMPLED)}
    routes = {"computed-torque": lr.computed_torque, "pd-gravity": lr.pd_gravity, "slotine-li": lr.slotine_li,
              "sliding-mode": sliding_mode}  # fmt: skip
    claims, evidence, premises = routes[law.name](design)
    return LawCertificate(design=design.to_dict(), law=law.name, premises=premises, claims={**claims, **common},
                          evidence=evidence)


def verify_law_certificate(d: Mapping[str, Any], *, source: str = "certificate") -> list[str]:
    """Recompute a law certificate from its embedded design: the premises (derived again, from the cache), every
    block's float64 eigenvalues from the recorded P_j and multipliers, the bounds and each claim's verdict; the
    list of what differs (empty: valid).

    Raises
    ------
    ConfigError
        For a document that is not a law certificate (naming the field).
    """
    from .spec import parse_design

    try:
        if d.get("schema") != SCHEMA:
            raise KeyError("schema")
        design = parse_design(dict(d["design"]), source=f"{source}: design")
        claims, ev = d["claims"], d.get("evidence")
    except (KeyError, TypeError, AttributeError) as exc:
        raise ConfigError(f"expected a law certificate written by exo-design certify ({exc})", file=source,
                          key=str(exc).strip("'")) from None  # fmt: skip
    if design.law is None:
        raise ConfigError("embeds a design of the paper's law: its certificate is the paper's", file=source,
                          key="design")  # fmt: skip
    try:
        return _recompute(design, claims, ev)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"expected a law certificate written by exo-design certify ({type(exc).__name__}: {exc})",
                          file=source, key="evidence") from None  # fmt: skip


def _recompute(design: Any, claims: Mapping[str, Any], ev: Mapping[str, Any] | None) -> list[str]:
    from . import law_routes as lr

    fresh = certify_law(design) if ev is None else None
    out: list[str] = []
    if fresh is not None:  # no evidence: the verdicts are the route's own, recomputed whole
        for name, c in fresh.claims.items():
            if claims.get(name, {}).get("verdict") != c["verdict"]:
                out.append(f"claims.{name}.verdict: {claims.get(name, {}).get('verdict')!r} recomputes to "
                           f"{c['verdict']!r}")  # fmt: skip
        return out
    if design.law.name != "computed-torque" or design.premises_kind != "derived":
        again = certify_law(design)
        if json.loads(json.dumps(again.evidence)) != ev:
            out.append("evidence: not what the route gives for the embedded design")
        for name, c in again.claims.items():
            given = claims.get(name, {})
            if given.get("verdict") != c["verdict"] or (c["bound"] is not None and not (
                    isinstance(given.get("bound"), (int, float))
                    and math.isclose(float(given["bound"]), c["bound"], rel_tol=1e-9))):  # fmt: skip
                out.append(f"claims.{name}: {given.get('verdict')!r}, bound {given.get('bound')!r} recomputes to "
                           f"{c['verdict']!r}, bound {c['bound']!r}")  # fmt: skip
        return out
    from .premises import derived_cached

    dp = derived_cached(design.region, design.plant_set)
    for key, x in (("c", dp.c), ("v", dp.v), ("gamma", dp.gamma)):
        if not math.isclose(float(ev[key]), x, rel_tol=1e-9):
            out.append(f"evidence.{key}: {ev[key]!r} recomputes to {x!r} (the derived premises)")
    kp, kv = lr._gains(design.law, design.joints)
    if ev["kp"] != kp.tolist() or ev["kv"] != kv.tolist():
        out.append("evidence.kp, kv: not the embedded design's gains")
    rho = (design.rho_min, design.rho_max)
    b0 = dp.v + (dp.gamma + rho[1]) * float(kv.max()) * design.region.e2_max
    if not math.isclose(b0, float(ev["b0"]), rel_tol=1e-9):
        out.append(f"evidence.b0: {ev['b0']!r} recomputes to {b0!r}")
    best = ev.get("lmi")
    if best is not None:
        Ps = [np.asarray(P, dtype=float) for P in best["P"]]
        for j, P in enumerate(Ps):
            sig = lr._sigma(dp.c, dp.gamma, float(kp[j]), float(kv[j]), best["r"], best["s"], best["t"])
            m = lr._checked(P, float(kp[j]), float(kv[j]), float(best["alpha"]), sig, rho)
            if not m > lr.STRICTNESS:
                out.append(f"evidence.lmi.P[{j}]: the joint's blocks fail the float64 check (margin {m:.3g})")
        bd = lr._bounds(Ps, float(best["alpha"]), float(best["r"]), b0, design.region.initial_x1)
        for key, x in bd.items():
            if not math.isclose(x, float(best["bounds"][key]), rel_tol=1e-9):
                out.append(f"evidence.lmi.bounds.{key}: {best['bounds'][key]!r} recomputes to {x!r}")
    again = lr._tracking_claim({**ev, "lmi": best}, design.region)
    given = claims["tracking"]
    if given["verdict"] != again["verdict"]:
        out.append(f"claims.tracking.verdict: {given['verdict']!r} recomputes to {again['verdict']!r}")
    elif again["bound"] is not None and not math.isclose(float(given["bound"]), again["bound"], rel_tol=1e-9):
        out.append(f"claims.tracking.bound: {given['bound']!r} recomputes to {again['bound']!r}")
    return out


def run_within_premises(cert: Mapping[str, Any], r: Any) -> np.ndarray:
    """Per sample of a run: whether the tracking claim's premises hold there (the region, the velocity error, no
    clipping, the measured ||delta|| within the derived bound, with sliding mode's own Coriolis term
    (:mod:`.law_sliding`) added to it). The claim speaks of a run where all of them do."""
    from .premises.section import premise_bound

    p = cert["premises"]
    n = r.q.shape[1]
    lim = np.asarray(p["region"].get("torque_max") or [np.inf] * n, dtype=float)
    clipped = (np.abs(r.tau) >= lim * (1 - 1e-9)).any(axis=1)
    bound = premise_bound(p, x1=r.x1, x2=r.x2, e2=r.x2 - r.x_hat[:, n:], u=r.u, q=r.q, qd_d=r.qd_d,
                          qdd_d=np.gradient(r.qd_d, r.t, axis=0), rho=r.rho, friction=r.friction, clipped=clipped,
                          interaction=r.interaction)  # fmt: skip
    inside = np.isfinite(bound) & (np.linalg.norm(r.x1, axis=1) <= p["region"]["x1_max"])
    if r.delta is not None:
        bound = np.where(np.isfinite(bound), bound, 0.0)
        if cert["law"] == "sliding-mode":  # its torque adds Ch(q, v) s_hat, |M^-1 Ch(q, v) s_hat| <= b ||v|| ||s_hat||
            ev, x2_hat = cert["evidence"], r.x_hat[:, n:]
            s_hat = x2_hat + np.asarray(ev["lam"]) * r.x1
            bound = bound + ev["rho"][1] * ev["bilinear_bound"] * np.linalg.norm(r.qd_d - x2_hat, axis=1) * \
                np.linalg.norm(s_hat, axis=1)
        inside &= np.linalg.norm(r.delta, axis=1) <= bound * (1 + 1e-9)
    return inside
