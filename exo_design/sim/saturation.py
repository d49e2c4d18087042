"""Anti-peaking saturation of the control u (rad/s^2), per joint: ``[controller] saturation``.

A high-gain observer peaks: for a short time after the start and after each switch, x_hat is
far from x and u = K(eps) x_hat asks for accelerations, hence torques, that the state feedback
with the true state never would (the shipped paper scenario peaks at 12 600 N m). The standard
remedy (Khalil's) bounds u outside the region of interest, so that the peaking never reaches
the plant: u_sat = min(max(u, -U), U) per joint, before the computed torque.

Given levels (a number, or one per joint, rad/s^2; or the table entry ``u``) bound u. ``"auto"``
(or ``estimates = "auto"`` in the table, with or without ``u``) bounds the estimates
instead, from the certified region at the current gain: at each eps with LMI evidence (eps0 and
the switching sequence), the certificate's invariant ellipsoid
(:func:`~exo_design.design.lmi.bounds.tracking_bound` for the design's bias v) has extents b1(eps)
(|x1|, rad) and b2(eps) (|x2|, rad/s), and the estimates that the law and the computed torque
use are held within HEADROOM times them, x1_hat in [-X1, X1], x2_hat in [-X2, X2] (every joint;
below the last certified eps, the last entry's). Bounding the
estimates bounds u (|u| <= |k1| X1 / eps^2 + |k2| X2 / eps) and also the estimated rate
qd_hat = qd_d - x2_hat of the Coriolis term, which peaks quadratically. The observer itself runs
unbounded (its state is not clipped, only what is read from it). Inside the region nothing is
active, so the certified loop is unchanged; outside it (the start from a far initial error, the
observer's peaking) the plant does not see the peak. The reference's qd_d and qdd_d are never
bounded. Without LMI evidence (eps*_LMI = 0, or v = 0) "auto" falls back to bounding u at
HEADROOM times the largest command of the state feedback from the scenario's start: max over
t >= 0 and rho in {rho_min, rho_max} of |K(eps0) xi_j(t)|, xi' = (A + rho B K(eps0)) xi,
xi(0) = (q_dj(0) - q0_j, qd_dj(0) - qd0_j), in closed form by the matrix exponential.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.paper import Levels

__all__ = ["saturation_levels", "region_table", "HEADROOM"]

#: Headroom of the automatic levels above the state feedback's largest command (a 50 % margin, so that the
#: saturation stays inactive along the trajectories of the state feedback, as the remedy requires).
HEADROOM = 1.5


def _reference_at_zero(scenario: Any) -> tuple[np.ndarray, np.ndarray]:
    import casadi as ca

    from .reference import reference_expressions

    t = ca.SX.sym("t")
    q_d, qd_d, _ = reference_expressions(scenario.reference, t)
    f = ca.Function("ref0", [t], [q_d, qd_d])
    a, b = f(0.0)
    return np.asarray(a).ravel(), np.asarray(b).ravel()


def region_table(cert: Any, des: Any) -> list[tuple[float, float, float]]:
    """(eps, HEADROOM b1(eps), HEADROOM b2(eps)) for every eps with LMI evidence, eps decreasing.

    The levels are part of the controller, so they come from the design's own c and v: a certificate whose
    premises are derived (which changes what is proven, never what runs) takes them from the certificate of the
    same design with its premises assumed.
    """
    import dataclasses

    from ..design.lmi import LmiEvidence
    from ..design.lmi.bounds import tracking_bound

    if not des.v > 0:
        return []
    key = (id(cert), des.canonical_sha256())
    hit = _regions.get(key)
    if hit is not None and hit[0] is cert:
        return list(hit[1])
    source = cert
    if des.premises_kind != "assumed":
        from ..design.certificate import certify_cached

        source = certify_cached(dataclasses.replace(des, premises_kind="assumed", region=None, plant_set=None))
    g = source["gains"]
    kw = {"k": (float(g["k1"]), float(g["k2"])), "l": (float(g["l1"]), float(g["l2"])), "c": des.c,
          "rho_min": des.rho_min, "rho_max": des.rho_max, "v": des.v}  # fmt: skip
    out = []
    for e in source["lmi"]["evidence"]:
        ev = LmiEvidence.from_dict(e)
        out.append((ev.eps, HEADROOM * tracking_bound(ev, **kw, coordinate=0),
                    HEADROOM * tracking_bound(ev, **kw, coordinate=1)))  # fmt: skip
    out = sorted(out, reverse=True)
    if len(_regions) > 64:
        _regions.clear()
    _regions[key] = (cert, tuple(out))  # the certificate is kept with its entry, so its id is not reused
    return out


_regions: dict[tuple[int, str], tuple[Any, tuple[tuple[float, float, float], ...]]] = {}


def saturation_levels(scenario: Any, cert: Any) -> Levels | None:
    """The bounds of ``scenario.saturation``: None, u as given, or "auto" (the module docstring)."""
    sat = scenario.saturation
    if sat is None:
        return None
    u_given, auto = sat
    if not auto:
        return Levels(u=tuple(float(x) for x in u_given), x1=None, x2=None)
    from scipy.linalg import expm

    g = cert["gains"]
    k1, k2 = float(g["k1"]), float(g["k2"])
    sup = scenario.supervisor
    eps0 = float(cert["switching"]["eps0"]) if sup.adaptation else float(sup.eps or cert["switching"]["eps0"])
    K = np.array([k1 / eps0**2, k2 / eps0])
    des = scenario.design
    table = region_table(cert, des)
    if table:
        return Levels(u=None if u_given is None else tuple(u_given), x1=None, x2=None, by_eps=tuple(table))
    q_d0, qd_d0 = _reference_at_zero(scenario)
    x0 = np.stack([q_d0 - np.asarray(scenario.q0), qd_d0 - np.asarray(scenario.qd0)])  # (2, 5)
    peak = np.abs(K @ x0)
    for rho in (des.rho_min, des.rho_max):
        A = np.array([[0.0, 1.0], [rho * K[0], rho * K[1]]])
        slow = -float(np.linalg.eigvals(A).real.max())
        dt = 20.0 / slow / 2000
        step = expm(A * dt)
        x = x0.copy()
        for _ in range(2000):
            x = step @ x
            peak = np.maximum(peak, np.abs(K @ x))
    u = [float(HEADROOM * p) for p in peak]
    if u_given is not None:
        u = [min(a, b) for a, b in zip(u, u_given, strict=True)]
    return Levels(u=tuple(u), x1=None, x2=None)
