"""The certificate's guarantee: the ultimate bound on ||x1|| and, for derived premises, the region's invariance.

The supervisor's path is the finite list of eps it can take: eps_i = eps0 / a^i down to the design's
floor (``[controller] eps_min``, where the law stops), or, without a floor, the switching sequence
the LMI section covers (the guarantee then rests on the law stopping inside it). At each eps_k of the
path the verified LMI evidence P_k (:mod:`exo_design.design.lmi`, with the premise's gamma ||u|| term)
gives V_k = xi^T P_k xi with V_k' < 0 outside the ultimate sublevel set V_k <= l_k, whose extents
bound ||x1||, ||x2||, ||e1||, ||e2|| (:func:`~exo_design.design.lmi_bounds.ultimate_set`; for n joints
P = I_n kron P_k and the extents hold for the joint-space norms).

* The ultimate bound ``x1_bound`` (rad) is the largest ultimate x1 extent over the path: whichever
  eps the law settles at, ||x1|| ends below it.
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
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .lmi import LmiEvidence, command_row, solve_lmi
from .lmi_bounds import ultimate_set

__all__ = ["supervisor_path", "guarantee_section"]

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
                      given: Mapping[str, Any] | None = None,
                      saturated_estimates: bool = False) -> dict[str, Any]:  # fmt: skip
    """The certificate's ``guarantee`` section (module docstring).

    LMI evidence missing on the path is solved here, unless ``given`` (the section as read from a
    certificate, for ``verify``): then no solver runs, and its entries' evidence is used only where it
    verifies again in float64.
    """
    from .lmi import check_evidence

    evidence = dict(evidence)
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
    entries: list[dict[str, Any]] = []
    Ps: list[np.ndarray] = []
    levels: list[float] = []
    missing = []
    for e in path:
        ev = next((x for eps, x in evidence.items() if math.isclose(eps, e, rel_tol=1e-12)), None)
        if ev is None and given is None:
            ev = solve_lmi(k, l, c, rho_min, rho_max, e, gamma).evidence
        if ev is None:
            missing.append(e)
            continue
        x1, x2, e1, e2, lev = ultimate_set(ev, k=k, l=l, c=c, rho_min=rho_min, rho_max=rho_max, v=v, gamma=gamma)
        Ps.append(ev.P)
        levels.append(lev)
        entries.append({"eps": e, "ultimate": {"x1": x1, "x2": x2, "e1": e1, "e2": e2, "level": lev},
                        "evidence": ev.to_dict()})  # fmt: skip
    out: dict[str, Any] = {"path": list(path), "path_basis": path_basis, "premises": kind, "v": v, "gamma": gamma}
    if missing or not entries:
        out.update(x1_bound=None, invariant=False if kind == "derived" else None, entries=entries,
                   reasons=[f"the LMI is not verified at eps = {', '.join(f'{e:.4g}' for e in missing)} of the "
                            "supervisor's path: no guarantee"])  # fmt: skip
        return _finite(out)
    x1_bound = max(en["ultimate"]["x1"] for en in entries)
    if not math.isfinite(x1_bound):
        out.update(x1_bound=None, invariant=False if kind == "derived" else None, entries=entries,
                   reasons=["the ultimate bound is not a finite float64 number (the LMI's margin is too thin for "
                            "the bias v): no guarantee"])  # fmt: skip
        return _finite(out)
    reasons = [f"||x1|| ends below {x1_bound:.4g} rad whichever eps of the path the law settles at ({path_basis})"]
    out.update(x1_bound=x1_bound, entries=entries)
    if kind != "derived":
        out["invariant"] = None
        reasons.append("assumed premises hold everywhere by assumption: no region to stay in, nothing checked on a "
                       "plant")  # fmt: skip
        out["reasons"] = reasons
        return _finite(out)
    xi0 = math.sqrt(region.initial_x1**2 + region.initial_x2**2 + region.initial_e2**2)
    B = float(np.linalg.eigvalsh(Ps[0])[-1]) * xi0**2
    env = {"x1": 0.0, "x2": 0.0, "e2": 0.0, "u": 0.0}
    jumps = []
    for i, (P, lev) in enumerate(zip(Ps, levels, strict=True)):
        L = max(B, lev)
        Pinv = np.linalg.inv(P)
        kap = command_row(k, path[i])
        env["x1"] = max(env["x1"], math.sqrt(L * Pinv[0, 0]))
        env["x2"] = max(env["x2"], math.sqrt(L * Pinv[1, 1]))
        env["e2"] = max(env["e2"], math.sqrt(L * Pinv[3, 3]))
        env["u"] = max(env["u"], math.sqrt(L * float(kap @ Pinv @ kap)))
        entries[i]["level"] = L
        if i + 1 < len(Ps):
            w, U = np.linalg.eigh(P)
            Ph = U @ np.diag(w**-0.5) @ U.T
            J = float(np.linalg.eigvalsh(Ph @ Ps[i + 1] @ Ph)[-1])
            jumps.append(J)
            B = J * L
    ok = {"x1": env["x1"] <= region.x1_max, "x2": env["x2"] <= region.x2_max, "e2": env["e2"] <= region.e2_max}
    limit = {"x1": region.x1_max, "x2": region.x2_max, "e2": region.e2_max}
    units = {"x1": "rad", "x2": "rad/s", "e2": "rad/s"}
    for key, good in ok.items():
        word = "inside" if good else "outside"
        reasons.append(f"the guaranteed set reaches ||{key if key != 'e2' else 'x2 - x2_hat'}|| = {env[key]:.4g} "
                       f"{units[key]}, {word} the region's {limit[key]:g}")  # fmt: skip
    if u_levels is not None:
        ok["u"] = env["u"] <= min(u_levels)
        verdict = "never saturated" if ok["u"] else "it may saturate (the LMI is for the linear loop)"
        reasons.append(f"the command reaches ||u|| = {env['u']:.4g} rad/s^2 against the design's saturation level "
                       f"{min(u_levels):g}: {verdict}")  # fmt: skip
    if saturated_estimates:  # the loop clips x_hat to levels set in the simulation: not part of this proof
        ok["estimates"] = False
        reasons.append('the design saturates its estimates (saturation.estimates = "auto"), which the linear loop of '
                       "the LMI does not model and this check does not bound: no invariance claim")  # fmt: skip
    out.update(invariant=all(ok.values()), envelope=env, jumps=jumps,
               initial_V=float(np.linalg.eigvalsh(Ps[0])[-1]) * xi0**2, reasons=reasons)  # fmt: skip
    return _finite(out)
