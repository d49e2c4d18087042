"""The certificate's guarantee: the ultimate bound on ||x1|| and, for derived premises, the region's invariance.

The supervisor's path is the finite list of eps it can take: eps_i = eps0 / a^i down to the design's
floor (``[controller] eps_min``, where the law stops), or, without a floor, the switching sequence
the LMI section covers (the guarantee then rests on the law stopping inside it). At each eps_k of the
path the verified LMI evidence P_k (:mod:`exo_design.design.lmi`, with the premise's gamma ||u|| term)
gives V_k = xi^T P_k xi with V_k' < 0 outside the ultimate sublevel set V_k <= l_k, whose extents
bound ||x1||, ||x2||, ||e1||, ||e2|| (:func:`~exo_design.design.lmi.bounds.ultimate_set`; for n joints
P = I_n kron P_k and the extents hold for the joint-space norms).

* Two kinds of evidence per eps of the path, each proving what it is computed for: the decay LMI's
  (stability with a margin, the ``lmi`` section's claims) and the tight ellipsoid's
  (:mod:`exo_design.design.lmi.tight`: the invariant set of smallest x1 extent for the premise's v and
  gamma, computed for the guarantee). Both are Lyapunov functions of the same loop, so the state lies in
  the sets of both: every extent below is the smaller of the two.
* The ultimate bound ``x1_bound`` (rad) is the largest ultimate x1 extent over the path: whichever
  eps the law settles at, ||x1|| ends below it. Each entry also records the simulated worst case of the
  linear loop under constant admissible deltas
  (:func:`~exo_design.design.lmi.bounds.worst_case_response`) and the ratio of the bound to it.
* Invariance. From the initial set (||x1(0)||, ||x2(0)||, ||e2(0)|| of the region, e1(0) = 0),
  V_0(0) <= lambda_max(P_0) ||xi(0)||^2 =: B_0. On the interval of eps_k, V_k <= L_k = max(B_k, l_k)
  (V_k decreases outside its ultimate set); at the switch to eps_{k+1}, V_{k+1} <= J_k V_k with
  J_k = lambda_max(P_k^-1/2 P_{k+1} P_k^-1/2), so B_{k+1} = J_k L_k. The state stays in the union of
  the sets V_k <= L_k; the guarantee holds when their extents lie inside the region's bounds on x1,
  x2 and x2 - x2_hat (and the command inside the design's saturation levels, so that the loop is the
  LMI's linear one): while the state is in the region the premise holds, and the premise keeps it
  strictly inside, so it never leaves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .lmi import LmiEvidence, command_row, solve_lmi
from .lmi.bounds import ultimate_set, worst_case_response
from .lmi.tight import TightEvidence, solve_tight, verify_tight
from .peak import peak_route
from .routes import chain_start, saturated_route, shifted_route

__all__ = ["supervisor_path", "guarantee_section", "torque_envelope", "torque_floor"]

#: At most this many eps on a supervisor's path (a longer path is cut, and the guarantee says so).
MAX_PATH = 64


def supervisor_path(eps0: float, a: float, floor: float | None, sequence: Sequence[float]) -> tuple[list[float], str]:
    """The eps the supervisor can take, in order, and what the list rests on (one phrase).

    eps_i = eps0 / a^i by repeated division (a^i overflows for a = 1e6 long before i = :data:`MAX_PATH`), down to
    the floor (replacing the first eps at or below it), or without a floor down to the LMI sequence's last eps.
    """
    with_floor = floor is not None and floor > 0
    low = float(floor) if with_floor else (min(sequence) if sequence else eps0)  # type: ignore[arg-type]
    out: list[float] = []
    e = float(eps0)
    while len(out) < MAX_PATH:
        if with_floor and e <= low:
            out.append(low)
            break
        if not with_floor and e < low * (1.0 - 1e-12):
            break
        out.append(e)
        e /= a
    if with_floor:
        return out, f"the design's floor eps_min = {low:g} ends the switching"
    return out, "the switching stops within the LMI's sequence (no floor ends it)"


def _finite(x: Any) -> Any:
    """The section as JSON can hold it: a bound that overflowed is null (and never passes a check)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def guarantee_section(*, k: Sequence[float], l: Sequence[float], c: float, v: float, gamma: float, rho_min: float,
                      rho_max: float, kind: str, region: Any, path: Sequence[float], path_basis: str,
                      evidence: Mapping[float, LmiEvidence], u_levels: Sequence[float] | None,
                      given: Mapping[str, Any] | None = None, saturated_estimates: bool = False,
                      torque_terms: Mapping[str, float] | None = None,
                      shift: Mapping[str, float] | Callable[[], Mapping[str, float]] | None = None,
                      rho_steps: int = 1, step_after: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """The certificate's ``guarantee`` section (module docstring).

    LMI evidence missing on the path is solved here, unless ``given`` (the section as read from a
    certificate, for ``verify``): then no solver runs, and its entries' evidence is used only where it
    verifies again in float64. ``shift`` (derived premises with a jerk bound:
    :func:`~exo_design.design.premises.shifted.shift_bounds`, or a function that gives them, called only when the
    route can be used) adds the moving equilibrium's route (:func:`~exo_design.design.routes.shifted_route`), for
    a rho(t) that steps at most ``rho_steps`` times, and, when the linear routes' sets reach the design's command
    levels ``u_levels``, the clipped loop's (:func:`~exo_design.design.routes.saturated_route`) in their place; and
    for a law that does not switch, the peak route in time (:func:`~exo_design.design.peak.peak_route`, rho's step
    at or after ``step_after`` s), whose bounds hold for the same loop: every extent is the smallest of the routes'.
    """
    from .lmi import check_evidence

    evidence = dict(evidence)
    tight_given: dict[float, TightEvidence] = {}
    kw = {"k": k, "l": l, "c": c, "gamma": gamma, "v": v, "rho_min": rho_min, "rho_max": rho_max}
    if given is not None:
        for en in given.get("entries", ()):
            try:
                ev = LmiEvidence.from_dict(en["evidence"])
            except (KeyError, TypeError, ValueError):
                continue
            ok, _, _ = check_evidence(ev.P, ev.t, ev.lam, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max,
                                           eps=ev.eps, gamma=gamma, s=ev.s or None)  # fmt: skip
            if ok:
                evidence.setdefault(ev.eps, ev)
            try:
                tv = verify_tight(TightEvidence.from_dict(en["tight"]["evidence"]), **kw)
            except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
                tv = None
            if tv is not None:
                tight_given.setdefault(tv.eps, tv)
    caps = _caps(kind, region, torque_terms, u_levels)
    floor = (torque_floor(torque_terms, region, v=v, rho_max=rho_max)
             if kind == "derived" and region is not None and region.torque_max is not None and torque_terms is not None
             else None)  # fmt: skip
    floor_reasons = [] if floor is None else _floor_reasons(floor, region, v=v, rho_max=rho_max)
    entries: list[dict[str, Any]] = []
    Ps: list[np.ndarray] = []
    levels: list[float] = []
    tights: list[TightEvidence | None] = []
    missing = []
    for e in path:
        ev = next((x for eps, x in evidence.items() if math.isclose(eps, e, rel_tol=1e-12)), None)
        if ev is None and given is None:
            ev = solve_lmi(k, l, c, rho_min, rho_max, e, gamma).evidence
        if ev is None:
            missing.append(e)
            continue
        x1, x2, e1, e2, lev = ultimate_set(ev, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, v=v, gamma=gamma)
        if given is None:
            tv = solve_tight(**kw, eps=e, **caps)[0] if v > 0 else None
        else:
            tv = next((x for eps, x in tight_given.items() if math.isclose(eps, e, rel_tol=1e-12)), None)
        Ps.append(ev.P)
        levels.append(lev)
        tights.append(tv)
        entry: dict[str, Any] = {"eps": e, "ultimate": {"x1": x1, "x2": x2, "e1": e1, "e2": e2, "level": lev},
                                 "evidence": ev.to_dict()}  # fmt: skip
        best = x1
        if tv is not None:
            t1, t2, te1, te2 = tv.extents()
            entry["tight"] = {"ultimate": {"x1": t1, "x2": t2, "e1": te1, "e2": te2, "level": tv.ell},
                              "evidence": tv.to_dict()}  # fmt: skip
            best = min(best, t1)
        worst = (worst_case_response(k, l, c=c, rho_min=rho_min, rho_max=rho_max, v=v, eps=e, gamma=gamma)
                 if v > 0 else 0.0)  # fmt: skip
        entry["x1_bound"] = best
        entry["worst_simulated"] = worst
        entry["ratio"] = best / worst if worst > 0 else None
        entries.append(entry)
    out: dict[str, Any] = {"path": list(path), "path_basis": path_basis, "premises": kind, "v": v, "gamma": gamma}
    shifted = peak = None
    memo: list[Mapping[str, float]] = []

    def shift_values() -> Mapping[str, float]:
        if not memo:
            memo.append(shift() if callable(shift) else shift)  # type: ignore[misc]
        return memo[0]

    if shift is not None and kind == "derived" and region is not None and entries and not missing:
        shifted = shifted_route(k=k, l=l, path=[en["eps"] for en in entries],
                                 shift=shift_values(), rho_min=rho_min,
                                 rho_max=rho_max, rho_steps=rho_steps, region=region, terms=torque_terms,
                                 given=None if given is None else (given.get("shifted") or {}))  # fmt: skip
        out["shifted"] = shifted["section"]
        if shifted["entries"] is not None:
            for en, sh in zip(entries, shifted["entries"], strict=True):
                en["x1_bound_shifted"] = sh["x1"]
                en["x1_bound"] = min(en["x1_bound"], sh["x1"])  # the state lies in every route's set
                en["ratio"] = en["x1_bound"] / en["worst_simulated"] if en["worst_simulated"] > 0 else None
        peak = peak_route(k=k, l=l, path=[en["eps"] for en in entries], shift=shift_values(), rho_min=rho_min,
                          rho_max=rho_max, rho_steps=rho_steps, step_after=step_after, region=region,
                          terms=torque_terms)  # fmt: skip
        out["peak"] = peak["section"]
        noise = float(getattr(region, "measurement_max", 0.0) or 0.0)
        if noise > 0 and peak["envelope"] is not None:  # the loop that runs: its own claims, beside the others'
            measured = peak_route(k=k, l=l, path=[en["eps"] for en in entries], shift=shift_values(),
                                  rho_min=rho_min, rho_max=rho_max, rho_steps=rho_steps, step_after=step_after,
                                  region=region, terms=torque_terms, noise=noise)  # fmt: skip
            out["peak"]["measured"] = {key: measured["section"].get(key) for key in
                                       ("x1_ultimate", "envelope", "torque", "reasons")}  # fmt: skip
        if peak["x1"] is not None:
            (en,) = entries  # the route covers a path of one eps
            en["x1_bound_peak"] = peak["x1"]
            en["x1_bound"] = min(en["x1_bound"], peak["x1"])
            en["ratio"] = en["x1_bound"] / en["worst_simulated"] if en["worst_simulated"] > 0 else None
    if floor is not None:
        out["torque_floor"] = floor
    if missing or not entries:
        out.update(x1_bound=None, invariant=False if kind == "derived" else None, entries=entries,
                   reasons=[f"the LMI is not verified at eps = {', '.join(f'{e:.4g}' for e in missing)} of the "
                            "supervisor's path: no guarantee", *floor_reasons])  # fmt: skip
        return _finite(out)
    x1_bound = max(en["x1_bound"] for en in entries)
    if not math.isfinite(x1_bound):
        out.update(x1_bound=None, invariant=False if kind == "derived" else None, entries=entries,
                   reasons=["the ultimate bound is not a finite float64 number (the LMI's margin is too thin for "
                            "the bias v): no guarantee"])  # fmt: skip
        return _finite(out)
    reasons = [f"||x1|| ends below {x1_bound:.4g} rad whichever eps of the path the law settles at ({path_basis})"]
    if shifted is not None:
        reasons.extend(shifted["reasons"])
    peak_lines: list[str] = []  # the peak route's claims (for the unclipped loop, like the shifted route's)
    if peak is not None and peak["envelope"] is not None:
        peak_lines = list(peak["reasons"])
        m = out["peak"].get("measured")
        if m is not None and m.get("torque") is not None:
            peak_lines.append(f"with the position measurement's error at its bound ({region.measurement_max:.4g} rad "
                              f"at every instant) the peak route gives ||x1|| below {m['x1_ultimate']:.4g} rad and "
                              f"the torque within {', '.join(f'{t:.3g}' for t in m['torque'])} N m: the other "
                              "claims are for exact measurements")  # fmt: skip
        reasons.extend(peak_lines)
    ratios = [en["ratio"] for en in entries if en["ratio"] is not None]
    if ratios:
        reasons.append(f"the bound is {max(ratios):.3g} times the simulated worst case of the linear loop under "
                       "constant admissible deltas at its eps, at most")  # fmt: skip
    out.update(x1_bound=x1_bound, entries=entries,
               ratio=max(ratios) if ratios else None)  # fmt: skip
    if kind != "derived":
        out["invariant"] = None
        reasons.append("assumed premises hold everywhere by assumption: no region to stay in, nothing checked on a "
                       "plant")  # fmt: skip
        out["reasons"] = reasons
        return _finite(out)
    init = np.array([region.initial_x1, region.initial_x2, 0.0, region.initial_e2])  # e1(0) = 0
    eps_path = [en["eps"] for en in entries]
    env, jumps, chain = _chain(Ps, levels, eps_path, k, init)
    for en, L in zip(entries, chain, strict=True):
        en["level"] = L
    if all(tv is not None for tv in tights):
        env_t, jumps_t, chain_t = _chain([tv.P for tv in tights], [tv.ell for tv in tights], eps_path, k, init)
        for en, L in zip(entries, chain_t, strict=True):
            en["tight"]["level_reached"] = L
        out["envelope_decay"], out["envelope_tight"] = dict(env), dict(env_t)
        env = {key: min(env[key], env_t[key]) for key in env}  # the state lies in the sets of both
        out["jumps_tight"] = jumps_t
    if shifted is not None and shifted["envelope"] is not None:
        se = shifted["envelope"]
        out["envelope_shifted"] = dict(se)
        env = {"x1": min(env["x1"], se["x1"]), "x2": min(env["x2"], se["x2"]), "e2": min(env["e2"], se["e2"]),
               "u": min(env["u"], se["u"])}  # fmt: skip
    if peak is not None and peak["envelope"] is not None:
        pe = peak["envelope"]
        out["envelope_peak"] = {key: pe[key] for key in ("x1", "x2", "e2", "u")}
        env = {key: min(env[key], pe[key]) for key in ("x1", "x2", "e2", "u")}
    sat = None
    if (u_levels is not None and env["u"] > min(u_levels) and shift is not None and not saturated_estimates
            and len(u_levels) == len(region.q_min)):  # fmt: skip
        # the linear loop's sets reach the clip: the clipped loop is the one to prove
        linear = None
        if shifted is not None and shifted["entries"] is not None:
            from .lmi.shifted import ShiftedEvidence

            linear = {float(en["eps"]): ShiftedEvidence.from_dict(en["evidence"]) for en in shifted["entries"]}
        sat = saturated_route(k=k, l=l, path=eps_path, shift=shift_values(), u_levels=u_levels, rho_min=rho_min,
                               rho_max=rho_max, rho_steps=rho_steps, region=region, terms=torque_terms,
                               given=None if given is None else (given.get("saturated") or {}),
                               linear=linear)  # fmt: skip
        out["saturated"] = sat["section"]
        if sat["envelope"] is not None:
            out["envelope_linear"] = dict(env)
            env = {key: sat["envelope"][key] for key in ("x1", "x2", "e2", "u")}  # the only route for this loop
            out["x1_bound"] = sat["x1"]
            for en, x in zip(entries, sat["x1_per_eps"], strict=True):  # the linear routes hold for another loop
                en["x1_bound_linear"], en["x1_bound"] = en["x1_bound"], x
                en["ratio"] = x / en["worst_simulated"] if en["worst_simulated"] > 0 else None
            ratios = [en["ratio"] for en in entries if en["ratio"] is not None]
            out["ratio"] = max(ratios) if ratios else None
            # the linear routes' claims (their bound and the moving equilibrium's) are for the unclipped loop
            linear_claims = set(shifted["reasons"]) if shifted is not None else set()
            linear_claims |= set(peak_lines)
            reasons[:] = [r for r in reasons if not r.startswith("the bound is ") and r not in linear_claims]
            if ratios:
                reasons.insert(1, f"the bound is {max(ratios):.3g} times the simulated worst case of the linear loop "
                                  "under constant admissible deltas at its eps, at most")  # fmt: skip
            reasons[0] = (f"||x1|| ends below {sat['x1']:.4g} rad whichever eps of the path the law settles at "
                          f"({path_basis}; the clipped loop's route)")  # fmt: skip
    ok = {"x1": env["x1"] <= region.x1_max, "x2": env["x2"] <= region.x2_max, "e2": env["e2"] <= region.e2_max}
    limit = {"x1": region.x1_max, "x2": region.x2_max, "e2": region.e2_max}
    units = {"x1": "rad", "x2": "rad/s", "e2": "rad/s"}
    for key, good in ok.items():
        word = "inside" if good else "outside"
        reasons.append(f"the guaranteed set reaches ||{key if key != 'e2' else 'x2 - x2_hat'}|| = {env[key]:.4g} "
                       f"{units[key]}, {word} the region's {limit[key]:g}")  # fmt: skip
    if sat is not None and sat["envelope"] is not None:
        ok["u"] = True
        reasons.extend(sat["reasons"][:1])
    elif u_levels is not None:
        ok["u"] = env["u"] <= min(u_levels)
        verdict = "never saturated" if ok["u"] else "it may saturate (the LMI is for the linear loop)"
        reasons.append(f"the command reaches ||u|| = {env['u']:.4g} rad/s^2 against the design's saturation level "
                       f"{min(u_levels):g}: {verdict}")  # fmt: skip
        if sat is not None:
            reasons.extend(sat["reasons"])
    if region.torque_max is not None and torque_terms is not None:
        tau = torque_envelope(torque_terms, env, region)
        if sat is not None and sat["torque"] is not None:
            out["torque_envelope_norm"] = tau
            tau = [min(a, b) for a, b in zip(tau, sat["torque"], strict=True)]
        else:
            for route in (shifted, peak):
                if route is not None and route["torque"] is not None:
                    out["torque_envelope_norm"] = out.get("torque_envelope_norm", tau)
                    tau = [min(a, b) for a, b in zip(tau, route["torque"], strict=True)]
        ok["torque"] = all(t <= lim for t, lim in zip(tau, region.torque_max, strict=True))
        out["torque_envelope"] = tau
        reasons.extend(floor_reasons)
        worst = max(range(len(tau)), key=lambda i: tau[i] / region.torque_max[i])
        reasons.append(f"the computed torque reaches at most {', '.join(f'{t:.3g}' for t in tau)} N m against the "
                       f"limits {', '.join(f'{x:g}' for x in region.torque_max)} (joint {worst + 1} the nearest): "
                       + ("never clipped" if ok["torque"] else "it may be clipped (the LMI is for the unclipped "
                                                                "loop)"))  # fmt: skip
    elif region.torque_max is None:
        reasons.append("the region states no torque limits: the actuators are taken to deliver the computed torque")
    if saturated_estimates:  # the loop clips x_hat to levels set in the simulation: not part of this proof
        ok["estimates"] = False
        reasons.append('the design saturates its estimates (saturation.estimates = "auto"), which the linear loop of '
                       "the LMI does not model and this check does not bound: no invariance claim")  # fmt: skip
    out.update(invariant=all(ok.values()), envelope=env, jumps=jumps, initial_V=chain_start(Ps[0], init),
               reasons=reasons)  # fmt: skip
    return _finite(out)


def _chain(Ps: Sequence[np.ndarray], levels: Sequence[float], path: Sequence[float], k: Sequence[float],
           init: np.ndarray) -> tuple[dict[str, float], list[float], list[float]]:  # fmt: skip
    """The envelope of the sets V_k <= L_k along the path (module docstring), the jumps J_k and the levels L_k."""
    B = chain_start(Ps[0], init)
    env = {"x1": 0.0, "x2": 0.0, "e2": 0.0, "u": 0.0}
    jumps: list[float] = []
    reached: list[float] = []
    for i, (P, lev) in enumerate(zip(Ps, levels, strict=True)):
        L = max(B, lev)
        Pinv = np.linalg.inv(P)
        kap = command_row(k, path[i])
        env["x1"] = max(env["x1"], math.sqrt(L * Pinv[0, 0]))
        env["x2"] = max(env["x2"], math.sqrt(L * Pinv[1, 1]))
        env["e2"] = max(env["e2"], math.sqrt(L * Pinv[3, 3]))
        env["u"] = max(env["u"], math.sqrt(L * float(kap @ Pinv @ kap)))
        reached.append(L)
        if i + 1 < len(Ps):
            w, U = np.linalg.eigh(P)
            Ph = U @ np.diag(w**-0.5) @ U.T
            J = float(np.linalg.eigvalsh(Ph @ Ps[i + 1] @ Ph)[-1])
            jumps.append(J)
            B = J * L
    return env, jumps, reached


def _caps(kind: str, region: Any, terms: Mapping[str, float] | None,
          u_levels: Sequence[float] | None) -> dict[str, float | None]:  # fmt: skip
    """What the tight set must stay within (:func:`~exo_design.design.lmi.tight.solve_tight`): for derived premises
    the region's ||x2|| and ||x2 - x2_hat|| bounds, and a bound on ||u|| that keeps the computed torque inside the
    region's limits (:func:`torque_envelope` solved for ||u||) and the command inside the design's saturation."""
    caps: dict[str, float | None] = {"x2_max": None, "e2_max": None, "u_max": None}
    if kind != "derived" or region is None:
        return caps
    caps["x2_max"], caps["e2_max"] = region.x2_max, region.e2_max
    u: list[float] = [] if u_levels is None else [min(u_levels)]
    if region.torque_max is not None and terms is not None:
        rate = region.qd_max + region.x2_max + region.e2_max
        u += [(lim - terms[f"Gh_{i}"] - terms[f"Hh_{i}"] * rate**2) / terms[f"Mh_row_{i}"] - region.qdd_max
              for i, lim in enumerate(region.torque_max, start=1)]  # fmt: skip
    if u:
        caps["u_max"] = min(u)
    return caps


def torque_envelope(terms: Mapping[str, float], env: Mapping[str, float], region: Any) -> list[float]:
    """Upper bounds on |tau_i| (N m) of the computed torque tau = Mh (qdd_d - u) + Ch(q, qd_hat) qd_hat + Gh over the
    guaranteed set: sup ||Mh_i,:|| (qdd_max + ||u||) + sup ||Hh_i||_F (qd_max + ||x2|| + ||x2 - x2_hat||)^2 +
    sup |Gh_i| (the sups over the region's q box, from :func:`~exo_design.design.premises.derive_premises`)."""
    n = len(region.torque_max)
    rate = region.qd_max + env["x2"] + env["e2"]
    return [terms[f"Mh_row_{i}"] * (region.qdd_max + env["u"]) + terms[f"Hh_{i}"] * rate**2 + terms[f"Gh_{i}"]
            for i in range(1, n + 1)]


def torque_floor(terms: Mapping[str, float], region: Any, *, v: float, rho_max: float) -> list[float]:
    """What :func:`torque_envelope` gives at the least command any guaranteed set holds (N m per joint).

    Every invariant set that attracts the linear loop holds its equilibria. A constant delta of norm v is
    admissible (the c and gamma terms only widen the premise), and at its equilibrium x2' = rho u + delta = 0,
    so ||u|| = v / rho >= v / rho_max there. Whatever the gains, eps and P, the envelope is therefore at least
    ``sup ||Mh_i,:|| (qdd_max + v / rho_max) + sup ||Hh_i||_F qd_max^2 + sup |Gh_i|``: when that exceeds a joint's
    limit, no design passes the torque check on these premises (they bound ||delta||, not which joints it loads).
    """
    n = len(region.torque_max)
    u = v / rho_max
    return [terms[f"Mh_row_{i}"] * (region.qdd_max + u) + terms[f"Hh_{i}"] * region.qd_max**2 + terms[f"Gh_{i}"]
            for i in range(1, n + 1)]


def _floor_reasons(floor: Sequence[float], region: Any, *, v: float, rho_max: float) -> list[str]:
    """One reason when the torque floor (:func:`torque_floor`) exceeds a limit: no design can pass then."""
    over = [i for i, (t, lim) in enumerate(zip(floor, region.torque_max, strict=True)) if t > lim]
    if not over:
        return []
    i = max(over, key=lambda j: floor[j] / region.torque_max[j])
    return [f"no design can keep the computed torque inside the limits on these premises: the command must "
            f"cancel a constant delta of norm v = {v:.3g} (||u|| >= v / rho_max = {v / rho_max:.3g} rad/s^2 at its "
            f"equilibrium), which asks joint {i + 1} for {floor[i]:.3g} N m of its {region.torque_max[i]:g} "
            "(the premises bound ||delta||, not the joints it loads)"]
