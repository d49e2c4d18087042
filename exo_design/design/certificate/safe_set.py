"""The safe set (Remark 5): what the guarantee proves about the arm's joints, rates and torques, claim by claim.

The guarantee (:mod:`exo_design.design.guarantee`) bounds the state along the supervisor's whole path, from the
region's initial set and through the jumps at the switches: ||x1|| <= X1, ||x2|| <= X2, ||x2 - x2_hat|| <= E2 and
the computed torque |tau_i| <= T_i (its ``envelope`` and ``torque_envelope``). These hold for the plant set and the
fault set while the state stays in the region the premises were derived for (``guarantee.invariant``). Each claim
below reads them joint by joint:

* ``joint_range``: the reference stays in the region's box less x1_max on every joint (the envelope check of
  :func:`~exo_design.sim.envelope.envelope_breaches`), so q_i = q_d,i - x1,i lies in
  [q_min,i + x1_max - X1, q_max,i - x1_max + X1] (|x1,i| <= ||x1||), which must lie inside the arm's joint limits
  (the links table's ``range_deg``);
* ``rates``: qd_i = qd_d,i - x2,i, so |qd_i| <= b_i + X2 with b_i = min(qd_joint_max_i, qd_max); the premises hold
  while X2 <= x2_max and E2 <= e2_max, and those are the bounds the rates are held to;
* ``torque``: T_i against the limit torque_max_i.

A claim holds only when its margin is non-negative on every joint and the guaranteed set stays in the region
(otherwise the bounds it reads are not proven). Margins are in the claim's units (rad, rad/s, N m); a negative
margin names how far the certified set reaches beyond.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["safe_set_section", "safe_set_words", "arm_limits", "reference_margin", "CLAIMS"]

_RESTS_ON = ("the guarantee's envelope along the supervisor's path (guarantee.envelope, guarantee.torque_envelope), "
             "for the plant set and the fault set over the region")
#: The claims, in the order the certificate states them.
CLAIMS = ("joint_range", "rates", "torque")


def arm_limits(plant: str, n: int) -> tuple[list[tuple[float, float]], str]:
    """The joint limits (rad) of the arm the explicit model forms stand for, and where they come from.

    The forms "full" and "paper" are the arm of the shipped links table (the PUMA 560's links, joints 1-5; joint 6
    locked), whose ranges are the exoskeleton's own stops: the wearer's AAOS ranges of motion, the PUMA's limits
    where the table gives none (``exo_design/data/links_akb.toml``, issue 41).
    """
    from ...model.links import load_links

    table = load_links()
    moving = [ln for k, ln in enumerate(table.links, start=1) if k not in table.locked][:n]
    return ([(float(a), float(b)) for a, b in (ln.range for ln in moving)],
            f"the exoskeleton's stops (the AAOS ranges of motion, the PUMA 560's limits where the table gives none; "
            f"the links table '{table.name}')")  # fmt: skip


def _limits(region: Any, plant: str, n: int) -> tuple[list[tuple[float, float]], str]:
    """The joint limits the claim holds the arm to: the arm's, within the wearer's ranges of motion when the region
    names a table of them."""
    limits, source = arm_limits(plant, n)
    if getattr(region, "range_of_motion", None):  # the wearer's ranges of motion, within the arm's own limits
        from ...model.links import load_links
        from ...patient.ranges import wearer_ranges

        wr, wsource = wearer_ranges(load_links(), region.range_of_motion)
        limits = [(max(a, r[0]), min(b, r[1])) for (a, b), r in zip(limits, wr, strict=True)]
        source = f"{wsource}, within {source}"
    return limits, source


def reference_margin(region: Any, limits: Sequence[tuple[float, float]]) -> float:
    """How far inside the limits the region's references stay (rad): the box less x1_max on every joint, the
    nearest end. The joints themselves are q_d - x1: the claim adds the guarantee's X1."""
    return float(min(min(lo + region.x1_max - a, b - (hi - region.x1_max))
                     for lo, hi, (a, b) in zip(region.q_min, region.q_max, limits, strict=True)))  # fmt: skip


def _claim(joints: list[dict[str, Any]], valid: bool, why_not: str, what: str, unit: str) -> dict[str, Any]:
    margin = min(e["margin"] for e in joints)
    holds = valid and margin >= 0
    if not valid:
        reason = f"not proven: {why_not}"
    elif holds:
        reason = f"{what}: holds with a margin of {margin:.4g} {unit}"
    else:
        worst = min(joints, key=lambda e: e["margin"])
        reason = f"{what}: not proven, joint {worst['joint']} reaches {-margin:.4g} {unit} beyond"
    return {"holds": holds, "margin": margin, "joints": joints, "reasons": [reason]}


