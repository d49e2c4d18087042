"""The certificate's computation: gains, Lyapunov matrices, sigma, eps*, the switching law, the linear and
sampled checks, the LMI and the guarantee, batched over designs (the package docstring lists the steps);
and its content-addressed cache for simulate and campaign."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ComputationError, ConfigError
from ...version import __version__
from ..gains import design_gains
from ..lemma1 import (
    eps_star_casadi,
    eps_star_closed_form,
    optimize_d_many,
    sigma,
    solve_lyapunov,
    worst_case_many,
)
from ..linear import linear_check_many
from ..premises import premises_section
from ..premises.feasibility import feasibility_section
from ..spec import Design, load_design
from .fields import _PROOF_NAMES, CONFIRM_RTOL, LYAPUNOV_RTOL, SCHEMA, Certificate, _freeze, _non_finite, _num, _thaw
from .safe_set import CLAIMS, safe_set_section
from .words import verdict_text


def _confirm(e_star: float, e_cf: float, d: float, c: float, rho: float, ly: Any, n: int) -> str | None:
    """None when eps* is confirmed; otherwise why not (a reason for "not certified")."""
    from ..lemma1 import t_matrix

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
    from ..sampled import DEFAULT_DELAY, DEFAULT_SAMPLE_RATE, eps_min_sampled, spectral_radius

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
    again, its evidence is re-checked in float64 (:func:`~exo_design.design.lmi.section.lmi_section`).
    ``lmi`` False: the LMI is not solved at all (:func:`trajectory_certificate`; never a verdict).
    """
    from ..lmi.section import lmi_section

    if not ds:
        return []
    for d in ds:
        if d.law is not None:
            raise ConfigError(f"the certificates prove the paper's law (Lemma 1, the LMI and the routes of its "
                              f"guarantee); law {d.law.name!r} has none, so nothing of it is certified",
                              file=d.source, key="law.name")  # fmt: skip
    from ..premises import derived_cached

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
        feasibility = None
        if dv is not None and des.region is not None:
            feasibility = feasibility_section(dv.holding, limits=des.region.torque_max, rho_min=des.rho_min,
                                              rho_max=des.rho_max)  # fmt: skip
            reasons += [f"feasibility: {r}" for r in feasibility["reasons"]]
            if dv.holding_wearers:  # a statement about the drives and the population (not about the verdict)
                feasibility["wearers"] = _wearers_feasibility(des, dv)
                reasons += [f"feasibility (wearers): {r}" for r in feasibility["wearers"]["reasons"]]
            if feasibility["holds"] is False and verdict == "certified":
                verdict = "not certified"
                reasons.append("the torque limits cannot hold the region's references on this fault set "
                               "(feasibility.reasons): not certified for the plant set")  # fmt: skip
        safe = (safe_set_section(guarantee, des.region, des.plant_set.plant)
                if des.premises_kind == "derived" and des.plant_set is not None else None)  # fmt: skip
        if safe is not None:
            reasons += [f"safe set: {r}" for name in CLAIMS for r in safe["claims"][name]["reasons"]]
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
            "feasibility": feasibility,
            "safe_set": safe,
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
    from ..guarantee import guarantee_section, supervisor_path
    from ..lmi import LmiEvidence

    path, basis = supervisor_path(des.eps0, des.a, des.eps_min, [s_["eps"] for s_ in section.get("sequence", ())])
    shift = None
    if des.premises_kind == "derived" and des.region is not None and des.region.qddd_max is not None and terms:
        from ..premises.shifted import shift_cached

        def shift() -> Mapping[str, float]:  # only when the route can be used: its bounds take some 30 s cold
            return shift_cached(des.region, des.plant_set, terms=terms)
    evidence = {float(e["eps"]): LmiEvidence.from_dict(e) for e in section.get("evidence", ())}
    levels = des.saturation[0] if des.saturation is not None else None
    return guarantee_section(k=(g.k1, g.k2), l=(g.l1, g.l2), c=c, v=v, gamma=gamma, rho_min=des.rho_min,
                             rho_max=des.rho_max, kind=des.premises_kind, region=des.region, path=path,
                             path_basis=basis, evidence=evidence, u_levels=levels, given=given,
                             saturated_estimates=bool(des.saturation is not None and des.saturation[1]),
                             torque_terms=terms, shift=shift,
                             rho_steps=des.plant_set.rho_steps if des.plant_set is not None else 1,
                             step_after=des.plant_set.step_after if des.plant_set is not None else 0.0)  # fmt: skip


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


def _cache_key(design: Design) -> str:
    from importlib.metadata import PackageNotFoundError, version

    from ...cache import code_key

    parts = [SCHEMA, __version__, code_key(), design.canonical_sha256(), design.source, design.sha256,
             design.input_text, json.dumps(list(design.overrides))]  # fmt: skip
    for pkg in ("control", "casadi", "numpy", "scipy", "cvxpy", "clarabel", "scs"):
        try:
            parts.append(f"{pkg}={version(pkg)}")
        except PackageNotFoundError:
            parts.append(f"{pkg}=?")
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()[:40]


def certify_cached(design: Design | str | Path) -> Certificate:
    """:func:`certify` of ``design`` (a :class:`Design`, a design file or a shipped name), cached on disk,
    content-addressed: what simulate, campaigns and the review's notebooks use.

    The key is the SHA-256 of the design's canonical content and provenance, the certificate schema, the package
    version and its source (:func:`~exo_design.cache.code_key`) and the versions of python-control, casadi, numpy,
    scipy and the SDP solvers, so a change of any of them recomputes; processes that miss the same entry at once
    compute it once (:func:`~exo_design.cache.exclusive`). A hit imports neither python-control nor casadi. A
    damaged or inconsistent entry is recomputed; an unwritable cache is tolerated. A hit is bit for bit the
    certificate :func:`certify` computes (tests/test_hardening.py). ``exo-design certify`` and ``verify`` never use
    the cache: a CI job's verdict is computed where it is acted on.
    """
    from ...cache import build_once, cache_dir

    if not isinstance(design, Design):
        design = load_design(design)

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
            from ...io import atomic_write_text

            atomic_write_text(path, cert.to_json())
        except ConfigError:
            pass  # a read-only cache: compute every time
        return cert

    return build_once(path, cached, compute)  # another process computing the same certificate: wait for it


def _wearers_feasibility(des: Any, dv: Any) -> dict[str, Any]:
    """``feasibility.wearers``: the holding need over the plant set carrying any wearer of the premises' population
    (:func:`exo_design.design.premises.derive.holding_wearers`), against the limits."""
    from ..premises.feasibility import CLAIM_WEARERS
    from ..premises.wearers import population_doc

    out = feasibility_section(dv.holding_wearers, limits=des.region.torque_max, rho_min=des.rho_min,
                              rho_max=des.rho_max)  # fmt: skip
    if out["holds"] is True:
        out["reasons"] = [f"holds for every wearer of the population at rho_min = {des.rho_min:g}"]
    out.update(claim=CLAIM_WEARERS, population=population_doc(des.plant_set.feasibility_wearers),
               constants_shift=dict(dv.wearer_box or {}))
    return out
