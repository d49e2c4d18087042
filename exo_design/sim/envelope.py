"""Whether a scenario stays inside the envelope a design's derived premises were derived for.

A design with derived premises (:mod:`exo_design.design.premises`) is certified for a region and a
plant set: the initial set, the reference's rates and accelerations, the box of joint angles, the
effectiveness interval, the friction level, the wearer's torques and the constants' box (and no wearer on the
links: the plant set holds the arm's constants). :func:`envelope_breaches` lists
what of a scenario lies outside them; ``simulate`` and ``check`` print it as one warning line, since
the run is then outside what the certificate says anything about.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..fmt import fmt
from .reference import reference_values

__all__ = ["envelope_breaches", "envelope_warning", "interaction_peak"]

#: Samples per second of the reference's check (its peaks are those of smooth quintic segments).
_RATE = 1000.0


def envelope_breaches(scenario: Any, design: Any = None) -> list[str]:
    """What of ``scenario`` leaves the region and plant set of ``design``'s derived premises (empty: none, or
    assumed premises, which hold by assumption everywhere)."""
    des = design if design is not None else scenario.design
    if des.premises_kind != "derived" or des.region is None:
        return []
    reg, ps = des.region, des.plant_set
    out: list[str] = []
    from .start import resolve_start

    scenario = resolve_start(scenario)  # a reference started at the measured pose starts where the arm is read
    t = np.linspace(0.0, scenario.horizon, max(2, int(scenario.horizon * _RATE) + 1))
    q_d, qd_d, qdd_d = reference_values(scenario.reference, t)
    x1_0 = float(np.linalg.norm(q_d[0] - np.asarray(scenario.q0)))
    x2_0 = float(np.linalg.norm(qd_d[0] - np.asarray(scenario.qd0)))
    tol = 1e-9
    if x1_0 > reg.initial_x1 * (1 + tol) + tol:
        out.append(f"initial offset ||q_d(0) - q(0)|| = {fmt(x1_0, digits=3)} rad > {fmt(reg.initial_x1)}")
    box = reg.initial_x1_joint
    if box is not None:
        per = np.abs(q_d[0] - np.asarray(scenario.q0))
        for j, (x, b) in enumerate(zip(per, box, strict=False)):
            if x > b * (1 + tol) + tol:
                out.append(f"initial offset |q_d,{j + 1}(0) - q_{j + 1}(0)| = {fmt(float(x), digits=3)} rad > "
                           f"{fmt(b)}")  # fmt: skip
    if x2_0 > reg.initial_x2 * (1 + tol) + tol:
        out.append(f"initial rate error {fmt(x2_0, digits=3)} rad/s > {fmt(reg.initial_x2)}")
    peak_v = float(np.linalg.norm(qd_d, axis=1).max())
    peak_a = float(np.linalg.norm(qdd_d, axis=1).max())
    if peak_v > reg.qd_max * (1 + tol):
        out.append(f"reference rate {fmt(peak_v, digits=3)} rad/s > qd_max {fmt(reg.qd_max)}")
    if peak_a > reg.qdd_max * (1 + tol):
        out.append(f"reference acceleration {fmt(peak_a, digits=3)} rad/s^2 > qdd_max {fmt(reg.qdd_max)}")
    for sig, bound, what in ((qd_d, reg.qd_joint_max, "rate"), (qdd_d, reg.qdd_joint_max, "acceleration")):
        if bound is None:
            continue
        peak = np.abs(sig).max(axis=0)
        for j in np.nonzero(peak > np.asarray(bound) * (1 + tol))[0]:
            out.append(f"joint {j + 1}'s reference {what} {fmt(float(peak[j]), digits=3)} > its bound "
                       f"{fmt(bound[j])}")  # fmt: skip
    lo, hi = np.asarray(reg.q_min) + reg.x1_max, np.asarray(reg.q_max) - reg.x1_max
    if (q_d < lo - tol).any() or (q_d > hi + tol).any():
        out.append("the reference leaves the box of joint angles (less x1_max)")
    for f in scenario.faults:
        if f.kind == "effectiveness" and any(not ps.rho_min - tol <= r <= ps.rho_max + tol for r in f.rho):
            out.append(f"fault rho {fmt(min(f.rho), digits=3)}-{fmt(max(f.rho), digits=3)} outside "
                       f"[{fmt(ps.rho_min)}, {fmt(ps.rho_max)}]")  # fmt: skip
        if f.kind == "effectiveness" and float(np.ptp(f.rho)) > tol:
            out.append("a fault with a different rho per joint (the plant set has one rho for every joint)")
        if f.kind == "friction" and max(abs(x) for x in f.f) > ps.friction + tol:
            out.append(f"friction {fmt(max(abs(x) for x in f.f), digits=3)} N m > {fmt(ps.friction)} N m")
    if scenario.patient is not None:
        out.append(f"a wearer on the links ({scenario.patient.label()}): the premises' plant set holds the arm's "
                   "constants, no wearer")  # fmt: skip
    if scenario.interactions:
        peak = float(interaction_peak(scenario.interactions, reg))
        if peak > ps.interaction * (1 + tol) + tol:
            out.append(f"the wearer's torques ([[interaction]]) up to {fmt(peak, digits=3)} N m > the premises' "
                       f"interaction {fmt(ps.interaction)} N m")  # fmt: skip
    if scenario.plant_form != ps.plant or scenario.controller_form != ps.controller:
        out.append(f"plant/controller forms {scenario.plant_form}/{scenario.controller_form}, not "
                   f"{ps.plant}/{ps.controller}")  # fmt: skip
    elif scenario.plant_overrides or scenario.plant_file or (scenario.plant_parameters != "nominal"
                                                             and ps.tolerance < 1.0):  # fmt: skip
        out.append("plant constants that the constants' box may not hold")
    return out


def interaction_peak(rows: tuple, region: Any, scale: float = 1.0) -> float:
    """A bound on the wearer's torques on any joint over the region's rates (|qd_j| <= qd_joint_max_j + x2_max; N m),
    the rows' torques scaled by ``scale`` (:func:`exo_design.patient.torques.interaction_bound`)."""
    from ..patient.torques import interaction_bound

    n = len(region.q_min)
    ref = np.asarray(region.qd_joint_max if region.qd_joint_max is not None else [region.qd_max] * n, dtype=float)
    return scale * float(interaction_bound(rows, ref + region.x2_max).max(initial=0.0))


def envelope_warning(scenario: Any, design: Any = None) -> str | None:
    """One line for the terminal, or None when the scenario is inside the envelope."""
    found = envelope_breaches(scenario, design)
    if not found:
        return None
    des = design if design is not None else scenario.design
    more = f" (+{len(found) - 3} more)" if len(found) > 3 else ""
    return (f"warning: scenario {scenario.name} leaves the envelope design {des.name} is certified for: "
            f"{'; '.join(found[:3])}{more}")