def safe_set_section(guarantee: Mapping[str, Any] | None, region: Any, plant: str) -> dict[str, Any] | None:
    """The certificate's ``safe_set`` section for derived premises (None for assumed ones or no envelope).

    Parameters
    ----------
    guarantee : mapping or None
        The certificate's ``guarantee`` section (its ``envelope``, ``torque_envelope`` and ``invariant``).
    region : Region
        The region of the derived premises (rad, rad/s, N m).
    plant : str
        The plant's model form (which arm's joint limits apply).
    """
    if region is None or not guarantee:
        return None
    n = len(region.q_min)
    limits, source = _limits(region, plant, n)
    env = guarantee.get("envelope")
    if not isinstance(env, Mapping):
        none = {"holds": False, "margin": None, "joints": [],
                "reasons": ["not proven: the guarantee bounds no state on the path (guarantee.reasons)"]}  # fmt: skip
        claims = {name: copy.deepcopy(none) for name in CLAIMS}
        ref = reference_margin(region, limits)
        claims["joint_range"].update(limits_from=source, reference_margin=ref)
        claims["joint_range"]["reasons"].append(
            f"the reference (the region's box less x1_max) lies inside {source} with a margin of {ref:.4g} rad; the "
            "joints are not proven")
        return {"holds": False, "claims": claims, "rests_on": _RESTS_ON}
    valid = guarantee.get("invariant") is True
    why_not = "the guaranteed set does not stay in the region the premises hold on (guarantee.reasons)"
    X1, X2, E2 = (float(env[k]) for k in ("x1", "x2", "e2"))
    rng = []
    for i in range(n):
        lo = region.q_min[i] + region.x1_max - X1
        hi = region.q_max[i] - region.x1_max + X1
        a, b = limits[i]
        rng.append({"joint": i + 1, "range": [lo, hi], "limits": [a, b], "margin": min(lo - a, b - hi)})
    claims = {"joint_range": _claim(rng, valid, why_not, "every joint stays inside the arm's limits", "rad")}
    claims["joint_range"]["limits_from"] = source
    claims["joint_range"]["x1"] = X1
    claims["joint_range"]["reference_margin"] = reference_margin(region, limits)
    ref = [region.qd_max if region.qd_joint_max is None else min(region.qd_max, region.qd_joint_max[i])
           for i in range(n)]  # fmt: skip
    rates = [{"joint": i + 1, "rate_max": ref[i] + X2, "margin": min(region.x2_max - X2, region.e2_max - E2)}
             for i in range(n)]  # fmt: skip
    claims["rates"] = _claim(rates, valid, why_not,
                             f"the rate error stays within ||x2|| <= {region.x2_max:g} rad/s (reached {X2:.4g}) "
                             f"and the estimate's within {region.e2_max:g} (reached {E2:.4g})", "rad/s")  # fmt: skip
    claims["rates"].update(x2=X2, x2_max=region.x2_max, e2=E2, e2_max=region.e2_max)
    tau = guarantee.get("torque_envelope")
    if region.torque_max is not None and isinstance(tau, Sequence) and len(tau) == n:
        tq = [{"joint": i + 1, "envelope": float(tau[i]), "limit": float(region.torque_max[i]),
               "margin": float(region.torque_max[i]) - float(tau[i])} for i in range(n)]  # fmt: skip
        claims["torque"] = _claim(tq, valid, why_not, "the commanded torque stays inside its limits", "N m")
    else:
        claims["torque"] = {"holds": False, "margin": None, "joints": [],
                            "reasons": ["not proven: the region states no torque limits"]}  # fmt: skip
    return {"holds": all(c["holds"] for c in claims.values()), "claims": claims,
            "rests_on": _RESTS_ON}


def safe_set_words(section: Mapping[str, Any] | None) -> str:
    """One line: each claim, whether it holds and its margin."""
    if not section:
        return "-"
    units = {"joint_range": "rad", "rates": "rad/s", "torque": "N m"}
    if all(section["claims"][name]["margin"] is None for name in CLAIMS):
        why = section["claims"]["torque"]["reasons"][0].split(": ", 1)[-1]
        return f"joint range, rates, torque: not proven ({why})"
    parts = []
    for name in CLAIMS:
        c = section["claims"][name]
        m = c["margin"]
        margin = "" if m is None or not math.isfinite(m) else f" (margin {m:.3g} {units[name]})"
        parts.append(f"{name.replace('_', ' ')} {'holds' if c['holds'] else 'not proven'}{margin}")
    return "; ".join(parts)
