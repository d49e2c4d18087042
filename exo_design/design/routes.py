"""The guarantee's routes about the moving equilibrium: the unclipped loop's and the clipped loop's.

* :func:`shifted_route`: the deviation from xi* = zeta kron s of the unclipped loop
  (:mod:`exo_design.design.lmi.shifted`), along the supervisor's path;
* :func:`saturated_route`: the loop with its command clipped per joint (:mod:`exo_design.design.lmi.saturated`, the
  generalised sector condition), with its hand-over (:func:`handover`) through nested clipped sets to the unclipped
  loop's ellipsoid where the law settles;
* :func:`equilibrium_chain`: the levels both reach from the initial set, through the steps of rho and the switches
  of eps; :func:`chain_start`, the Lyapunov function's largest value over the initial set.

Each takes a certificate's own section as ``given`` (``verify``): then no solver runs and its evidence is re-checked
in float64. :mod:`exo_design.design.guarantee` composes them with the norm-bounded routes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .lmi import command_row

__all__ = ["shifted_route", "saturated_route", "equilibrium_chain", "handover", "chain_start", "MAX_STAGES"]


def chain_start(P: np.ndarray, init: np.ndarray) -> float:
    """max of xi^T P xi over the initial set |xi_i| <= init_i (per joint; for n joints with the joint-space norms,
    xi^T (P kron I) xi = sum_ab P_ab <xi_a, xi_b> <= sum_ab |P_ab| init_a init_b)."""
    return float(init @ np.abs(P) @ init)


def _given_evidence(given: Mapping[str, Any] | None, kind: Any) -> dict[float, Any]:
    """eps -> the evidence of a certificate's route section (``kind.from_dict`` of each entry's ``evidence``; a
    malformed entry is left out: its eps then has no evidence, and the route says so)."""
    out: dict[float, Any] = {}
    for en in (given or {}).get("entries", ()) if isinstance(given, Mapping) else ():
        try:
            ev = kind.from_dict(en["evidence"])
        except (KeyError, TypeError, ValueError):
            continue
        out.setdefault(ev.eps, ev)
    return out


def shifted_route(*, k: Sequence[float], l: Sequence[float], path: Sequence[float], shift: Mapping[str, float],
                   rho_min: float, rho_max: float, rho_steps: int, region: Any, terms: Mapping[str, float] | None,
                   given: Mapping[str, Any] | None) -> dict[str, Any]:  # fmt: skip
    """The moving equilibrium's route (:mod:`exo_design.design.lmi.shifted`) along the path.

    Per eps_k, the deviation xi~ = xi - zeta_k kron s has V_k = xi~^T P_k xi~ <= max(B_k, ell_k) between events;
    the start, a step of rho and a switch of eps move xi~ (s or zeta jump), each by at most a known amount in the
    norm of P:

    * start: sqrt(B_0) <= sqrt(max of V_0 over the initial set) + sqrt(zeta_0^T P_0 zeta_0) S;
    * each of the ``rho_steps`` steps of rho: s moves by at most (1/rho_min - 1/rho_max) hop, so sqrt(V) grows by at
      most sqrt(zeta^T P zeta) times that (every step is charged on every interval: a step may fall on any);
    * the switch to eps_{k+1}: sqrt(B_{k+1}) <= sqrt(J_k L_k) + sqrt(dz^T P_{k+1} dz) S, dz = zeta_k - zeta_{k+1}.

    The envelope over the path bounds ||x1|| (the deviation's extent plus |zeta_1| S), ||x2||, ||x2 - x2_hat||
    (plus |zeta_4| S), ||u|| (u = u~ - s: the deviation's extent plus S) and, joint by joint, the computed torque
    tau = tau_ff0 / rho - Mh u~ + Hh(qd_hat) - Hh(qd_d): |tau_i| <= holding_i / rho_min + sup ||Mh_i,:|| ||u~|| +
    sup ||Hh_i||_F r (2 qd_max + r), r the bound on ||x2_hat||. ``given`` (a certificate's ``shifted`` section):
    its evidence is re-checked in float64, no solver runs.
    """
    from .lmi.shifted import ShiftedEvidence, check_shifted, deviation_extents, solve_shifted, zeta

    S, hop = shift["S"], shift["hop"]
    base = {"c_x": shift["c_x"], "c_e": shift["c_e"], "gamma": shift["gamma"], "sigma": shift["sigma"],
            "rho_min": rho_min, "rho_max": rho_max}  # fmt: skip
    given_ev = _given_evidence(given, ShiftedEvidence)
    evs: list[ShiftedEvidence] = []
    entries: list[dict[str, Any]] = []
    missing: list[float] = []
    for e in path:
        z = zeta(k, l, e)
        prem = {**base, "v_r": shift["v_r"] + shift["c_e"] * abs(float(z[3])) * S}
        if given is None:
            ev, _ = solve_shifted(k, l, eps=e, **prem)
        else:
            ev = next((x for eps, x in given_ev.items() if math.isclose(eps, e, rel_tol=1e-12)), None)
        ok = False
        if ev is not None:
            ok, ell, margin, _ = check_shifted(ev.P, ev.alpha, ev.t, ev.s, ev.tau, ev.lam, ev.mu, k=k, l=l, eps=e,
                                               **prem)  # fmt: skip
            if ok:
                ev = ShiftedEvidence(eps=e, P=0.5 * (ev.P + ev.P.T), alpha=ev.alpha, t=ev.t, s=ev.s, tau=ev.tau,
                                     lam=ev.lam, mu=ev.mu, ell=ell, margin=margin)  # fmt: skip
        if not ok or ev is None:
            missing.append(e)
            continue
        x = deviation_extents(ev, k, l, S)
        evs.append(ev)
        entries.append({"eps": e, "x1": x["x1"], "ultimate": x, "evidence": ev.to_dict()})
    section: dict[str, Any] = {"S": S, "hop": hop, "sigma": shift["sigma"], "rho_steps": rho_steps,
                               "entries": entries}  # fmt: skip
    if missing:
        why = (f"the moving equilibrium's route has no verified ellipsoid at eps = "
               f"{', '.join(f'{e:.4g}' for e in missing)}: not used")  # fmt: skip
        section["reasons"] = [why]
        return {"section": section, "entries": None, "envelope": None, "torque": None, "reasons": [why]}
    init = np.array([region.initial_x1, region.initial_x2, 0.0, region.initial_e2])
    step = (1.0 / rho_min - 1.0 / rho_max) * hop
    levels, env = equilibrium_chain([ev.P for ev in evs], [ev.ell for ev in evs], [ev.eps for ev in evs], k, l,
                                     S, init, rho_steps * step,
                                     lambda i, L: deviation_extents(evs[i], k, l, S, level=L))  # fmt: skip
    for en, L in zip(entries, levels, strict=True):
        en["level_reached"] = L
    envelope = {"x1": env["x1"], "x2": env["x2"], "e2": env["e2"], "u": env["u_dev"] + S, "u_dev": env["u_dev"],
                "x2_hat": env["x2_hat"]}  # fmt: skip
    section["envelope"] = envelope
    torque = None
    reasons = [f"about the moving equilibrium (rho stepping at most {rho_steps} time(s)): ||x1|| ends below "
               f"{max(en['x1'] for en in entries):.4g} rad, the command stays within {env['u_dev']:.4g} rad/s^2 of "
               f"the equilibrium's"]  # fmt: skip
    if region.torque_max is not None and terms is not None:
        n = len(region.torque_max)
        r = env["x2_hat"]
        torque = [terms[f"holding_{i}"] / rho_min + terms[f"Mh_row_{i}"] * env["u_dev"]
                  + terms[f"Hh_{i}"] * r * (2.0 * region.qd_max + r) for i in range(1, n + 1)]  # fmt: skip
        section["torque"] = torque
        reasons.append("joint by joint, the computed torque is the holding torque over rho plus the deviation's: at "
                       f"most {', '.join(f'{t:.3g}' for t in torque)} N m")  # fmt: skip
    section["reasons"] = reasons
    return {"section": section, "entries": entries, "envelope": envelope, "torque": torque, "reasons": reasons}


def equilibrium_chain(Ps: Sequence[np.ndarray], ells: Sequence[float], path: Sequence[float], k: Sequence[float],
                       l: Sequence[float], S: float, init: np.ndarray, kick_s: float,
                       extents: Callable[[int, float], Mapping[str, float]],
                       ) -> tuple[list[float], dict[str, float]]:  # fmt: skip
    """The levels L_k reached along the path by the deviation about the moving equilibrium, and the envelope of the
    sets {V_k <= L_k} (``extents(k, L)``; keys x1, x2, e2, x2_hat, u_dev, maxima over the path).

    The start: sqrt(B_0) <= sqrt(max of V_0 over the initial set) + sqrt(zeta_0^T P_0 zeta_0) S; on the interval of
    eps_k, V_k <= max(B_k, ell_k), and each step of rho (``kick_s``: the steps' total move of s) adds
    sqrt(zeta^T P zeta) kick_s to sqrt(V); the switch: sqrt(B_{k+1}) <= sqrt(J_k L_k) + sqrt(dz^T P_{k+1} dz) S.
    """
    from .lmi.shifted import zeta

    z0 = zeta(k, l, path[0])
    root_B = math.sqrt(chain_start(Ps[0], init)) + math.sqrt(max(float(z0 @ Ps[0] @ z0), 0.0)) * S
    env = {"x1": 0.0, "x2": 0.0, "e2": 0.0, "x2_hat": 0.0, "u_dev": 0.0}
    levels: list[float] = []
    for i, (P, ell) in enumerate(zip(Ps, ells, strict=True)):
        z = zeta(k, l, path[i])
        kick = math.sqrt(max(float(z @ P @ z), 0.0)) * kick_s
        L = (math.sqrt(max(root_B**2, ell)) + kick) ** 2
        levels.append(L)
        x = extents(i, L)
        for key in env:
            env[key] = max(env[key], x[key])
        if i + 1 < len(Ps):
            w, U = np.linalg.eigh(P)
            Ph = U @ np.diag(w**-0.5) @ U.T
            J = float(np.linalg.eigvalsh(Ph @ Ps[i + 1] @ Ph)[-1])
            dz = z - zeta(k, l, path[i + 1])
            root_B = math.sqrt(J * L) + math.sqrt(max(float(dz @ Ps[i + 1] @ dz), 0.0)) * S
    return levels, env


def saturated_route(*, k: Sequence[float], l: Sequence[float], path: Sequence[float], shift: Mapping[str, float],
                     u_levels: Sequence[float], rho_min: float, rho_max: float, rho_steps: int, region: Any,
                     terms: Mapping[str, float] | None, given: Mapping[str, Any] | None,
                     linear: Mapping[float, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """The clipped loop's route (:mod:`exo_design.design.lmi.saturated`) along the path.

    Per eps_k a region {V_k <= c_k} of the clipped loop (the generalised sector condition on the slab of the joints'
    smallest level above the equilibrium's command, U' = min_j (U_j - sup |s_j|)); the chain of
    :func:`equilibrium_chain` from the initial set must stay inside every c_k (the state then never leaves the slab
    where the sector condition holds), and ends in {V_k <= ell_k}. The clipped command obeys |u_sat + s| <= |u~|
    (the clip is a projection onto an interval that holds -s) and <= U_j + sup |s_j| per joint, so joint i's
    computed torque is at most holding_i / rho_min + sup ||Mh_i,:|| min(u~'s extent, ||U + S_joint||) + the
    estimated rates' Coriolis term. ``given`` (a certificate's ``saturated`` section): its evidence is re-checked in
    float64, no solver runs.

    The hand-over. ``linear`` (eps -> the moving equilibrium's verified ellipsoid of the unclipped loop,
    :mod:`exo_design.design.lmi.shifted`): where the law settles at eps_k, the state ends in every neighbourhood of
    {V_k <= ell_k}; if that set lies inside the linear ellipsoid's largest level c_k at which the command is never
    clipped (c_k = U'^2 / (kappa^T P_lin^-1 kappa): there |u| <= |u~| + |s_j| <= U_j), with room for the steps of
    rho, (sqrt(max(J ell_k, ell_lin)) + kick)^2 < c_k (J = lambda_max(P_k^-1/2 P_lin P_k^-1/2)), then the loop is
    the linear one from there on and ||x1|| ends below the linear ellipsoid's bound: the smaller is kept.
    """
    from .lmi.saturated import SaturatedEvidence, check_saturated, saturated_extents, solve_saturated
    from .lmi.shifted import zeta

    n = len(u_levels)
    S = shift["S"]
    S_j = [shift.get(f"S_joint_{j + 1}", S) for j in range(n)]
    room = [u - sj for u, sj in zip(u_levels, S_j, strict=True)]
    u_prime = min(room)
    section: dict[str, Any] = {"u_levels": list(u_levels), "S_joint": S_j, "u_level": u_prime, "entries": []}
    fail = {"section": section, "envelope": None, "torque": None, "x1": None}
    if not u_prime > 0:
        j = int(np.argmin(room))
        why = (f"the clipped loop cannot hold the equilibrium: joint {j + 1}'s level {u_levels[j]:g} rad/s^2 is below "
               f"its equilibrium's command sup |s_{j + 1}| = {S_j[j]:.4g} rad/s^2 (the fault set's worst)")  # fmt: skip
        section["reasons"] = [why]
        return {**fail, "reasons": [why]}
    base = {"c_x": shift["c_x"], "c_e": shift["c_e"], "gamma": shift["gamma"], "sigma": shift["sigma"],
            "rho_min": rho_min, "rho_max": rho_max}  # fmt: skip
    init = [region.initial_x1, region.initial_x2, 0.0, region.initial_e2]
    given_ev = _given_evidence(given, SaturatedEvidence)
    evs: list[SaturatedEvidence] = []
    missing: list[float] = []
    step = (1.0 / rho_min - 1.0 / rho_max) * shift["hop"]
    for e in path:
        z = zeta(k, l, e)
        prem = {**base, "v_r": shift["v_r"] + shift["c_e"] * abs(float(z[3])) * S}
        if given is None:
            ev, _ = solve_saturated(k, l, eps=e, S=S, u_level=u_prime, init=init, x1_max=region.x1_max,
                                    x2_max=region.x2_max, e2_max=region.e2_max, s_moves=rho_steps * step,
                                    **prem)  # fmt: skip
        else:
            ev = next((x for eps, x in given_ev.items() if math.isclose(eps, e, rel_tol=1e-12)), None)
        ok = False
        if ev is not None:
            ok, ell, margin, _ = check_saturated(ev.P, ev.alpha, ev.T, ev.g, ev.t, ev.s, ev.tau, ev.lam, ev.mu,
                                                 ev.level, k=k, l=l, eps=e, u_level=u_prime, **prem)  # fmt: skip
            if ok:
                ev = SaturatedEvidence(eps=e, P=0.5 * (ev.P + ev.P.T), alpha=ev.alpha, T=ev.T, g=ev.g, t=ev.t,
                                       s=ev.s, tau=ev.tau, lam=ev.lam, mu=ev.mu, level=ev.level, ell=ell,
                                       margin=margin)  # fmt: skip
        if not ok or ev is None:
            missing.append(e)
            continue
        evs.append(ev)
        section["entries"].append({"eps": e, "ultimate": saturated_extents(ev, k, l, S, level=ev.ell),
                                   "set": saturated_extents(ev, k, l, S), "evidence": ev.to_dict()})  # fmt: skip
    if missing:
        why = (f"the clipped loop has no verified region at eps = {', '.join(f'{e:.4g}' for e in missing)} (the "
               "generalised sector condition with a quadratic function)")  # fmt: skip
        section["reasons"] = [why]
        return {**fail, "reasons": [why]}
    levels, env = equilibrium_chain([ev.P for ev in evs], [ev.ell for ev in evs], [ev.eps for ev in evs], k, l, S,
                                     np.array(init), rho_steps * step,
                                     lambda i, L: saturated_extents(evs[i], k, l, S, level=L))  # fmt: skip
    for en, L in zip(section["entries"], levels, strict=True):
        en["level_reached"] = L
    out_of = [ev.eps for ev, L in zip(evs, levels, strict=True) if not L <= ev.level]
    if out_of:
        i = next(i for i, ev in enumerate(evs) if ev.eps == out_of[0])
        why = (f"the clipped loop's chain leaves its region at eps = {out_of[0]:.4g} (V reaches {levels[i]:.4g} of "
               f"the level {evs[i].level:.4g} where the sector condition holds)")  # fmt: skip
        section["reasons"] = [why]
        return {**fail, "reasons": [why]}
    x1_k = []
    for en, ev in zip(section["entries"], evs, strict=True):
        x1_k.append(en["ultimate"]["x1"])
        lin = None if linear is None else next((x for eps, x in linear.items()
                                                 if math.isclose(eps, ev.eps, rel_tol=1e-12)), None)  # fmt: skip
        hand = handover(ev, lin, k=k, l=l, S=S, u_prime=u_prime, kick_s=rho_steps * step, region=region,
                         prem={**base, "v_r": shift["v_r"] + shift["c_e"] * abs(float(zeta(k, l, ev.eps)[3])) * S},
                         given_stages=_given_stages(given, ev.eps))  # fmt: skip
        en["handover"] = hand
        x1_k[-1] = min(x1_k[-1], hand["x1"])
    x1 = max(x1_k)
    u_cap = float(np.linalg.norm(np.add(u_levels, S_j)))
    u_all = min(min(env["u_dev"], u_cap) + S, float(np.linalg.norm(u_levels)))  # ||u_sat|| <= ||u_sat + s|| + S
    envelope = {"x1": env["x1"], "x2": env["x2"], "e2": env["e2"], "u": u_all,
                "u_dev": env["u_dev"], "x2_hat": env["x2_hat"]}  # fmt: skip
    section.update(envelope=envelope, x1=x1)
    handed = [en["eps"] for en in section["entries"] if en.get("handover", {}).get("holds")]
    reasons = [f"the clipped loop is the one proved (the generalised sector condition, the joints' smallest level "
               f"{u_prime:.4g} rad/s^2 above the equilibrium's command): ||x1|| ends below {x1:.4g} rad"
               + (f" (the unclipped loop's ellipsoid takes over at eps = {', '.join(f'{e:.4g}' for e in handed)})"
                  if handed else "")]  # fmt: skip
    torque = None
    if region.torque_max is not None and terms is not None:
        r = env["x2_hat"]
        dev = min(env["u_dev"], u_cap)
        torque = [terms[f"holding_{i}"] / rho_min + terms[f"Mh_row_{i}"] * dev
                  + terms[f"Hh_{i}"] * r * (2.0 * region.qd_max + r) for i in range(1, n + 1)]  # fmt: skip
        section["torque"] = torque
        reasons.append("joint by joint, the clipped command's torque is at most "
                       f"{', '.join(f'{t:.3g}' for t in torque)} N m")  # fmt: skip
    section["reasons"] = reasons
    return {"section": section, "envelope": envelope, "torque": torque, "x1": x1, "x1_per_eps": x1_k,
            "reasons": reasons}


#: At most this many nested clipped sets between the donning's set and the unclipped loop's ellipsoid.
MAX_STAGES = 4


def _given_stages(given: Mapping[str, Any] | None, eps: float) -> list[Any] | None:
    """The hand-over's stages' evidence of a certificate's ``saturated`` section at ``eps`` (None: solve them)."""
    if given is None:
        return None
    for en in given.get("entries", ()) if isinstance(given, Mapping) else ():
        if isinstance(en, Mapping) and math.isclose(float(en.get("eps", math.nan)), eps, rel_tol=1e-12):
            return list((en.get("handover") or {}).get("stages", ()))
    return []


def handover(ev: Any, lin: Any, *, k: Sequence[float], l: Sequence[float], S: float, u_prime: float, kick_s: float,
              region: Any, prem: Mapping[str, float], given_stages: list[Any] | None) -> dict[str, Any]:  # fmt: skip
    """Where the law settles at ev's eps: nested clipped sets, each holding the last one's ultimate set (with a step
    of rho's kick), down to the unclipped loop's ellipsoid ``lin`` when it can take over (:func:`saturated_route`).

    Returns ``{"x1", "stages": [evidence, ...], "level", "needed", "holds"}``: x1 the best ultimate bound of the
    chain of stages (and of ``lin`` when ``holds``). With ``given_stages`` (a certificate's) nothing is solved: each
    stage's evidence is re-checked and must hold its predecessor's set."""
    from .lmi.saturated import SaturatedEvidence, check_saturated, contained_level, saturated_extents, solve_saturated
    from .lmi.shifted import deviation_extents, zeta

    z = zeta(k, l, ev.eps)
    kap = command_row(k, ev.eps)

    def outer(P: np.ndarray, ell: float) -> np.ndarray:
        """R with {xi^T R xi <= 1} = the set {V <= (sqrt(ell) + kick)^2} a step of rho may reach from V <= ell."""
        r = math.sqrt(ell) + math.sqrt(max(float(z @ P @ z), 0.0)) * kick_s
        return P / r**2

    best = saturated_extents(ev, k, l, S, level=ev.ell)["x1"]
    out: dict[str, Any] = {"stages": [], "holds": False}
    cur = ev
    for i in range(MAX_STAGES + 1):
        R = outer(cur.P, cur.ell)
        if lin is not None:
            c_lin = u_prime**2 / float(kap @ np.linalg.solve(lin.P, kap))
            J = contained_level(lin.P, R)
            kick = math.sqrt(max(float(z @ lin.P @ z), 0.0)) * kick_s
            need = (math.sqrt(max(J, lin.ell)) + kick) ** 2
            x = deviation_extents(lin, k, l, S, level=need)
            inside = x["x1"] <= region.x1_max and x["x2"] <= region.x2_max and x["e2"] <= region.e2_max
            out.update(level=c_lin, needed=need, holds=bool(need < c_lin * (1.0 - 1e-9) and inside))
            if out["holds"]:
                best = min(best, deviation_extents(lin, k, l, S)["x1"])
                break
        if i == MAX_STAGES:
            break
        if given_stages is None:
            nxt, _ = solve_saturated(k, l, eps=ev.eps, S=S, u_level=u_prime, init=[0.0] * 4, x1_max=region.x1_max,
                                     x2_max=region.x2_max, e2_max=region.e2_max, contain=R, **prem)  # fmt: skip
        else:
            try:
                nxt = SaturatedEvidence.from_dict(given_stages[i]) if i < len(given_stages) else None
            except (KeyError, TypeError, ValueError):
                nxt = None
        if nxt is None:
            break
        ok, ell, margin, _ = check_saturated(nxt.P, nxt.alpha, nxt.T, nxt.g, nxt.t, nxt.s, nxt.tau, nxt.lam, nxt.mu,
                                             nxt.level, k=k, l=l, eps=ev.eps, u_level=u_prime, **prem)  # fmt: skip
        # it holds its predecessor's set strictly (the state nears that set, it need not reach it), with room for a
        # step of rho inside it
        kick = math.sqrt(max(float(z @ nxt.P @ z), 0.0)) * kick_s
        if not ok or not (math.sqrt(max(contained_level(nxt.P, R), ell)) + kick) ** 2 < nxt.level * (1.0 - 1e-9):
            break
        nxt = SaturatedEvidence(eps=ev.eps, P=0.5 * (nxt.P + nxt.P.T), alpha=nxt.alpha, T=nxt.T, g=nxt.g, t=nxt.t,
                                s=nxt.s, tau=nxt.tau, lam=nxt.lam, mu=nxt.mu, level=nxt.level, ell=ell,
                                margin=margin)  # fmt: skip
        out["stages"].append(nxt.to_dict())
        best = min(best, saturated_extents(nxt, k, l, S, level=ell)["x1"])
        cur = nxt
    out["x1"] = best
    return out
